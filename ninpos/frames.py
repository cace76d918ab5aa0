"""Named frames: ``Frames``, a registry of named coordinate systems in one tree.

Frames are ordinary ``Coordsys`` nodes: locks, bridges, values and pickling
work on them as on any other.  The registry itself (names, parents, children,
the parents-first order) is a C structure, ``ninpos._registry.Registry``,
the base class of ``Frames``: look-ups are O(1), every call is one step for
the other threads (docs/threading.md), and ``poses()`` gives the world pose
of every frame in one pass over the tree, in C (docs/design.md, "Named
frames and robot models").  A frame moved with
``Coordsys.set_parent`` is seen in its new place.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ninpos import _registry
from ninpos._coordsys import NO_HOP_LIMIT, Coordsys, WCS_t, pos_offset_default_hop_limit
from ninpos._node import _restore_node  # type: ignore[import-not-found]
from ninpos._ros import tf_stamped
from ninpos._status import _check_cache_time, _check_stamp  # type: ignore[import-not-found]
from ninpos._transform import CoordTf, mapCS
from ninpos.errors import ConnectivityError
from ninpos.traits import Rigid3, Traits, as_real_f64, check_out_f64

__all__ = ["Frames"]

DEFAULT_CACHE_TIME: float = _registry.DEFAULT_CACHE_TIME   # as tf2: 10 s


def _check_name(name: object, what: str = "name") -> str:
    """A frame name: a str (a subclass, e.g. ``numpy.str_``, as its plain str)."""
    if type(name) is str:
        return name
    if not isinstance(name, str):
        raise TypeError(f"frame {what} must be a str, got {type(name).__name__}")
    return str(name)


def _check_dt(dt: object) -> float:
    """A twist window: a real number of seconds > 0 and finite."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise TypeError(f"dt must be a real number of seconds, got {type(dt).__name__}")
    v = float(dt)
    if not 0.0 < v < float("inf"):
        raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
    return v


def _hop_limit(hop_limit: int | None) -> int:
    """``None`` (no limit) as ``NO_HOP_LIMIT``; other values as given (the
    walks check them)."""
    return NO_HOP_LIMIT if hop_limit is None else hop_limit


class Frames(_registry.Registry):
    """A registry of named coordinate systems in one tree (tf2's frame names).

    Parameters
    ----------
    root : str, optional
        Name of the root frame (default ``"world"``); ``fr[root]`` is a WCS
        handle of ``traits``.
    traits : Traits, optional
        Backend of every frame (default ``Rigid3``).
    cache_time : float, optional
        ``cache_time`` of every frame this registry creates (default 10.0 s,
        as tf2; ``float("inf")`` keeps every sample).  NaN or a negative
        value raises ``ValueError``.

    Notes
    -----
    * ``iter(fr)`` and ``fr.names`` list the frames with parents before
      children: in the order they were registered, except that a frame
      re-parented under a frame registered after it moves to just after its
      new parent's place allows (the earliest-registered frame whose parent
      is listed comes next).
    * ``fr.set(child, parent, tf)`` is tf2's ``setTransform``: it creates,
      re-parents (the local transform is the one given: the world pose is not
      kept) and moves, in one step.  An unknown ``parent`` is created as an
      *unconnected* frame under the root; a ``lookup`` whose path uses the
      edge from an unconnected frame to the root raises
      ``ConnectivityError``.  A frame becomes connected when it is itself
      ``set`` or ``add``-ed.
    * ``fr.poses()`` composes each frame once from its parent's pose (one
      pass, no hop limit unless one is given, no recursion); a locked
      frame's pose is its cache, as in a walk, so ``poses()[i]`` equals
      ``fr[names[i]].tf_to_WCS()``.
    * Time (docs/design.md, "Named frames and robot models"): ``set(...,
      stamp=t)`` records a sample (``Coordsys.set_tf``), ``lookup(...,
      stamp=t)`` and ``poses(stamp=t)`` use each frame's ``tf_at(t)``, locks
      not used.  ``set`` that re-parents a frame clears its history: its
      samples were relative to the old parent.  ``set_msg`` takes a ROS
      ``TransformStamped``.
    * Threads: every call is atomic with respect to the other calls on the
      same registry (docs/threading.md).
    * Cost with ``n`` frames: ``fr[name]``, ``name in fr``, ``name_of`` and
      ``parent_of`` are O(1); ``children_of(x)`` and ``remove(x)`` are O(1 +
      children of x); ``names``, ``poses()``, the drawings and pickling are
      O(n).

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos import Frames, transforms
    >>> fr = Frames()
    >>> base = fr.add("base", "world", transforms.translation([1.0, 0.0, 0.0]))
    >>> cam = fr.set("camera", "base", transforms.translation([0.0, 0.0, 2.0]))
    >>> fr.names
    ['world', 'base', 'camera']
    >>> fr.lookup("world", "camera").tf[:3, 3]
    array([1., 0., 2.])
    >>> fr.poses().shape
    (3, 4, 4)
    """

    def __init__(self, root: str = "world", *, traits: Traits = Rigid3,
                 cache_time: float = DEFAULT_CACHE_TIME) -> None:
        root = _check_name(root, "root")
        if not isinstance(traits, Traits):
            raise TypeError(f"traits must be a ninpos.traits.Traits, got {type(traits).__name__}")
        self._setup(root, Coordsys(traits=traits), traits, _check_cache_time(cache_time))

    def _setup(self, root: str, root_cs: Coordsys, traits: Traits,
               cache_time: float = DEFAULT_CACHE_TIME) -> None:
        self._root = root
        self._traits = traits
        self._cache_time = cache_time
        self._is_4x4 = traits.tf_shape == (4, 4)
        self._reg_setup(root, root_cs)

    # -- the registry -------------------------------------------------------------------

    @property
    def root(self) -> str:
        """Name of the root frame."""
        return self._root

    @property
    def traits(self) -> Traits:
        """The traits of every frame."""
        return self._traits

    @property
    def cache_time(self) -> float:
        """``cache_time`` given to each frame this registry creates (each
        frame's own ``Coordsys.cache_time`` may be changed afterwards)."""
        return self._cache_time

    @property
    def names(self) -> list[str]:
        """Frame names, parents before children (a new list)."""
        return self._reg_names()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return self._reg_len()

    def __contains__(self, name: object) -> bool:
        return self._reg_contains(name)

    def __getitem__(self, name: str) -> Coordsys:
        """The ``Coordsys`` of frame ``name`` (``KeyError`` if unknown)."""
        return self._reg_get(name)

    def name_of(self, cs: Coordsys | WCS_t) -> str:
        """The name under which ``cs`` (or a handle linked to it) is registered.

        Parameters
        ----------
        cs : Coordsys or WCS
            A handle on a frame of this registry.

        Returns
        -------
        str
            The frame's name.

        Raises
        ------
        KeyError
            ``cs`` is not a frame of this registry.
        """
        name = self._reg_name_of(cs)
        if name is None:
            raise KeyError(f"{cs!r} is not a frame of this registry")
        return name

    def parent_of(self, name: str) -> str | None:
        """Name of the parent frame of ``name``.

        Parameters
        ----------
        name : str
            A frame name.

        Returns
        -------
        str or None
            The parent's name; None for the root (or a frame whose parent is
            not registered).

        Raises
        ------
        KeyError
            An unknown frame.
        """
        return self._reg_parent_of(name)

    def children_of(self, name: str) -> list[str]:
        """List the frames whose parent is ``name``.

        Parameters
        ----------
        name : str
            A frame name.

        Returns
        -------
        list of str
            The children, in ``iter`` order (a new list).

        Raises
        ------
        KeyError
            An unknown frame.
        """
        return self._reg_children_of(name)

    def is_connected(self, name: str) -> bool:
        """Whether ``name`` was set or added, not only named as a parent.

        Parameters
        ----------
        name : str
            A frame name.

        Returns
        -------
        bool
            False for a frame made by ``set`` as an unknown parent, until it
            is itself ``set`` or ``add``-ed; True otherwise.

        Raises
        ------
        KeyError
            An unknown frame.
        """
        return self._reg_is_connected(name)

    # -- changes ------------------------------------------------------------------------

    def add(self, name: str, parent: str, tf: Any = None) -> Coordsys:
        """Add a new frame ``name`` under the frame ``parent``.

        A name already registered raises ``ValueError``, unless it is an
        unconnected frame (made by ``set``), which this connects: it is moved
        under ``parent`` with ``tf``.

        Parameters
        ----------
        name : str
            The new frame's name.
        parent : str
            A registered frame.
        tf : array_like, optional
            The local transform, of the registry's traits; None: the
            identity.

        Returns
        -------
        Coordsys
            The new frame.

        Raises
        ------
        KeyError
            An unknown ``parent``.
        ValueError
            ``name`` is registered already (and connected), or a bad ``tf``.
        TypeError
            A name that is not a str, or a non-numeric ``tf``.
        """
        if type(name) is not str or type(parent) is not str:
            name, parent = _check_name(name), _check_name(parent, "parent")
        return self._reg_add(name, parent, tf, self._cache_time)

    def set(self, child: str, parent: str, tf: Any, *, stamp: float | None = None) -> Coordsys:
        """Set the frame ``child`` under ``parent`` with local transform ``tf``.

        tf2's ``setTransform``, in one step: ``child`` is created if new.

        Parameters
        ----------
        child, parent : str
            Frame names.  ``child`` is created if new and re-parented if its
            parent changed (the world pose is not kept, and its history is
            cleared: the samples were relative to the old parent).  An
            unknown ``parent`` is created as an unconnected frame under the
            root.  ``child`` becomes connected.
        tf : array_like
            The local transform, of the registry's traits.
        stamp : float, optional
            Seconds: ``tf`` is recorded as a sample (``Coordsys.set_tf``):
            the present transform follows it only when it is the newest, and
            a sample older than ``cache_time`` behind the newest is not
            recorded.

        Returns
        -------
        Coordsys
            The frame ``child``.

        Raises
        ------
        ValueError
            A bad ``tf``, a NaN or infinite ``stamp``, a cycle, the root as
            ``child``; nothing changes.
        TypeError
            A name that is not a str, a stamp that is not one number.
        """
        child = _check_name(child, "child")
        parent = _check_name(parent, "parent")
        if child == parent:
            raise ValueError(f"frame {child!r} cannot be its own parent")
        return self._reg_set(child, parent, tf, stamp, self._cache_time,
                             self._may_move_root)

    #: A ``Frames``'s root is a WCS handle: it has no parent to set.
    _may_move_root = False

    @property
    def _unconnected_parent(self) -> str | None:
        """The registered parent of a new unconnected frame: the root."""
        return self._root

    def set_msg(self, msg: Any, *, static: bool = False) -> Coordsys:
        """Set a frame from a ROS ``geometry_msgs/TransformStamped``.

        It is ``set(child, parent, transforms.from_ros(msg),
        stamp=ninpos.io.ros_stamp(sec, nanosec))``, without a stamp when
        ``static``.  A leading ``/`` is stripped from the frame ids (ROS 1
        style).

        Parameters
        ----------
        msg : object or mapping
            With ``header.frame_id`` (the parent), ``child_frame_id``,
            ``header.stamp`` (``sec`` or ROS 1 ``secs``, ``nanosec`` or
            ``nsecs``) and ``transform``.
        static : bool, optional
            A ``/tf_static`` message: the transform is set without a stamp.

        Returns
        -------
        Coordsys
            The frame ``child_frame_id``.

        Raises
        ------
        ValueError
            A missing or bad field, named; nothing changes.
        """
        child, parent, tf, stamp = tf_stamped(msg, static)   # the rules of ninpos._ros
        if child == parent:                 # (frame ids are plain str: set's checks, short)
            raise ValueError(f"frame {child!r} cannot be its own parent")
        return self._reg_set(child, parent, tf, stamp, self._cache_time, self._may_move_root)

    def set_series(self, child: str, parent: str, stamps: npt.ArrayLike,
                   tfs: npt.ArrayLike) -> Coordsys | None:
        """``set(child, parent, tfs[k], stamp=stamps[k])`` for every ``k``, in
        one call (``Coordsys.set_tf_series`` records the samples in C).

        ``child`` is created if new, or re-parented if its parent changed (its
        history is cleared first: the samples were relative to the old
        parent), and becomes connected; an unknown ``parent`` is created as
        an unconnected frame.  Order, duplicates, ``cache_time`` and the
        present transform are exactly those of the loop of ``set``.

        Parameters
        ----------
        child, parent : str
            Frame names.
        stamps : array_like, shape (T,)
            Finite float seconds, any order.
        tfs : array_like, shape (T,) + traits.tf_shape
            The local transforms, each as ``set`` takes ``tf``.

        Returns
        -------
        Coordsys or None
            The child's ``Coordsys``.  An empty series changes nothing and
            returns the child's ``Coordsys``, or None when it is unknown.

        Raises
        ------
        ValueError
            A bad stamp or transform (naming the first bad index), shapes that
            do not match, a cycle, the root as ``child``, or ``child ==
            parent``.  Everything is checked first: a rejected call changes
            nothing.
        TypeError
            A name that is not a str, or non-numeric arrays.
        """
        from ninpos._coordsys import _check_tf_series  # type: ignore[attr-defined]

        child = _check_name(child, "child")
        parent = _check_name(parent, "parent")
        if child == parent:
            raise ValueError(f"frame {child!r} cannot be its own parent")
        if _check_tf_series(self._traits, stamps, tfs) == 0:      # checks everything
            return self[child] if child in self else None
        st = as_real_f64(stamps, "stamps")
        m = as_real_f64(tfs, "tfs")
        # Created with any valid transform, or re-parented (its history
        # cleared), then the series recorded: one step of the registry.
        return self._reg_set(child, parent, m[0], None, self._cache_time,
                             self._may_move_root, (st, m))

    def clear_history(self) -> None:
        """Drop every frame's samples (``Coordsys.clear_history``): for a bag
        that loops or a simulation that resets.  Present transforms stay."""
        for cs in self._reg_handles():
            cs.clear_history()

    def remove(self, name: str) -> None:
        """Remove the frame ``name``, which must have no children.

        Handles on it stay valid.  O(1).

        Parameters
        ----------
        name : str
            A registered frame.

        Raises
        ------
        KeyError
            An unknown frame.
        ValueError
            The frame has children, or is the root.
        """
        self._reg_remove(name)

    # -- queries ------------------------------------------------------------------------

    def lookup(self, target: str, source: str, *, stamp: float | Literal["latest"] | None = None,
               src_stamp: float | None = None, fixed: str | None = None,
               hop_limit: int | None = None) -> CoordTf:
        """Look up the transform from ``source`` to ``target``.

        ``mapCS(fr[source], fr[target], stamp=stamp)``, in tf2's
        ``lookupTransform(target, source, time)`` order.

        Parameters
        ----------
        target, source : str
            Frame names.
        stamp : float or "latest", optional
            A stamped walk: each frame contributes ``tf_at(stamp)``, locks
            not used.
        src_stamp : float, optional
            With ``fixed`` (a frame name), tf2's time travel: ``source`` at
            ``src_stamp``, through ``fixed``, to ``target`` at ``stamp``.
        fixed : str, optional
            The frame that does not move between ``src_stamp`` and
            ``stamp`` (given with ``src_stamp``).
        hop_limit : int, optional
            Hops allowed to each walk (default
            ``ninpos.pos_offset_default_hop_limit``).

        Returns
        -------
        CoordTf
            Maps coordinates in ``source`` to coordinates in ``target``.

        Raises
        ------
        ConnectivityError
            A path used crosses the edge from an unconnected frame to the root.
        ExtrapolationError
            A frame holds no data at the stamp.
        HopLimitExceededError
            A walk needs more than ``hop_limit`` hops.
        KeyError
            An unknown name.
        """
        limit = pos_offset_default_hop_limit if hop_limit is None else hop_limit
        src = self[source]
        dst = self[target]
        if fixed is None:
            self._check_connected(target, source)
            if src_stamp is None:
                return mapCS(src, dst, hop_limit=limit, stamp=stamp)
            # refused there:
            return mapCS(src, dst, hop_limit=limit, stamp=stamp, src_stamp=src_stamp)
        fcs = self[fixed]
        self._check_connected(fixed, source)
        self._check_connected(target, fixed)
        return mapCS(src, dst, hop_limit=limit, stamp=stamp, src_stamp=src_stamp, fixed=fcs)

    def lookup_series(self, target: str, source: str, stamps: npt.ArrayLike, *,
                      out: npt.NDArray[np.float64] | None = None,
                      hop_limit: int | None = None) -> npt.NDArray[np.float64]:
        """The transforms from ``source`` to ``target`` at each of ``stamps``
        (tf2's ``lookupTransform(target, source, t)`` for every ``t``), in one
        call: ``ninpos.tf_series(fr[source], fr[target], stamps, out=out)``.

        Parameters
        ----------
        target, source : str
            Frame names.
        stamps : array_like, shape (T,)
            Finite float seconds, any order.
        out : ndarray, optional
            C-contiguous writeable float64 array of shape ``(T,) + tf_shape``.
        hop_limit : int, optional
            Hops allowed to each side of the path (default
            ``ninpos.pos_offset_default_hop_limit``).

        Returns
        -------
        ndarray
            ``(T,) + traits.tf_shape`` (``out`` if given).

        Raises
        ------
        KeyError
            An unknown name.
        ConnectivityError
            The path crosses the edge from an unconnected frame to the root
            (as ``lookup``).
        ExtrapolationError
            A stamp is outside the samples of a frame on the path; nothing is
            written into ``out``.
        ValueError
            Bad stamps or ``out``.
        """
        from ninpos._transform import tf_series

        src = self[source]
        dst = self[target]
        self._check_connected(target, source)
        limit = pos_offset_default_hop_limit if hop_limit is None else hop_limit
        return tf_series(src, dst, stamps, out=out, hop_limit=limit)  # type: ignore[no-any-return]

    def twist_series(self, target: str, source: str, stamps: npt.ArrayLike, *,
                     dt: float = 0.01) -> npt.NDArray[np.float64]:
        """The velocity of ``source`` in ``target`` at each of ``stamps``,
        from its stamped samples, in one call.

        With ``p1, R1`` and ``p2, R2`` the position and rotation of
        ``source`` in ``target`` (``lookup_series``) at ``t1 = t - dt/2`` and
        ``t2 = t + dt/2``: ``v = (p2 - p1) / dt`` and ``w = log(R2 R1^T) /
        dt`` (a rotation vector), both in ``target``'s axes.  A window that
        leaves the data (where every history on the path has samples) at
        either end is shifted inside it, keeping its length ``dt``.  A path
        of frames without samples gives zeros.  Computed in C: two
        ``tf_series`` passes and the rotation log (accurate near 0 and pi).

        Parameters
        ----------
        target, source : str
            Frame names.
        stamps : array_like, shape (T,)
            Finite float seconds, any order, within the data of the path.
        dt : float, optional
            Seconds between the two ends of each window (default 0.01).

        Returns
        -------
        ndarray
            ``(T, 6)``: ``v`` (3 values) then ``w`` (3 values) per stamp.

        Raises
        ------
        KeyError
            An unknown name.
        ConnectivityError
            The path crosses the edge from an unconnected frame to the root.
        ExtrapolationError
            A stamp outside the data of the path, or data spanning less
            than ``dt``.
        TypeError
            Frames that are not Rigid3; a ``dt`` or stamps that are not
            real numbers.
        ValueError
            ``dt <= 0``, NaN or infinite; bad stamps.

        Examples
        --------
        >>> import numpy as np
        >>> from ninpos import Frames, transforms
        >>> fr = Frames()
        >>> ts = np.linspace(0.0, 1.0, 11)
        >>> _ = fr.set_series("cart", "world", ts, transforms.translation(
        ...     np.c_[2.0 * ts, np.zeros(11), np.zeros(11)]))
        >>> fr.twist_series("world", "cart", [0.5, 1.0]).round(6)
        array([[2., 0., 0., 0., 0., 0.],
               [2., 0., 0., 0., 0., 0.]])
        """
        from ninpos._motion import twist_series

        src = self[source]
        dst = self[target]
        step = _check_dt(dt)
        self._check_connected(target, source)
        return twist_series(src, dst, stamps, step)

    def lookup_twist(self, target: str, source: str, *, stamp: float,
                     dt: float = 0.01) -> tuple[npt.NDArray[np.float64],
                                                npt.NDArray[np.float64]]:
        """Velocity ``(v, w)`` of ``source`` in ``target`` at ``stamp``.

        ``twist_series(target, source, [stamp], dt=dt)`` split into the
        linear and the angular velocity, with the same rules and errors.

        Parameters
        ----------
        target, source : str
            Frame names.
        stamp : float
            Seconds (keyword only).
        dt : float, optional
            The step of the finite difference, as in ``twist_series``.

        Returns
        -------
        v : ndarray
            Linear velocity ``(3,)``, in ``target``'s axes.
        w : ndarray
            Angular velocity ``(3,)``, in ``target``'s axes.

        Raises
        ------
        TypeError
            A ``stamp`` that is not one number.
        ValueError
            A NaN or infinite ``stamp``, or a bad ``dt``.
        """
        t = _check_stamp(stamp)
        tw = self.twist_series(target, source, [t], dt=dt)[0]
        return tw[:3].copy(), tw[3:].copy()

    def can_lookup(self, target: str, source: str, *,
                   stamp: float | Literal["latest"] | None = None,
                   hop_limit: int | None = None) -> bool:
        """Whether ``lookup(target, source, ...)`` would succeed.

        tf2's ``canTransform``.  It never raises a ``LookupError``: an
        unknown name, an unconnected path, a walk beyond the hop limit or an
        extrapolation give False.

        Parameters
        ----------
        target, source : str
            Frame names.
        stamp : float or "latest", optional
            As for ``lookup``.
        hop_limit : int, optional
            As for ``lookup``.

        Returns
        -------
        bool
            True when the look-up would succeed.

        Raises
        ------
        ValueError
            A NaN or infinite ``stamp``.
        """
        from ninpos.errors import HopLimitExceededError

        try:
            self.lookup(target, source, stamp=stamp, hop_limit=hop_limit)
        except (LookupError, HopLimitExceededError):
            return False
        return True

    def _check_connected(self, target: str, source: str) -> None:
        name = self._reg_unconnected_on_path(target, source)
        if name is not None:
            raise ConnectivityError(
                f"cannot look up {target!r} <- {source!r}: frame {name!r} is "
                f"unconnected (it was named as a parent but never set)")

    def poses(self, *, names: Iterable[str] | None = None,
              out: npt.NDArray[np.float64] | None = None,
              stamp: float | Literal["latest"] | None = None,
              hop_limit: int | None = None) -> npt.NDArray[np.float64]:
        """World poses of the frames ``names`` (default: all, in ``iter`` order).

        One pass over the tree, in one step for the other threads: each
        frame is composed once from its parent's pose, in C, under the
        registry's lock (each node read once, where it lies).  A
        locked frame's pose is its cache, as in a walk, so each pose equals
        ``fr[name].tf_to_WCS()``.

        Parameters
        ----------
        names : iterable of str, optional
            The frames (keyword only); only they and their ancestors are
            computed.
        out : ndarray, optional
            A C-contiguous float64 array of the result's shape.
        stamp : float or "latest", optional
            The stamped poses: each frame's ``tf_to_WCS(stamp=stamp)`` (every
            frame on the way contributes its ``tf_at(stamp)``; locks are not
            used).  A time in seconds is one pass as well.  ``"latest"`` is
            resolved per frame, so that each frame is at its own path's
            newest common time: one stamped walk per frame.
        hop_limit : int, optional
            Hops allowed to any frame's walk; default: no limit.

        Returns
        -------
        ndarray
            ``(n,) + traits.tf_shape``, one pose a frame (``out`` when
            given).

        Raises
        ------
        ExtrapolationError
            A frame has no data at ``stamp`` (``out`` is left untouched).
        HopLimitExceededError
            A frame's walk needs more than ``hop_limit`` hops.
        KeyError
            An unknown name in ``names``.
        TypeError
            ``names`` is a str, or ``out`` is not an ndarray.
        ValueError
            ``out`` has another shape or dtype, is read-only or not
            C-contiguous.
        """
        if isinstance(names, str):
            raise TypeError("names must be an iterable of frame names, not a str")
        limit = _hop_limit(hop_limit)
        if stamp is None and names is None and hop_limit is None and self._is_4x4:
            if out is None:
                return self._reg_fresh_poses()   # the common call
            check_out_f64(out, (len(self), 4, 4))
            while not self._reg_poses_into(out):    # the registry changed size meanwhile
                check_out_f64(out, (len(self), 4, 4))
            return out
        if isinstance(stamp, str) and stamp == "latest":
            return self._deliver(self._reg_latest_poses(names, limit), None, out)
        t = None if stamp is None else _check_stamp(stamp)
        buf, sel = self._reg_poses(names, t, limit)
        return self._deliver(buf, sel, out)

    def _deliver(self, buf: npt.NDArray[np.float64], sel: npt.NDArray[np.intp] | None,
                 out: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
        """The rows ``sel`` of ``buf`` (all when None) in the traits' shape,
        into ``out`` when given (checked here, before it is written)."""
        m = buf if sel is None else buf[sel]
        shape = self._traits.tf_shape
        if shape == (3,):
            res = m[:, :3, 3]
        elif shape == (3, 3):
            res = m[:, [0, 1, 3]][:, :, [0, 1, 3]]
        else:
            res = m
        if out is None:
            return np.ascontiguousarray(res)
        check_out_f64(out, res.shape)
        out[...] = res
        return out

    # -- copies -------------------------------------------------------------------------

    def _state(self) -> tuple[Any, ...]:
        """Picklable state, taken in one step: names in ``iter`` order, the
        pickled state of their nodes (None for a WCS handle) and parents (a
        position in that order, or the parent handle when it is not
        registered)."""
        names, parents, handles, unconnected, nodes = self._reg_forest(True)
        ups: list[Any] = []
        for cs, up in zip(handles, parents, strict=True):
            if cs.is_wcs:
                ups.append(None)
            elif up >= 0 and not handles[up].is_wcs:
                ups.append(up)
            else:
                ups.append(cs.parent)     # the world, or a Coordsys outside
        return (self._root, self._traits, names, nodes, ups,
                [n for n, u in zip(names, unconnected, strict=True) if u], self._cache_time)

    def _restore(self, state: tuple[Any, ...]) -> None:
        root, traits, names, states, parents, unconnected, cache_time = state
        nodes = [None if st is None else _restore_node(*st) for st in states]
        _registry.relink(nodes, parents)
        handles = [Coordsys(traits=traits) if node is None else _registry.wrap(node)
                   for node in nodes]
        self._setup(root, handles[names.index(root)], traits, cache_time)
        self._reg_restore(names, handles, set(unconnected))

    def __reduce__(self) -> tuple[Any, ...]:
        # Nodes are pickled flat (each without its parent) and linked again:
        # no recursion and no per-frame chain, for trees of any depth.
        return (_restore_frames, (type(self), self._state()))

    def __str__(self) -> str:
        """The tree drawing of ``ninpos.show_tree`` (``repr`` stays one line)."""
        from ninpos._show import show_tree

        return show_tree(self)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} root={self._root!r} {len(self)} frames {self._traits.name}>"

    # -- series (self-contained) ----------------------------------------------------------


def _restore_frames(cls: type[Frames], state: tuple[Any, ...]) -> Frames:
    fr = cls.__new__(cls)
    fr._restore(state)
    return fr

