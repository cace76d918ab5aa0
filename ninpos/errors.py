"""Exceptions raised by ninpos."""

__all__ = ["ConnectivityError", "ExtrapolationError", "HopLimitExceededError"]


class HopLimitExceededError(RuntimeError):
    """A tree walk needed more hops than its ``hop_limit``.

    Each step from a node to its parent is one hop; a locked node ends a walk.
    Exceeding the limit usually means the tree is deeper than expected (cycles
    are refused when they would be made).

    Attributes
    ----------
    hop_limit : int
        The limit that was exceeded.
    """

    def __init__(self, hop_limit: int, what: str = "tree walk") -> None:
        self.hop_limit = hop_limit
        super().__init__(f"{what} exceeded hop_limit={hop_limit}")

    def __reduce__(self) -> tuple[type, tuple[int]]:
        return (type(self), (self.hop_limit,))


class ConnectivityError(LookupError):
    """A lookup between two named frames crossed an unconnected frame.

    ``Frames.set`` creates an unknown parent as an *unconnected* frame under
    the root; the edge from it to the root is not a transform anyone gave, so
    a lookup whose path uses that edge raises this error (as tf2 does).
    Lookups inside the unconnected subtree succeed.  The frame becomes
    connected when it is itself ``set`` or ``add``-ed.
    """


class ExtrapolationError(LookupError):
    """A stamped look-up asked for a time outside the samples a frame holds.

    Between its oldest and newest samples a node's transform is
    interpolated; outside them there is no data (tf2's extrapolation error).
    A node with no samples is static and never raises this.

    Attributes
    ----------
    frame : str or None
        Name of the frame whose history does not cover ``stamp``.
    stamp : float or None
        The stamp asked for.
    oldest, newest : float or None
        The range of stamps that frame holds.
    """

    def __init__(self, message: str, *, frame: str | None = None,
                 stamp: float | None = None, oldest: float | None = None,
                 newest: float | None = None) -> None:
        self.frame = frame
        self.stamp = stamp
        self.oldest = oldest
        self.newest = newest
        super().__init__(message)

    def __reduce__(self):  # type: ignore[override]
        return (_make_extrapolation_error,
                (self.args[0], self.frame, self.stamp, self.oldest, self.newest))


def _make_extrapolation_error(message: str, frame: str | None, stamp: float | None,
                              oldest: float | None, newest: float | None
                              ) -> ExtrapolationError:
    return ExtrapolationError(message, frame=frame, stamp=stamp, oldest=oldest,
                              newest=newest)
