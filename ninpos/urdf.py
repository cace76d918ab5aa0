"""Robot models from URDF: ``load_urdf``, ``Model`` and ``Joint``.

A ``Model`` is a ``Frames`` whose frames are the URDF's links, root link
first.  The joints that move (revolute, continuous, prismatic, and mimics of
them) are kept in C arrays (type, origin, unit axis, which value of ``q`` they
read, mimic multiplier and offset): ``set_q`` writes each moving link's local
transform ``origin @ motion(value)`` from C, with no Python object per joint,
and ``poses(Q)`` computes world poses for many configurations in one call
without the GIL and without changing the model (docs/design.md, "Named frames
and robot models").

The parser is the standard library's, on documents checked first: a URDF
comes from anyone's repository, so any document type declaration is refused
before anything is parsed (entities expand, an external DTD is read, and even
an internal ``<!ATTLIST>`` default changes the kinematics: it would move every
bare ``<origin/>``).  The values read are checked too: axes are normalised
without overflow (a zero axis of a moving joint is refused), limits must be
ordered, mimic multipliers and offsets finite, and an empty source is refused
rather than taken for a path.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import site
import sys
import sysconfig
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ninpos import _registry, transforms
from ninpos._coordsys import WCS, Coordsys, WCS_t
from ninpos.frames import Frames
from ninpos.traits import Rigid3, as_real_f64, check_out_f64

__all__ = ["Joint", "Model", "example_robots", "load_urdf"]

JOINT_TYPES = ("fixed", "revolute", "continuous", "prismatic", "floating", "planar")
# The joints that move, by their C row type, and the values of q they read:
# one declaration, in ninpos/src/pos_registry.h, mapped by the registry.
_MOVING = _registry.JOINT_CODES
_NQ = _registry.JOINT_NQ
_NV = _registry.JOINT_NV
_ONE_DOF = ("revolute", "continuous", "prismatic")      # one value, an axis; may mimic
_NO_MIMIC_TARGET = ("fixed", "floating", "planar", "ball")
ROOT_JOINT = "root_joint"       # the free joint of load_urdf(floating_base=True)
#: ``Model.jacobian``'s frames and their codes (those of ninpos.capi too).
_JACOBIAN_FRAMES = _registry.JACOBIAN_FRAMES


def _readonly(a: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    a.setflags(write=False)
    return a


_EYE4 = _readonly(np.eye(4))                          # defaults, copied per joint
_X_AXIS = _readonly(np.array([1.0, 0.0, 0.0]))


@dataclass(frozen=True, eq=False, repr=False)
class Joint:
    """A URDF joint (read-only: a frozen dataclass with read-only arrays).

    Parameters
    ----------
    name : str
        Joint name.
    type : str
        One of ``fixed``, ``revolute``, ``continuous``, ``prismatic``,
        ``floating``, ``planar`` (and ``ball``, from formats other than
        URDF).
    parent, child : str
        Link names.
    origin : array_like, shape (4, 4)
        Pose of the joint frame in the parent link (URDF ``xyz`` and
        fixed-axis ``rpy``: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``); kept as
        a read-only float64 copy.
    axis : array_like, shape (3,)
        Unit axis in the joint frame (default x, as in URDF); a read-only
        float64 copy.
    lower, upper : float
        Limits; ``-inf``/``inf`` when absent and for continuous joints.
    mimic : tuple or None
        ``(joint_name, multiplier, offset)``: the value is
        ``multiplier * value(joint_name) + offset``.

    Notes
    -----
    Equality is identity (the arrays have no single truth value); pickling
    makes the arrays read-only again.
    """

    # Slots written out rather than ``slots=True``: the class that option
    # rebuilds breaks the frozen ``__setattr__`` for names that are not
    # fields (a TypeError from ``super()`` instead of FrozenInstanceError,
    # CPython 3.10-3.13).
    __slots__ = ("name", "type", "parent", "child", "origin", "axis", "lower", "upper",
                 "mimic")

    name: str
    type: str
    parent: str
    child: str
    origin: npt.NDArray[np.float64]
    axis: npt.NDArray[np.float64]
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None

    def __post_init__(self) -> None:
        # Frozen: the conversions are set through object.__setattr__.
        for field in ("origin", "axis"):    # a read-only copy, by the rule of array inputs
            a = as_real_f64(getattr(self, field), field)
            object.__setattr__(self, field, _readonly(a.copy()))
        object.__setattr__(self, "lower", float(self.lower))
        object.__setattr__(self, "upper", float(self.upper))

    @classmethod
    def _owning(cls, name: str, type: str, parent: str, child: str,
                origin: npt.NDArray[np.float64], axis: npt.NDArray[np.float64],
                lower: float, upper: float, mimic: tuple[str, float, float] | None) -> Joint:
        """A joint that takes ``origin`` and ``axis`` as they are: read-only
        float64 arrays that nothing else writes (the parser's, made for it or
        shared defaults), with no copy."""
        j = cls.__new__(cls)
        for field, value in (("name", name), ("type", type), ("parent", parent),
                             ("child", child), ("origin", origin), ("axis", axis),
                             ("lower", lower), ("upper", upper), ("mimic", mimic)):
            object.__setattr__(j, field, value)
        return j

    def __reduce__(self) -> tuple[Any, ...]:
        return (Joint, (self.name, self.type, self.parent, self.child, self.origin,
                        self.axis, self.lower, self.upper, self.mimic))

    def __repr__(self) -> str:
        return (f"<Joint {self.name!r} {self.type} {self.parent!r} -> {self.child!r}"
                + (f" mimic={self.mimic[0]!r}>" if self.mimic else ">"))


class Model(Frames):
    """A robot loaded from URDF (``load_urdf``): a ``Frames`` of its links.

    Frames are registered by link name, the root link first; the root link
    sits under the ``parent`` given to ``load_urdf`` (so a link named
    ``world`` is an ordinary link).  A loaded model starts at ``q = 0``.

    Joint values: ``q`` is the concatenation of the values of the actuated
    joints (``joint_names``, in document order; with ``floating_base``,
    ``root_joint`` first): one for a revolute, continuous or prismatic joint,
    7 for a free joint (URDF ``floating``, and ``root_joint``: ``x y z qx
    qy qz qw``, Pinocchio's ``JointModelFreeFlyer``), 3 for a ``planar``
    joint (``x y theta``: a turn about the joint frame's z, then a move in
    its xy-plane, Pinocchio's ``JointModelPlanar``), 4 for a ball joint
    (``qx qy qz qw``).  Quaternions are normalised (``q`` holds them
    normalised); a zero quaternion raises ``ValueError``.  ``nq`` counts the
    values, ``nv`` the velocity coordinates (free 6, planar 3, ball 3,
    others 1).  Mimic joints follow (``multiplier * q_ref + offset``); only
    one-value joints mimic or are mimicked.  Values outside the limits are
    accepted, as Pinocchio does.  A link's ``tf`` set by hand holds until the
    next ``set_q``.  Joint values are real numbers: ``bool``, ``str``,
    ``bytes``, ``complex``, ``datetime64`` and object arrays raise
    ``TypeError``; values whose joint transform would not be finite raise
    ``ValueError``, and nothing changes.

    ``model.set(model.root, parent, tf)`` places the root link under another
    frame (as ``/tf`` does with ``odom -> base_link``); unknown parents are
    created as unconnected frames under the model's own parent, never under
    the root link.  With ``floating_base``, ``set_q`` writes the root link's
    transform under that parent (as for every moving link, a ``tf`` set by
    hand holds until the next ``set_q``).

    Parameters
    ----------
    root : str
        As for ``Frames``: a model is made by ``load_urdf``, which fills an
        empty registry with the robot's links and joints.
    traits : Traits
        As for ``Frames`` (a model is ``Rigid3``).
    cache_time : float
        As for ``Frames``.
    """

    #: The root link may be given a parent (``model.set(model.root, ...)``).
    _may_move_root = True

    @property
    def _unconnected_parent(self) -> str | None:
        """A new unconnected frame hangs from the model's own parent, which
        is not registered: None."""
        return None

    # -- construction (load_urdf) -------------------------------------------------------

    def _build(self, name: str, root: str, links: list[str], joints: tuple[Joint, ...],
               parent: Coordsys | WCS_t, floating_base: bool = False) -> None:
        root_cs = Coordsys(parent, np.eye(4), name=root)
        self._setup(root, root_cs, Rigid3)
        self._robot_name = name
        self._joints = joints
        self._floating_base = floating_base
        by_child = {j.child: j for j in joints}
        for link in links[1:]:
            j = by_child[link]
            self.add(link, j.parent, j.origin)
        self._joints_in_c(links)
        self.set_q(self._neutral)

    def _joints_in_c(self, links: list[str]) -> None:
        """The joint rows over the registered links, and what derives from
        the joints: actuated names, the layout of q, limits, the rows each
        joint moves."""
        self._links = frozenset(links)
        joints = list(self._joints)
        if self._floating_base:
            joints.insert(0, Joint(ROOT_JOINT, "floating", "", links[0], np.eye(4),
                                   np.array([1.0, 0.0, 0.0]), -math.inf, math.inf, None))
        self._joint_by_name = {j.name: j for j in joints}
        actuated = [j for j in joints if j.type in _MOVING and j.mimic is None]
        self._joint_names = tuple(j.name for j in actuated)
        starts = [0, *itertools.accumulate(_NQ[j.type] for j in actuated)]
        nq = starts[-1]
        #: joint name -> (index in joint_names, its slice of q)
        self._q_of = {j.name: (i, slice(starts[i], starts[i + 1]))
                      for i, j in enumerate(actuated)}
        vstarts = [0, *itertools.accumulate(_NV[j.type] for j in actuated)]
        self._nv = vstarts[-1]
        moving = [j for j in joints if j.type in _MOVING]
        reads = [self._q_of[j.mimic[0] if j.mimic else j.name][0] for j in moving]
        self._reg_set_joints(
            [j.child for j in moving],
            [_MOVING[j.type] for j in moving],
            np.array([j.origin for j in moving]).reshape(len(moving), 16),
            np.array([j.axis for j in moving]).reshape(len(moving), 3),
            [starts[i] for i in reads],
            [vstarts[i] for i in reads],
            [j.mimic[1] if j.mimic else 1.0 for j in moving],
            [j.mimic[2] if j.mimic else 0.0 for j in moving],
            [j.mimic is None for j in moving],
            nq, self._nv)
        self._nrows = len(moving)
        self._row_links = [j.child for j in moving]
        # The rows each actuated joint moves: its own and its mimics'.
        rows_of: list[list[int]] = [[] for _ in actuated]
        for row, i in enumerate(reads):
            rows_of[i].append(row)
        self._rows_of_q = rows_of
        # Built as lists, made arrays once (item assignments into arrays,
        # two a joint, cost more than the rest of this function).
        lower, upper = [-math.inf] * nq, [math.inf] * nq
        neutral = [0.0] * nq
        self._quats = []            # start of each quaternion in q
        for j in actuated:
            sl = self._q_of[j.name][1]
            if j.type in _ONE_DOF:
                lower[sl.start], upper[sl.start] = j.lower, j.upper
            elif j.type in ("floating", "ball"):
                self._quats.append(sl.stop - 4)
                neutral[sl.stop - 1] = 1.0          # the identity quaternion
        self._lower = _readonly(np.array(lower, dtype=np.float64))
        self._upper = _readonly(np.array(upper, dtype=np.float64))
        self._neutral = _readonly(np.array(neutral, dtype=np.float64))

    # -- description --------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The robot's name (URDF ``<robot name=...>``)."""
        return self._robot_name

    @property
    def joints(self) -> tuple[Joint, ...]:
        """Every joint, in document order."""
        return self._joints

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The actuated joints (revolute, continuous, prismatic, floating,
        planar, not mimic), in document order (with ``floating_base``,
        ``root_joint`` first): ``q`` is the concatenation of their values."""
        return self._joint_names

    @property
    def nq(self) -> int:
        """Number of joint values: the length of ``q`` (1 per revolute,
        continuous or prismatic joint, 7 per free joint, 3 per planar, 4 per
        ball joint)."""
        return self._neutral.shape[0]

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (1 per revolute, continuous or
        prismatic joint, 6 per free joint, 3 per planar or ball joint)."""
        return self._nv

    def q_slice(self, name: str) -> slice:
        """The entries of ``q`` that joint ``name`` holds.

        Parameters
        ----------
        name : str
            An actuated joint.

        Returns
        -------
        slice
            Its entries of ``q`` (one for a revolute, continuous or
            prismatic joint; 7, 3 or 4 for a free, planar or ball joint).

        Raises
        ------
        KeyError
            A joint with no values of its own (unknown, fixed or a mimic).
        """
        if not isinstance(name, str) or name not in self._q_of:
            raise KeyError(f"joint {name!r} has no values in q")
        return self._q_of[name][1]

    @property
    def lower(self) -> npt.NDArray[np.float64]:
        """Lower limits of the joint values ``(nq,)`` (read-only; ``-inf``
        for free, planar and ball joints)."""
        return self._lower

    @property
    def upper(self) -> npt.NDArray[np.float64]:
        """Upper limits of the joint values ``(nq,)`` (read-only; ``inf``
        for free, planar and ball joints)."""
        return self._upper

    # -- joint values -------------------------------------------------------------------

    @property
    def q(self) -> npt.NDArray[np.float64]:
        """Current joint values ``(nq,)``, a copy (the present: a sample at
        an older stamp leaves it unchanged)."""
        return self._reg_q()

    def _as_q(self, q: Any, ndim: tuple[int, ...] = (1,),
              what: str = "q") -> npt.NDArray[np.float64]:
        if isinstance(q, Mapping):
            raise TypeError(f"{what} must be an array of nq joint values; to set joints by "
                            f"name, use set_joints({{name: value, ...}})")
        a = as_real_f64(q, what)
        if a.ndim not in ndim or a.shape[-1] != self.nq:
            want = "(nq,)" if ndim == (1,) else "(nq,) or (B, nq)"
            raise ValueError(f"{what} must have shape {want} with nq={self.nq}, got {a.shape}")
        if not _registry.all_finite(a):
            raise ValueError(f"{what} must be finite (NaN or inf given)")
        return a

    def set_q(self, q: Any, *, stamp: float | None = None) -> None:
        """Set every actuated joint at once, in one step.

        Parameters
        ----------
        q : array_like, shape (nq,)
            Finite real joint values (see the class docstring for the layout;
            quaternions are normalised).  Mimic joints follow.
        stamp : float, optional
            Seconds: the ``joint_states`` stream.  A sample at ``stamp`` is
            recorded on every actuated link and on every mimic link that
            follows (``Coordsys.set_tf``); the present transforms and ``q``
            follow only where ``stamp`` is the newest, so that no reader sees
            the present move to an older configuration.

        Raises
        ------
        TypeError
            ``q`` is not real numbers (bool, str, bytes, complex, datetime64,
            objects), or a mapping (use ``set_joints``).
        ValueError
            A wrong shape, a NaN or infinite value or stamp, a zero
            quaternion, or values whose joint transform would not be finite;
            nothing changes.
        """
        if stamp is None and self._reg_set_q_fast(q):
            return
        self._reg_set_q(self._as_q(q), stamp, None)

    def _actuated_index(self, name: object) -> tuple[int, slice]:
        j = self._joint_by_name.get(name) if isinstance(name, str) else None
        if j is None:
            raise KeyError(f"unknown joint {name!r}")
        if j.mimic is not None:
            raise ValueError(f"joint {name!r} mimics {j.mimic[0]!r}: set that joint instead")
        if j.type not in _MOVING:
            raise ValueError(f"joint {name!r} is {j.type}: it has no value to set")
        return self._q_of[j.name]

    def set_joint(self, name: str, value: Any, *, stamp: float | None = None) -> None:
        """Set one actuated joint by name.

        Parameters
        ----------
        name : str
            An actuated joint.
        value : float or array_like
            A number, or for a free, planar or ball joint its values (7, 3
            or 4: see the class docstring).
        stamp : float, optional
            As for ``set_q``, for this joint's link and its mimics only.

        Raises
        ------
        KeyError
            An unknown joint.
        ValueError
            A mimic or fixed joint, a non-finite value, a wrong number of
            values or a zero quaternion; nothing changes.
        TypeError
            A value that is not real numbers.
        """
        self.set_joints({name: value}, stamp=stamp)

    def set_joints(self, mapping: Mapping[str, float], *, stamp: float | None = None) -> None:
        """Set actuated joints by name, in one step.

        All are checked before any is set.

        Parameters
        ----------
        mapping : mapping of str to float or array_like
            Joint names to values, as ``set_joint`` takes them.
        stamp : float, optional
            Samples are recorded for the named joints' links and the mimic
            links that follow them only (as a partial ``JointState``
            message); the other joints keep their own histories.

        Raises
        ------
        TypeError
            ``mapping`` is not a mapping, or a value is not real numbers.
        KeyError
            An unknown joint.
        ValueError
            As for ``set_joint``; nothing changes.
        """
        if not isinstance(mapping, Mapping):
            raise TypeError(f"set_joints takes a mapping of joint names to values, got "
                            f"{type(mapping).__name__}")
        q = self._reg_q()
        rows = np.zeros(max(self._nrows, 1), dtype=np.uint8)
        for name, value in mapping.items():
            i, sl = self._actuated_index(name)
            if sl.stop - sl.start == 1:
                q[sl.start] = _joint_value(value, name)
            else:
                q[sl] = _joint_values(value, name, sl.stop - sl.start)
            rows[self._rows_of_q[i]] = 1
        self._reg_set_q(q, stamp, rows)

    def _links_moved_by(self, names: Iterable[str]) -> list[str]:
        """The links that the actuated joints ``names`` move (their own and
        their mimics'), each once."""
        rows: set[int] = set()
        for name in names:
            rows.update(self._rows_of_q[self._actuated_index(name)[0]])
        return [self._row_links[r] for r in sorted(rows)]

    def random_q(self, rng: Any = None) -> npt.NDArray[np.float64]:
        """Random joint values, uniform within the limits.

        Within [-pi, pi] on a side whose limit is infinite (a planar joint's
        angle too); translations of free and planar joints uniform in
        [-1, 1] (metres) per coordinate; quaternions of free and ball joints
        uniform on the unit sphere (a normalised 4-vector of normal draws,
        drawn after the rest).

        Parameters
        ----------
        rng : numpy.random.Generator or int, optional
            The generator, or a seed for ``numpy.random.default_rng``.

        Returns
        -------
        ndarray
            ``(nq,)`` joint values.
        """
        gen = np.random.default_rng(rng)
        lo = np.where(np.isfinite(self._lower), self._lower, -np.pi)
        hi = np.where(np.isfinite(self._upper), self._upper, np.pi)
        hi = np.where(hi < lo, lo + 2 * np.pi, hi)      # e.g. lower > pi, no upper
        for name in self._joint_names:
            j = self._joint_by_name[name]
            sl = self._q_of[name][1]
            if j.type in ("floating", "planar"):
                lo[sl.start:sl.start + (3 if j.type == "floating" else 2)] = -1.0
                hi[sl.start:sl.start + (3 if j.type == "floating" else 2)] = 1.0
        q = gen.uniform(lo, hi)
        for k in self._quats:
            u = gen.standard_normal(4)
            q[k:k + 4] = u / np.linalg.norm(u)
        return q

    # -- poses --------------------------------------------------------------------------

    def poses(self, q: Any = None, *, names: Iterable[str] | None = None,
              out: npt.NDArray[np.float64] | None = None,
              stamp: float | Literal["latest"] | None = None,
              hop_limit: int | None = None) -> npt.NDArray[np.float64]:
        """World poses of the links (default: all, in ``iter`` order).

        With ``q=None``: the present poses, as ``Frames.poses`` (locks used),
        or with ``stamp`` the stamped poses (``Frames.poses(stamp=)``, e.g.
        of a ``set_q(q, stamp=)`` stream); ``q`` and ``stamp`` together raise
        ``ValueError``.
        With ``q`` of shape ``(nq,)``: ``(n, 4, 4)`` computed for ``q``; with
        ``(B, nq)``: ``(B, n, 4, 4)``, many configurations in one call, in C
        without the GIL (answering Ctrl-C between chunks of configurations:
        ``out`` may then be partly written).  For a given ``q`` the model is
        not changed and locks are ignored (a cache of the present says
        nothing about another configuration); links not moved by ``q``
        (fixed, frames added by hand) contribute their present local
        transforms, and the root the product of its ancestors' local
        transforms (locks ignored there too).

        Parameters
        ----------
        q : array_like, optional
            ``(nq,)`` or ``(B, nq)`` joint values; None: the present poses.
        names : iterable of str, optional
            The frames; default all, in ``iter`` order.
        out : ndarray, optional
            C-contiguous writeable float64 array of the result's shape.
        stamp : float or "latest", optional
            The stamped poses, as ``Frames.poses`` (``q`` None only).
        hop_limit : int, optional
            As for ``Frames.poses`` (``q`` None only).

        Returns
        -------
        ndarray
            ``(n, 4, 4)``, or ``(B, n, 4, 4)`` for ``(B, nq)`` values
            (``out`` when given).

        Raises
        ------
        TypeError
            ``q`` is not real numbers or is a mapping, ``names`` is a str,
            or ``out`` is not an ndarray.
        ValueError
            ``q`` and ``stamp`` together, a ``q`` of the wrong shape or not
            finite, or an unsuitable ``out``.
        KeyError
            An unknown name in ``names``.
        ExtrapolationError
            A frame has no data at ``stamp``.
        """
        if q is None:
            if names is None and out is None and stamp is None and hop_limit is None:
                return self._reg_fresh_poses()      # the control-rate call, short
            return Frames.poses(self, names=names, out=out, stamp=stamp, hop_limit=hop_limit)
        if stamp is not None:
            raise ValueError("poses(q) is computed for q, not at a stamp: give one of them")
        if isinstance(names, str):
            raise TypeError("names must be an iterable of frame names, not a str")
        a = self._as_q(q, (1, 2))
        into = None
        if out is not None and names is None:
            # written in place, not copied (unwritten if a configuration is refused)
            check_out_f64(out, (*a.shape[:-1], len(self), 4, 4), "out")
            into = out.reshape(-1, len(self), 4, 4)
        buf, sel = self._reg_poses_q(a[None, :] if a.ndim == 1 else a, names, into)
        if out is not None and buf is into:
            return out
        res = buf if sel is None else buf[:, sel]
        if a.ndim == 1:
            res = res[0]
        if out is None:
            return res if sel is None else np.ascontiguousarray(res)
        check_out_f64(out, res.shape)
        out[...] = res
        return out

    # -- motion -------------------------------------------------------------------------

    #: The geometric Jacobian (``_registry.Registry._model_jacobian``: the
    #: control-rate call is one call into C; anything else comes back to
    #: ``_jacobian_checked``).
    jacobian = _registry.Registry._model_jacobian

    def _jacobian_checked(self, name: str, q: Any, frame: str,
                          out: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
        """``jacobian`` for what its short path does not take: every check,
        then the Jacobians into ``out`` or a new array."""
        code = _JACOBIAN_FRAMES.get(frame) if isinstance(frame, str) else None
        if code is None:
            raise ValueError(f"jacobian: frame must be one of {', '.join(_JACOBIAN_FRAMES)}, "
                             f"got {frame!r}")
        a = None if q is None else self._as_q(q, (1, 2))
        shape: tuple[int, ...] = (6, self._nv)
        if a is not None and a.ndim == 2:
            shape = (a.shape[0], 6, self._nv)
        if out is None:
            res = np.empty(shape)
        else:
            check_out_f64(out, shape)
            res = out
        self._reg_jacobian(name, None if a is None else a.reshape(-1, self.nq), code, res)
        return res

    # -- registry rules specific to a model ---------------------------------------------

    def remove(self, name: str) -> None:
        """Remove a frame added to the model, as ``Frames.remove``.

        Parameters
        ----------
        name : str
            A frame added by hand (not a link).

        Raises
        ------
        ValueError
            ``name`` is a link of the URDF model, or has children.
        KeyError
            An unknown frame.
        """
        if name in self._links:
            raise ValueError(f"{name!r} is a link of the URDF model {self._robot_name!r}")
        super().remove(name)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore_model, (self._state(), self._robot_name, self._joints, self.q,
                                 self._floating_base))

    def __repr__(self) -> str:
        return (f"<Model {self._robot_name!r} {len(self._links)} links, nq={self.nq}, "
                f"root={self._root!r}>")


def _restore_model(state: tuple[Any, ...], name: str, joints: tuple[Joint, ...],
                   q: npt.NDArray[np.float64], floating_base: bool) -> Model:
    m = Model.__new__(Model)
    m._restore(state)
    m._robot_name = name
    m._joints = tuple(joints)
    m._floating_base = bool(floating_base)
    # The links' nodes (with any hand-set tf and locks) come from the state;
    # the joint rows are rebuilt over them.
    m._joints_in_c([m._root] + [j.child for j in m._joints])
    m._reg_restore_q(np.array(q, dtype=np.float64))
    return m


def _joint_value(value: Any, name: str) -> float:
    """One joint value: a finite real number (``TypeError``, ``ValueError``)."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or \
            not isinstance(value, (int, float, np.integer, np.floating)) or \
            isinstance(value, np.longdouble):
        raise TypeError(f"value of joint {name!r} must be a real number, got "
                        f"{type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"value of joint {name!r} must be finite, got {v}")
    return v


def _joint_values(value: Any, name: str, n: int) -> npt.NDArray[np.float64]:
    """The ``n`` values of a free, planar or ball joint: finite real numbers
    (``TypeError``, ``ValueError``)."""
    a = as_real_f64(value, f"values of joint {name!r}")
    if a.shape != (n,):
        raise ValueError(f"joint {name!r} takes {n} values, got shape {a.shape}")
    if not _registry.all_finite(a):
        raise ValueError(f"values of joint {name!r} must be finite")
    return a


# -- parsing ----------------------------------------------------------------------------

_BOM = "\ufeff"
_NONBLANK = re.compile(r"\S")


def _decode(data: bytes) -> str:
    """The document's text, for the DTD check (BOMs and UTF-16/32 honoured)."""
    for bom, codec in ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe\x00\x00", "utf-32"),
                       (b"\x00\x00\xfe\xff", "utf-32"), (b"\xff\xfe", "utf-16"),
                       (b"\xfe\xff", "utf-16")):
        if data.startswith(bom):
            return data.decode(codec, "replace")
    if data[:4] in (b"\x00\x00\x00<", b"<\x00\x00\x00"):
        return data.decode("utf-32-be" if data[0] == 0 else "utf-32-le", "replace")
    if data[:2] in (b"\x00<", b"<\x00"):
        return data.decode("utf-16-be" if data[0] == 0 else "utf-16-le", "replace")
    return data.decode("latin-1")       # ASCII-compatible: markup is visible as is


def _a(kind: str) -> str:
    """``kind`` with its article: "a URDF", "an MJCF"."""
    return ("an " if kind[0] in "AEFHILMNORSX" else "a ") + kind


def _refuse_dtd(text: str, where: str, kind: str = "URDF") -> None:
    """Refuse any document type declaration and any entity declaration before
    a parser sees the document (nothing is expanded, read or defaulted).

    A DTD is never harmless in a URDF: entities expand (to a billion laughs,
    or to a local file's contents), an external DTD is fetched, and the
    attribute defaults of an internal ``<!ATTLIST>`` are applied by the
    parser, so that ``<!ATTLIST origin xyz CDATA "5 6 7">`` would move every
    bare ``<origin/>``.  URDFs have no DTD: none is needed to read one (nor
    an MJCF: ``kind`` names the format in the messages).
    """
    # Every "<!" in turn (comments and CDATA sections are the usual ones),
    # its keyword compared without case, found by the cheapest scan there is
    # (a one-character find): a regex search with re.IGNORECASE over a
    # 100 kB URDF cost more than a third of parsing it.
    words = set()
    i = text.find("!")
    while i >= 0:
        if i > 0 and text[i - 1] == "<":
            words.add(text[i + 1:i + 8].upper())
        i = text.find("!", i + 1)
    if any(w.startswith("ENTITY") for w in words):
        raise ValueError(f"{where}: entity declarations are refused (entity expansion is "
                         f"not allowed in {_a(kind)})")
    if "DOCTYPE" in words:
        raise ValueError(f"{where}: a document type declaration (<!DOCTYPE ...>) is refused: "
                         f"its entities, external DTD or attribute defaults would change "
                         f"what the {kind} says; remove it")


def _floats(elem: ET.Element, attr: str, n: int, default: tuple[float, ...],
            what: str) -> tuple[float, ...]:
    raw = elem.get(attr)
    if raw is None:
        return default
    try:
        vals = tuple(map(float, raw.split()))
    except ValueError:
        raise ValueError(f"{what}: <{elem.tag} {attr}={raw!r}> is not numeric") from None
    if len(vals) != n or not all(map(math.isfinite, vals)):
        raise ValueError(f"{what}: <{elem.tag} {attr}={raw!r}> must be {n} finite number"
                         f"{'s' if n > 1 else ''}")
    return vals


def _name(elem: ET.Element, what: str) -> str:
    name = elem.get("name")
    if not name:
        raise ValueError(f"{what} has no name")
    return name


def _unit_axis(xyz: tuple[float, ...], moving: bool, what: str) -> npt.NDArray[np.float64]:
    """``xyz`` (finite, from ``_floats``) scaled to unit length, as a new
    read-only array.

    Scaled by its largest magnitude first, so that the norm neither
    overflows (``1e200 0 0``, whose square is inf) nor underflows
    (``1e-200 0 0``): after scaling the largest component is 1 and the norm
    is in [1, sqrt(3)].  A zero axis is refused for a joint that moves (it
    has no direction) and kept as given for one that does not.
    """
    big = max(map(abs, xyz))
    if big == 0.0:
        if moving:
            raise ValueError(f"{what}: <axis xyz> is zero: a moving joint needs a direction")
        return _readonly(np.array(xyz, dtype=np.float64))
    x, y, z = (v / big for v in xyz)
    norm = math.sqrt(x * x + y * y + z * z)
    return _readonly(np.array((x / norm, y / norm, z / norm)))


#: The children of a <joint> that are read; the first of each tag counts.
_JOINT_PARTS = frozenset(("parent", "child", "origin", "axis", "limit", "mimic"))


def _joint_parts(e: ET.Element) -> dict[str, ET.Element]:
    """The first child of ``e`` of each tag that is read (what ``e.find``
    gives for each, in one pass over the children)."""
    parts: dict[str, ET.Element] = {}
    for c in e:
        tag = c.tag
        if tag in _JOINT_PARTS and tag not in parts:
            parts[tag] = c
    return parts


def _joint_origin(el: ET.Element | None, what: str) -> npt.NDArray[np.float64]:
    if el is None:
        return _readonly(_EYE4.copy())
    xyz = _floats(el, "xyz", 3, (0.0, 0.0, 0.0), what)
    rpy = _floats(el, "rpy", 3, (0.0, 0.0, 0.0), what)
    # URDF rpy: fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll) = extrinsic "xyz".
    return _readonly(transforms.from_euler("xyz", rpy, xyz))


def _joint_limits(el: ET.Element | None, jtype: str, what: str) -> tuple[float, float]:
    if el is None or jtype == "continuous":
        return -math.inf, math.inf
    (lower,) = _floats(el, "lower", 1, (-math.inf,), what)
    (upper,) = _floats(el, "upper", 1, (math.inf,), what)
    if lower > upper:
        raise ValueError(f"{what}: <limit lower={el.get('lower')!r} "
                         f"upper={el.get('upper')!r}> has lower > upper")
    return lower, upper


def _joint_mimic(el: ET.Element | None, what: str) -> tuple[str, float, float] | None:
    if el is None:
        return None
    ref = el.get("joint")
    if not ref:
        raise ValueError(f"{what}: <mimic> has no joint")
    (mult,) = _floats(el, "multiplier", 1, (1.0,), what)
    (off,) = _floats(el, "offset", 1, (0.0,), what)
    return (ref, mult, off)


def _parse_joint(e: ET.Element) -> Joint:
    name = _name(e, "<joint>")
    what = f"joint {name!r}"
    jtype = e.get("type")
    if jtype not in JOINT_TYPES:
        raise ValueError(f"{what}: unknown type {jtype!r} (one of {', '.join(JOINT_TYPES)})")
    parts = _joint_parts(e)
    ends: list[str] = []
    for tag in ("parent", "child"):
        el = parts.get(tag)
        link = el.get("link") if el is not None else None
        if not link:
            raise ValueError(f"{what}: missing <{tag} link=...>")
        ends.append(link)
    origin = _joint_origin(parts.get("origin"), what)
    el = parts.get("axis")
    axis = (_unit_axis(_floats(el, "xyz", 3, (1.0, 0.0, 0.0), what), jtype in _ONE_DOF, what)
            if el is not None else _readonly(_X_AXIS.copy()))
    lower, upper = _joint_limits(parts.get("limit"), jtype, what)
    mimic = _joint_mimic(parts.get("mimic"), what)
    return Joint._owning(name, jtype, ends[0], ends[1], origin, axis, lower, upper, mimic)


def _xml_text(source: str, kind: str = "URDF") -> str | None:
    """The XML of a string source, or None when it is a path.

    XML is what starts with ``<`` once leading whitespace and a byte-order
    mark are stripped (an editor may leave a BOM, before or after blank
    lines); an empty or blank string is neither, and is refused: opened as a
    path it would only say "file not found"."""
    text = source.lstrip().removeprefix(_BOM).lstrip()
    if not text:
        raise ValueError(f"empty {kind}: the source string is empty or only whitespace")
    return text if text.startswith("<") else None


def _blank(text: str) -> bool:
    """Whether ``text`` is empty or only whitespace, around at most one
    byte-order mark after leading whitespace (the rule of ``_xml_text``).
    Looks only as far as the first visible character: a real document is
    not copied to be stripped."""
    first = _NONBLANK.search(text)
    if first is None:
        return True
    if text[first.start()] != _BOM:
        return False
    return not text.lstrip().removeprefix(_BOM).strip()


def _read_source(source: Any, xacro_args: Mapping[str, str] | None = None,
                 kind: str = "URDF") -> tuple[str | bytes, str]:
    """(document for the parser, where) from a path or an XML string; the
    DTD check runs on the text before it is returned.  A ``.xacro`` path, or
    any source with ``xacro_args``, is expanded by the ``xacro`` package
    first: the source is checked before xacro reads it, and its expansion
    after.  ``kind`` names the format in the messages; xacro is a URDF's
    only."""
    text = _xml_text(source, kind) if isinstance(source, str) else None
    if isinstance(source, os.PathLike) or (isinstance(source, str) and text is None):
        path = os.fspath(source)
        if not isinstance(path, str):
            raise TypeError(f"{_a(kind)} path must be a str "
                            f"or os.PathLike of str")
        with open(path, "rb") as f:
            data = f.read()
        decoded = _decode(data)
        if _blank(decoded):
            raise ValueError(f"{path}: empty {kind}: the file is empty or only whitespace")
        _refuse_dtd(decoded, path, kind)
        if kind == "URDF" and (path.endswith(".xacro") or xacro_args is not None):
            return _xacro(path, None, xacro_args), path
        return data, path           # expat reads the encoding declaration
    if text is not None:
        _refuse_dtd(text, f"{kind} string", kind)
        if kind == "URDF" and xacro_args is not None:
            return _xacro("URDF string", text, xacro_args), "URDF string"
        return text, f"{kind} string"
    raise TypeError(f"source must be a path or {_a(kind)} "
                    f"XML string, got {type(source).__name__}")


def _xacro(where: str, text: str | None, args: Mapping[str, str] | None) -> str:
    """The URDF that the ``xacro`` package expands from the file ``where``
    (or from ``text``) with the arguments ``args``, checked for a DTD as any
    URDF is."""
    if args is not None:
        if not isinstance(args, Mapping):
            raise TypeError(f"xacro_args must be a mapping of str to str, got "
                            f"{type(args).__name__}")
        for k, v in args.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise TypeError(f"xacro_args must map str to str, got {k!r}: {v!r}")
    try:
        import xacro  # type: ignore[import-untyped, unused-ignore]
    except ImportError:
        raise ImportError(f'{where}: expanding xacro needs the xacro package: '
                          f'pip install "ninpos[xacro]"') from None
    mappings = dict(args or {})
    try:
        if text is None:
            doc = xacro.process_file(where, mappings=mappings)
        else:
            doc = xacro.parse(text)
            xacro.process_doc(doc, mappings=mappings)
    except xacro.XacroException as exc:
        raise ValueError(f"{where}: xacro: {exc}") from None
    except Exception as exc:            # noqa: BLE001 - expat's and xacro's own errors
        raise ValueError(f"{where}: xacro could not expand it: {exc}") from None
    out = doc.toxml()
    _refuse_dtd(out, f"{where} (expanded by xacro)")
    return out


def example_robots() -> Path | None:
    """The folder of robot descriptions that the ``example-robot-data``
    package installs (``cmeel.prefix/share/example-robot-data/robots`` in
    site-packages), or None when it is not installed.

    It holds real URDFs to try ``load_urdf`` on: the UR5, Panda, Talos, PR2,
    Solo and more.

    Returns
    -------
    pathlib.Path or None
        The folder, or None.

    Examples
    --------
    >>> from ninpos.urdf import example_robots, load_urdf
    >>> robots = example_robots()
    >>> if robots is not None:
    ...     ur5 = load_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    """
    paths = sysconfig.get_paths()
    places = [paths["purelib"], paths["platlib"], *sys.path]
    places += site.getsitepackages() if hasattr(site, "getsitepackages") else []
    for place in places:
        d = Path(place) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    return None


def load_urdf(source: str | os.PathLike[str], *, parent: Coordsys | WCS_t = WCS,
              floating_base: bool = False,
              xacro_args: Mapping[str, str] | None = None) -> Model:
    """Load the kinematics of a URDF robot as a ``Model``.

    Kinematics only: links, joints (origins with URDF ``rpy``, axes, limits,
    mimic); meshes, inertias and everything else are ignored.

    Parameters
    ----------
    source : str or os.PathLike
        A path, or the URDF XML itself (a string that starts with ``<`` once
        leading whitespace and a byte-order mark are stripped).
    parent : Coordsys or WCS
        Where the root link goes (with the identity); a Rigid3 frame.
    floating_base : bool
        Hang the root link from ``parent`` by a free joint named
        ``root_joint``, first in ``q`` (``x y z qx qy qz qw``), as
        Pinocchio's ``buildModelFromUrdf(path, JointModelFreeFlyer())``.
    xacro_args : mapping of str to str, optional
        Arguments of a xacro file (``<xacro:arg name=...>``).  A path ending
        in ``.xacro``, or any source when ``xacro_args`` is given, is
        expanded by the optional ``xacro`` package (``pip install
        "ninpos[xacro]"``) before it is read; the file and its expansion
        pass the same checks as any URDF.  xacro evaluates the ``${...}``
        expressions of the file and reads the files it includes: expand
        only files you trust.

    Returns
    -------
    Model
        The robot at ``q = 0``, its root link under ``parent``.

    Raises
    ------
    ValueError
        Bad URDF, naming the element: an empty or blank source (string or
        file), malformed XML, any document type declaration (``<!DOCTYPE``,
        refused before parsing: its entities, external DTD or attribute
        defaults would change the document), no ``<robot>``, duplicate link
        or joint names, a joint naming an unknown link, a link with two
        parent joints, a cycle, no root or several roots, a zero axis on a
        moving joint, ``<limit>`` with ``lower > upper``, a non-numeric or
        non-finite attribute (mimic ``multiplier`` and ``offset``
        included), a mimic of a mimic (chains and cycles), of a fixed,
        floating or planar joint, or a mimic on a floating or planar joint;
        with ``floating_base``, a joint of the URDF named ``root_joint``.
        A xacro file that xacro cannot expand.
    TypeError
        ``source`` is neither a path nor a string; ``parent`` is not a
        Rigid3 frame; ``xacro_args`` is not a mapping of str to str.
    ImportError
        Expanding xacro without the ``xacro`` package installed.
    FileNotFoundError
        A path that does not exist.

    Warns
    -----
    UserWarning
        A ``<mimic>`` that urdfdom (and so Pinocchio) ignores is ignored,
        with a warning naming the joint: one on a fixed joint, and one naming
        a joint that does not exist (the joint then has a value of its own).

    Notes
    -----
    Axes are normalised after scaling by their largest component, so that
    any finite axis gives a unit one (``1e200 0 0`` is ``1 0 0``).

    Examples
    --------
    >>> from pathlib import Path
    >>> import ninpos
    >>> arm = ninpos.load_urdf(Path(ninpos.__file__).with_name("data") / "arm.urdf")
    >>> arm.names[:3], arm.joint_names[:2], arm.nq
    (['base', 'turntable', 'upper_arm'], ('pan', 'shoulder'), 5)
    >>> arm.set_joints({"pan": 0.5, "grip": 0.01})
    >>> arm.poses().shape, arm.poses(np.zeros((10, arm.nq))).shape
    ((9, 4, 4), (10, 9, 4, 4))
    >>> bool(np.allclose(arm.poses()[7], arm["tool"].tf_to_WCS()))
    True
    """
    _check_parent(parent)
    text, where = _read_source(source, xacro_args)
    robot = _parse_robot(text, where)
    links = _read_links(robot, where)
    joints = _read_joints(robot, where)
    parent_joint = _parent_joints(links, joints, where)
    root = _root_link(links, joints, parent_joint, where)
    joints = _resolve_mimics(joints, where)
    if floating_base and any(j.name == ROOT_JOINT for j in joints):
        raise ValueError(f"{where}: floating_base adds a joint {ROOT_JOINT!r}, and the URDF "
                         f"has one of that name")
    # Links in document order, parents before children: the registry order.
    model = Model.__new__(Model)
    model._build(robot.get("name", ""), root, _parents_first(links, root, parent_joint),
                 tuple(joints), parent, bool(floating_base))
    return model


def _check_parent(parent: Any) -> None:
    """``TypeError`` unless ``parent`` is the world or a Rigid3 frame."""
    if not isinstance(parent, (Coordsys, WCS_t)):
        raise TypeError(f"parent must be a Coordsys or WCS, got {type(parent).__name__}")
    if isinstance(parent, Coordsys) and parent.traits is not Rigid3:
        raise TypeError(f"a URDF model needs a Rigid3 parent, got {parent.traits.name}")


def _parse_robot(text: str | bytes, where: str) -> ET.Element:
    """The ``<robot>`` element of a document that passed ``_refuse_dtd``."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{where}: malformed XML: {exc}") from None
    if root.tag != "robot":
        raise ValueError(f"{where}: the root element is <{root.tag}>, not <robot>")
    return root


def _read_links(robot: ET.Element, where: str) -> list[str]:
    """The link names, in document order (each named, none twice)."""
    links = [_name(e, "<link>") for e in robot.iterfind("link")]
    if len(set(links)) != len(links):
        dup = next(name for i, name in enumerate(links) if name in links[:i])
        raise ValueError(f"{where}: duplicate link name {dup!r}")
    return links


def _read_joints(robot: ET.Element, where: str) -> list[Joint]:
    """The joints, in document order (each checked, none named twice)."""
    joints: list[Joint] = []
    seen: set[str] = set()
    for e in robot.iterfind("joint"):
        j = _parse_joint(e)
        if j.name in seen:
            raise ValueError(f"{where}: duplicate joint name {j.name!r}")
        seen.add(j.name)
        joints.append(j)
    return joints


def _parent_joints(links: list[str], joints: list[Joint], where: str) -> dict[str, Joint]:
    """Child link -> its joint; every joint joins known links, and no link
    has two parent joints."""
    link_set = set(links)
    parent_joint: dict[str, Joint] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in link_set:
                raise ValueError(f"{where}: joint {j.name!r} names unknown link {end!r}")
        if j.child in parent_joint:
            raise ValueError(f"{where}: link {j.child!r} has two parent joints "
                             f"({parent_joint[j.child].name!r} and {j.name!r})")
        parent_joint[j.child] = j
    return parent_joint


def _root_link(links: list[str], joints: list[Joint], parent_joint: dict[str, Joint],
               where: str) -> str:
    """The one link without a parent joint, from which every link is reached
    (a tree: no cycle of joints)."""
    if not links:
        raise ValueError(f"{where}: no <link>: no root link")
    roots = [name for name in links if name not in parent_joint]
    if not roots:
        raise ValueError(f"{where}: no root link (every link has a parent joint: a cycle)")
    if len(roots) > 1:
        raise ValueError(f"{where}: several root links: {', '.join(map(repr, roots))}")
    children: dict[str, list[Joint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    order = [roots[0]]
    k = 0
    while k < len(order):
        order.extend(j.child for j in children.get(order[k], ()))
        k += 1
    if len(order) != len(links):
        reached = set(order)
        cyc = [name for name in links if name not in reached]
        raise ValueError(f"{where}: a cycle of joints through links {', '.join(map(repr, cyc))}")
    return roots[0]


def _resolve_mimics(joints: list[Joint], where: str) -> list[Joint]:
    """The joints with the ``<mimic>`` elements urdfdom (and so Pinocchio)
    ignores dropped, each with a ``UserWarning`` naming the joint: a mimic on
    a fixed joint (it has no value to follow with), and a mimic naming a
    joint that does not exist.  What stays is checked: a mimic of a mimic
    (chains and cycles), of a fixed, floating or planar joint, or on a
    floating or planar joint, is refused (``ValueError``)."""
    by_name = {j.name: j for j in joints}
    out: list[Joint] = []
    for j in joints:
        if j.mimic is not None and (j.type == "fixed" or j.mimic[0] not in by_name):
            why = ("it is fixed" if j.type == "fixed"
                   else f"joint {j.mimic[0]!r} does not exist")
            warnings.warn(f"{where}: joint {j.name!r}: <mimic joint={j.mimic[0]!r}> "
                          f"ignored: {why}", UserWarning, stacklevel=3)
            j = Joint(j.name, j.type, j.parent, j.child, j.origin, j.axis, j.lower,
                      j.upper, None)
        out.append(j)
    by_name = {j.name: j for j in out}
    for j in out:
        if j.mimic is None:
            continue
        ref = by_name[j.mimic[0]]
        if j.type not in _ONE_DOF:
            raise ValueError(f"{where}: joint {j.name!r} is {j.type}: it cannot mimic")
        if ref.mimic is not None:
            raise ValueError(f"{where}: joint {j.name!r} mimics {ref.name!r}, itself a mimic "
                             f"(chains and cycles of mimics are refused)")
        if ref.type in _NO_MIMIC_TARGET:
            raise ValueError(f"{where}: joint {j.name!r} mimics {ref.name!r}, a {ref.type} joint")
    return out


def _parents_first(links: list[str], root: str, parent_joint: dict[str, Joint]) -> list[str]:
    """Links with the root first and every link after its parent, otherwise
    in document order: the registry's own order (``_registry.parents_first``)."""
    pos = {name: i for i, name in enumerate(links)}
    parents = [pos[parent_joint[name].parent] if name in parent_joint else -1
               for name in links]
    return [links[i] for i in _registry.parents_first(parents)]
