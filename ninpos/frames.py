"""Named frames: ``Frames``, a registry of named coordinate systems in one tree.

Frames are ordinary ``Coordsys`` nodes: locks, bridges, values and pickling
work on them as on any other.  The registry keeps the names; the structure
(who is whose parent) is the nodes' own, read from them, so a frame moved with
``Coordsys.set_parent`` is seen in its new place.  ``poses()`` gives the world
pose of every frame in one pass over the tree, in C without the GIL
(docs/design.md, "Named frames and robot models").
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ninpos import _poses
from ninpos._coordsys import Coordsys, WCS_t
from ninpos._ros import tf_stamped
from ninpos._status import _check_stamp  # type: ignore[import-not-found]
from ninpos._transform import CoordTf, mapCS
from ninpos.errors import ConnectivityError
from ninpos.traits import Rigid3, Traits

__all__ = ["Frames"]


def _check_name(name: object, what: str = "name") -> str:
    if not isinstance(name, str):
        raise TypeError(f"frame {what} must be a str, got {type(name).__name__}")
    return name


class Frames:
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
      kept) and moves.  An unknown ``parent`` is created as an *unconnected*
      frame under the root; a ``lookup`` whose path uses the edge from an
      unconnected frame to the root raises ``ConnectivityError``.  A frame
      becomes connected when it is itself ``set`` or ``add``-ed.
    * ``fr.poses()`` composes each frame once from its parent's pose (one
      pass, no hop limit, no recursion); a locked frame's pose is its cache,
      as in a walk, so ``poses()[i]`` equals ``fr[names[i]].tf_to_WCS()``.
    * Time (docs/design.md, "Named frames and robot models"): ``set(...,
      stamp=t)`` records a sample (``Coordsys.set_tf``), ``lookup(...,
      stamp=t)`` and ``poses(stamp=t)`` use each frame's ``tf_at(t)``, locks
      not used.  ``set`` that re-parents a frame clears its history: its
      samples were relative to the old parent.  ``set_msg`` takes a ROS
      ``TransformStamped``.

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
                 cache_time: float = 10.0) -> None:
        _check_name(root, "root")
        if not isinstance(traits, Traits):
            raise TypeError(f"traits must be a ninpos.traits.Traits, got {type(traits).__name__}")
        root_cs = Coordsys(traits=traits)
        # The node's own setter is the one rule for a valid cache_time.
        probe = Coordsys(root_cs, traits.identity())
        probe.cache_time = cache_time
        self._setup(root, root_cs, traits, probe.cache_time)

    def _setup(self, root: str, root_cs: Coordsys, traits: Traits,
               cache_time: float = 10.0) -> None:
        self._root = root
        self._traits = traits
        self._cache_time = cache_time
        self._identity = traits.identity()
        self._is_4x4 = traits.tf_shape == (4, 4)
        self._cs: dict[str, Coordsys] = {root: root_cs}
        self._name_of: dict[Coordsys, str] = {root_cs: root}
        self._unconnected: set[str] = set()
        self._tree: Any = None          # _poses.Tree of the current structure, or None
        self._tree_names: list[str] = []

    # -- structure ----------------------------------------------------------------------

    def _structure(self) -> Any:
        """The current ``Tree`` (rebuilt when frames were added, removed or
        re-parented since it was made)."""
        tree = self._tree
        if tree is None or not tree.is_current():
            names = list(self._cs)
            tree = _poses.build_tree([self._cs[name] for name in names])
            self._tree_names = [names[i] for i in tree.order]
            self._tree_parent = {names[i]: (names[p] if p >= 0 else None)
                                 for i, p in enumerate(tree.parent)}
            self._tree = tree
        return tree

    def _frame(self, name: object, what: str = "frame") -> Coordsys:
        try:
            return self._cs[name]  # type: ignore[index]
        except (KeyError, TypeError):
            raise KeyError(f"unknown {what} {name!r}") from None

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

    def _new(self, parent: Coordsys, tf: Any, name: str) -> Coordsys:
        cs = Coordsys(parent, tf, name=name)
        if self._cache_time != 10.0:
            cs.cache_time = self._cache_time
        return cs

    @property
    def names(self) -> list[str]:
        """Frame names, parents before children (a new list)."""
        self._structure()
        return list(self._tree_names)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self._cs)

    def __contains__(self, name: object) -> bool:
        try:
            return name in self._cs
        except TypeError:
            return False

    def __getitem__(self, name: str) -> Coordsys:
        """The ``Coordsys`` of frame ``name`` (``KeyError`` if unknown)."""
        return self._frame(name)

    def name_of(self, cs: Coordsys | WCS_t) -> str:
        """The name under which ``cs`` (or a handle linked to it) is registered."""
        try:
            return self._name_of[cs]  # type: ignore[index]
        except (KeyError, TypeError):
            raise KeyError(f"{cs!r} is not a frame of this registry") from None

    def parent_of(self, name: str) -> str | None:
        """Name of the parent frame; None for the root (or a frame whose
        parent is not registered)."""
        self._frame(name)
        self._structure()
        return self._tree_parent[name]

    def children_of(self, name: str) -> list[str]:
        """Names of the frames whose parent is ``name``, in ``iter`` order."""
        self._frame(name)
        self._structure()
        return [n for n in self._tree_names if self._tree_parent[n] == name]

    def is_connected(self, name: str) -> bool:
        """False for a frame made by ``set`` as an unknown parent, until it is
        itself ``set`` or ``add``-ed."""
        self._frame(name)
        return name not in self._unconnected

    # -- changes ------------------------------------------------------------------------

    def _register(self, name: str, cs: Coordsys) -> None:
        self._cs[name] = cs
        self._name_of[cs] = name
        self._tree = None

    def add(self, name: str, parent: str, tf: Any = None) -> Coordsys:
        """A new frame ``name`` under the frame ``parent`` with local transform
        ``tf`` (identity when None); returns its ``Coordsys``.

        A name already registered raises ``ValueError``, unless it is an
        unconnected frame (made by ``set``), which this connects: it is moved
        under ``parent`` with ``tf``.  An unknown parent raises ``KeyError``.
        """
        if type(name) is not str:
            _check_name(name)
        frames = self._cs
        pcs = frames.get(parent) if type(parent) is str else None
        if pcs is None:
            pcs = self._frame(parent, "parent frame")
        if name in frames:
            if name not in self._unconnected:
                raise ValueError(f"frame {name!r} already exists")
            self._place(name, pcs, self._identity if tf is None else tf)
            return frames[name]
        cs = self._new(pcs, self._identity if tf is None else tf, name)
        frames[name] = cs                   # _register, inline: the build loop
        self._name_of[cs] = name
        self._tree = None
        return cs

    def set(self, child: str, parent: str, tf: Any, *, stamp: float | None = None) -> Coordsys:
        """tf2's ``setTransform``: the frame ``child`` becomes ``parent``'s
        child with local transform ``tf``; returns its ``Coordsys``.

        ``child`` is created if new and re-parented if its parent changed (the
        world pose is not kept, and its history is cleared: the samples were
        relative to the old parent).  An unknown ``parent`` is created as an
        unconnected frame under the root.  ``child`` becomes connected.

        With ``stamp`` (float seconds), ``tf`` is recorded as a sample
        (``Coordsys.set_tf``): the present transform follows it only when it
        is the newest, and a sample older than ``cache_time`` behind the
        newest is not recorded.  A rejected call (bad ``tf``, a NaN or
        infinite ``stamp``, a cycle, the root as ``child``) raises
        ``ValueError`` and changes nothing.
        """
        _check_name(child, "child")
        _check_name(parent, "parent")
        if child == self._root:
            raise ValueError(f"the root frame {child!r} has no parent to set")
        if child == parent:
            raise ValueError(f"frame {child!r} cannot be its own parent")
        m = self._traits.validate(tf)
        if stamp is not None:
            stamp = _check_stamp(stamp)
        pcs = self._cs.get(parent)
        if pcs is None:                 # a new parent cannot close a cycle
            pcs = self._new(self._cs[self._root], self._identity, parent)
            self._register(parent, pcs)
            self._unconnected.add(parent)
        if child in self._cs:
            self._place(child, pcs, m, stamp)
        else:
            cs = self._new(pcs, m, child)
            if stamp is not None:
                cs.set_tf(m, stamp)
            self._register(child, cs)
        return self._cs[child]

    def set_msg(self, msg: Any, *, static: bool = False) -> Coordsys:
        """``set`` from a ROS ``geometry_msgs/TransformStamped``: an object or
        mapping with ``header.frame_id`` (the parent), ``child_frame_id``,
        ``header.stamp`` (``sec`` or ROS 1 ``secs``, ``nanosec`` or ``nsecs``)
        and ``transform``.

        It is ``set(child, parent, transforms.from_ros(msg),
        stamp=ninpos.io.ros_stamp(sec, nanosec))``, without a stamp when
        ``static`` (a ``/tf_static`` message).  A leading ``/`` is stripped
        from the frame ids (ROS 1 style).  A missing or bad field raises
        ``ValueError`` naming it, and nothing changes.
        """
        child, parent, tf, stamp = tf_stamped(msg, static)   # the rules of ninpos._ros
        return self.set(child, parent, tf, stamp=stamp)

    def clear_history(self) -> None:
        """Drop every frame's samples (``Coordsys.clear_history``): for a bag
        that loops or a simulation that resets.  Present transforms stay."""
        for cs in self._cs.values():
            cs.clear_history()

    def _place(self, name: str, pcs: Coordsys, tf: Any, stamp: float | None = None) -> None:
        """Move the registered ``name`` under ``pcs`` with ``tf`` (a sample at
        ``stamp`` when given); connects it.  Nothing changes if ``tf`` or the
        new parent is refused.  A frame re-parented loses its history: its
        samples were relative to the old parent."""
        cs = self._cs[name]
        m = self._traits.validate(tf)
        if cs.parent != pcs:
            cs.set_parent(pcs)          # refuses a cycle, changing nothing
            cs.clear_history()
            self._tree = None
        if stamp is None:
            cs.tf = m
        else:
            cs.set_tf(m, stamp)
        self._unconnected.discard(name)

    def remove(self, name: str) -> None:
        """Remove the frame ``name``, which must have no children
        (``ValueError`` otherwise, and for the root).  Handles on it stay valid."""
        cs = self._frame(name)
        if name == self._root:
            raise ValueError(f"cannot remove the root frame {name!r}")
        if self.children_of(name):
            raise ValueError(f"frame {name!r} has children: {self.children_of(name)}")
        del self._cs[name]
        del self._name_of[cs]
        self._unconnected.discard(name)
        self._tree = None

    # -- queries ------------------------------------------------------------------------

    def _up_path(self, name: str) -> list[str]:
        path = [name]
        while True:
            up = self._tree_parent[path[-1]]
            if up is None:
                return path
            path.append(up)

    def lookup(self, target: str, source: str, *, stamp: float | Literal["latest"] | None = None,
               src_stamp: float | None = None, fixed: str | None = None) -> CoordTf:
        """``mapCS(fr[source], fr[target], stamp=stamp)``: the transform from
        ``source`` to ``target`` (tf2's ``lookupTransform(target, source,
        time)`` order).

        ``stamp`` (float seconds, or ``"latest"``) makes it a stamped walk:
        each frame contributes ``tf_at(stamp)``, locks not used.  With
        ``src_stamp`` and ``fixed`` (a frame name) it is tf2's time travel:
        ``source`` at ``src_stamp``, through ``fixed``, to ``target`` at
        ``stamp``.

        Raises ``ConnectivityError`` when a path used crosses the edge from an
        unconnected frame to the root; ``ExtrapolationError`` when a frame
        holds no data at the stamp; ``KeyError`` for an unknown name.
        """
        src = self._frame(source)
        dst = self._frame(target)
        if fixed is None:
            if self._unconnected:
                self._check_connected(target, source)
            if src_stamp is None:
                return mapCS(src, dst, stamp=stamp)
            return mapCS(src, dst, stamp=stamp, src_stamp=src_stamp)   # mapCS refuses it
        fcs = self._frame(fixed)
        if self._unconnected:
            self._check_connected(fixed, source)
            self._check_connected(target, fixed)
        return mapCS(src, dst, stamp=stamp, src_stamp=src_stamp, fixed=fcs)

    def can_lookup(self, target: str, source: str, *,
                   stamp: float | Literal["latest"] | None = None) -> bool:
        """True when ``lookup(target, source, stamp=stamp)`` would succeed
        (tf2's ``canTransform``).  It never raises a ``LookupError``: an
        unknown name, an unconnected path, a hop limit or an extrapolation
        give False.  A NaN or infinite ``stamp`` still raises ``ValueError``.
        """
        try:
            self.lookup(target, source, stamp=stamp)
        except LookupError:
            return False
        return True

    def _check_connected(self, target: str, source: str) -> None:
        self._structure()
        a, b = self._up_path(source), self._up_path(target)
        common = set(a) & set(b)
        for path in (a, b):
            for name in path:
                if name in common:
                    break
                if name in self._unconnected:
                    raise ConnectivityError(
                        f"cannot look up {target!r} <- {source!r}: frame {name!r} is "
                        f"unconnected (it was named as a parent but never set)")

    def poses(self, *, names: Iterable[str] | None = None,
              out: npt.NDArray[np.float64] | None = None,
              stamp: float | Literal["latest"] | None = None) -> npt.NDArray[np.float64]:
        """World poses of the frames ``names`` (default: all, in ``iter``
        order), an array ``(n,) + traits.tf_shape``.

        One pass over the tree: each frame is composed once from its parent's
        pose, in C without the GIL (what the pass reads is copied under the
        GIL first).  A locked frame's pose is its cache, as in a walk, so each
        pose equals ``fr[name].tf_to_WCS()``; there is no hop limit.
        ``out`` is a C-contiguous float64 array of the result's shape.

        With ``stamp`` these are the stamped poses: each frame's
        ``tf_to_WCS(stamp=stamp)`` (every frame on the way contributes its
        ``tf_at(stamp)``; locks are not used).  A time in seconds is one pass
        as well, over the selected frames and their ancestors only.
        ``"latest"`` is resolved per frame, so that each frame is at its own
        path's newest common time: one stamped walk per frame.  An
        ``ExtrapolationError`` leaves ``out`` untouched.
        """
        if stamp == "latest":
            # Resolved per frame: each frame's pose is at its own path's time,
            # so a parent's pose cannot be shared.
            return self._walked_poses(names, out, stamp)
        t = None if stamp is None else _check_stamp(stamp)
        if (t is None and names is None and out is None and self._tree is not None
                and self._is_4x4):
            fresh = _poses.fresh_poses(self._tree)   # the common call, short
            if fresh is not None:
                return fresh
        tree = self._structure()
        sel = None if names is None else self._positions(names)
        # Into ``out`` directly only where the pass cannot stop for want of
        # data (``out`` is left untouched then).
        full = self._is_4x4 and sel is None and t is None
        n = tree.n if sel is None else len(sel)
        shape = (n,) + self._traits.tf_shape
        if out is not None:
            _check_out(out, shape)
        if full:
            buf = out if out is not None else np.empty(shape)
        else:
            buf = np.empty((tree.n, 4, 4))
        while (rc := _poses.tree_poses(tree, buf, t, sel)) == 1:
            tree = self._structure()        # re-parented meanwhile: a new order
            if sel is not None:
                sel = self._positions(names)  # type: ignore[arg-type]
        if rc == 2:   # a frame has no data at t: its walk raises, naming it
            assert t is not None            # only a stamped pass can lack data
            return self._walked_poses(names, out, t)
        return buf if full else self._select(buf, sel, out)

    def _walked_poses(self, names: Iterable[str] | None,
                      out: npt.NDArray[np.float64] | None,
                      stamp: float | Literal["latest"]) -> npt.NDArray[np.float64]:
        """The stamped walk of each frame (``tf_to_WCS(stamp=stamp)``)."""
        self._structure()
        sel = self._tree_names if names is None else \
            [self._tree_names[k] for k in self._positions(names)]
        shape = (len(sel),) + self._traits.tf_shape
        if out is not None:
            _check_out(out, shape)
        res = np.empty(shape)
        for k, name in enumerate(sel):
            self._cs[name].tf_to_WCS(sys.maxsize, out=res[k], stamp=stamp)
        if out is None:
            return res
        out[...] = res
        return out

    def _positions(self, names: Iterable[str]) -> npt.NDArray[np.intp]:
        if isinstance(names, str):
            raise TypeError("names must be an iterable of frame names, not a str")
        self._structure()
        where = {name: k for k, name in enumerate(self._tree_names)}
        sel = []
        for name in names:
            k = where.get(name) if isinstance(name, str) else None
            if k is None:
                raise KeyError(f"unknown frame {name!r}")
            sel.append(k)
        return np.asarray(sel, dtype=np.intp)

    def _select(self, buf: npt.NDArray[np.float64], sel: npt.NDArray[np.intp] | None,
                out: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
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
        out[...] = res
        return out

    # -- copies -------------------------------------------------------------------------

    def _state(self) -> tuple[Any, ...]:
        """Picklable state: names in ``iter`` order, their nodes (None for a
        WCS handle) and parents (a position in that order, or the parent
        handle when it is not registered)."""
        self._structure()
        names = list(self._tree_names)
        at = {name: k for k, name in enumerate(names)}
        nodes: list[Any] = []
        parents: list[Any] = []
        for name in names:
            cs = self._cs[name]
            up = self._tree_parent[name]
            nodes.append(None if cs.is_wcs else _poses.node_of(cs))
            if cs.is_wcs:
                parents.append(None)
            elif up is not None and not self._cs[up].is_wcs:
                parents.append(at[up])
            else:
                parents.append(cs.parent)     # the world, or a Coordsys outside
        return (self._root, self._traits, names, nodes, parents, sorted(self._unconnected),
                self._cache_time)

    def _restore(self, state: tuple[Any, ...]) -> None:
        root, traits, names, nodes, parents, unconnected = state[:6]
        cache_time = state[6] if len(state) > 6 else 10.0
        _poses.relink(nodes, parents)
        handles = [Coordsys(traits=traits) if node is None else _poses.wrap(node)
                   for node in nodes]
        self._setup(root, handles[names.index(root)], traits, cache_time)
        for name, cs in zip(names, handles, strict=True):
            if name != root:
                self._register(name, cs)
        self._unconnected = set(unconnected)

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
        stamps : array_like, shape (T,)
            Finite float seconds, any order.
        tfs : array_like, shape (T,) + traits.tf_shape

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

        _check_name(child, "child")
        _check_name(parent, "parent")
        if child == self._root:
            raise ValueError(f"the root frame {child!r} has no parent to set")
        if child == parent:
            raise ValueError(f"frame {child!r} cannot be its own parent")
        cs = self._cs.get(child)
        pcs = self._cs.get(parent)
        if cs is not None and pcs is not None and cs.parent == pcs:
            cs.set_tf_series(stamps, tfs)        # checks everything, then records
            if np.size(stamps):
                self._unconnected.discard(child)
            return cs
        if _check_tf_series(self._traits, stamps, tfs) == 0:
            return cs
        # Create or re-parent (set refuses a cycle and changes nothing), with
        # any valid transform: the cleared or new history's first sample is
        # the newest, so the present follows the series.
        cs = self.set(child, parent, np.asarray(tfs, dtype=np.float64)[0])
        cs.set_tf_series(stamps, tfs)
        return cs

    def lookup_series(self, target: str, source: str, stamps: npt.ArrayLike, *,
                      out: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]:
        """The transforms from ``source`` to ``target`` at each of ``stamps``
        (tf2's ``lookupTransform(target, source, t)`` for every ``t``), in one
        call: ``ninpos.tf_series(fr[source], fr[target], stamps, out=out)``.

        Parameters
        ----------
        target, source : str
        stamps : array_like, shape (T,)
            Finite float seconds, any order.
        out : ndarray, optional
            C-contiguous writeable float64 array of shape ``(T,) + tf_shape``.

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

        src = self._frame(source)
        dst = self._frame(target)
        if self._unconnected:
            self._check_connected(target, source)
        return tf_series(src, dst, stamps, out=out)  # type: ignore[no-any-return]


def _restore_frames(cls: type[Frames], state: tuple[Any, ...]) -> Frames:
    fr = cls.__new__(cls)
    fr._restore(state)
    return fr


def _check_out(out: object, shape: tuple[int, ...]) -> None:
    if not isinstance(out, np.ndarray):
        raise TypeError(f"out must be a NumPy array, got {type(out).__name__}")
    if out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous \
            or not out.flags.writeable:
        raise ValueError(f"out must be a writable C-contiguous float64 array of shape {shape}, "
                         f"got {out.dtype} {out.shape}")

