"""Exceptions raised by ninpos."""

__all__ = ["ConnectivityError", "HopLimitExceededError"]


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
