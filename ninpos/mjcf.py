"""Robot models from MJCF (MuJoCo XML): ``load_mjcf`` and ``MjcfModel``.

An ``MjcfModel`` is a ``Model`` (docs/design.md, "Named frames and robot
models") whose frames are MuJoCo's bodies (by name, the world body
``"world"`` first), its sites (``"site:<name>"``) and its joints
(``"joint:<name>"``: each joint is the frame that it moves, at its anchor).
A body with several joints hangs below a chain of joint frames, applied in
document order as MuJoCo applies them; an anchor ``p`` becomes the joint
frame's offset ``p`` and the next frame's ``-p``; a hinge or slide ``ref``
is folded into the joint frame's fixed origin, so that the model's ``q``
holds MuJoCo's ``qpos`` values as they are, quaternion components aside
(``set_qpos`` reorders them).  Geoms, cameras, lights and inertials are not
frames: they do not change the kinematics.

The document is read as ``load_urdf`` reads a URDF: with the standard
library's parser, after any document type declaration and any entity were
refused (``ninpos.urdf._read_source``), in every included file too.  What
changes the poses is checked (finite numbers of the right count, non-zero
axes and quaternions, known joint types and default classes); bad MJCF
raises ``ValueError`` naming the element and the attribute.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ninpos import _registry, transforms
from ninpos._coordsys import WCS, Coordsys, WCS_t
from ninpos.traits import Rigid3
from ninpos.urdf import Joint, Model, _floats, _read_source, _readonly

__all__ = ["MjcfModel", "load_mjcf"]

WORLD = "world"                 # MuJoCo's body 0
SITE, JOINT = "site:", "joint:"     # the prefixes of site and joint frames
_ORIENT = ("quat", "axisangle", "euler", "xyaxes", "zaxis")
_FROMTO_SITES = ("capsule", "cylinder", "box", "ellipsoid")
#: MuJoCo joint type -> ninpos joint type
_JOINT_TYPES = {"hinge": "revolute", "slide": "prismatic", "ball": "ball", "free": "floating"}
_UNSUPPORTED = {
    "replicate": "it repeats its children (not supported)",
    "attach": "it attaches another model (not supported)",
    "composite": "it generates bodies (not supported)",
    "flexcomp": "it generates bodies (not supported)",
}
_IGNORED = ("geom", "camera", "light", "inertial", "plugin")
_EPS = 1e-14                    # MuJoCo's mjEPS: shorter axes are refused


# -- quaternions (w x y z, MuJoCo's order), as MuJoCo's compiler computes them -----------

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]
Pose = tuple[Vec, Quat]         # (position, orientation) in the parent
_IDENTITY: Pose = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))


def _qmul(a: Quat, b: Quat) -> Quat:
    return (a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


def _qrot(q: Quat, v: Vec) -> Vec:
    """``v`` rotated by the unit quaternion ``q``."""
    w, x, y, z = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def _compose(a: Pose, b: Pose) -> Pose:
    p = _qrot(a[1], b[0])
    return ((a[0][0] + p[0], a[0][1] + p[1], a[0][2] + p[2]), _qmul(a[1], b[1]))


def _unit(v: tuple[float, ...], what: str) -> tuple[float, ...]:
    """``v`` normalised, scaled by its largest magnitude first (no overflow);
    ``ValueError`` when shorter than MuJoCo's ``mjEPS``."""
    big = max(map(abs, v))
    s = tuple(c / big for c in v) if big > 0.0 else v
    n = math.sqrt(sum(c * c for c in s))           # in [1, 2] when big > 0
    if not n * big >= _EPS:
        raise ValueError(f"{what} is zero (or shorter than {_EPS:g})")
    return tuple(c / n for c in s)


def _z2quat(z: Vec) -> Quat:
    """MuJoCo's ``mjuu_z2quat``: the shortest turn of (0, 0, 1) onto ``z``."""
    c = (-z[1], z[0], 0.0)                          # (0, 0, 1) x z
    s = math.hypot(c[0], c[1])
    ax = (1.0, 0.0, 0.0) if s < 1e-10 else (c[0] / s, c[1] / s, 0.0)
    ang = math.atan2(s, z[2])
    h = math.sin(ang / 2)
    return (math.cos(ang / 2), ax[0] * h, ax[1] * h, ax[2] * h)


def _frame2quat(x: Vec, y: Vec, z: Vec) -> Quat:
    """MuJoCo's ``mjuu_frame2quat`` (Shepperd's method) of the rotation whose
    columns are ``x y z``: ``m[c][r]`` is row ``r`` of column ``c``."""
    m = (x, y, z)
    if m[0][0] + m[1][1] + m[2][2] > 0:
        w = 0.5 * math.sqrt(1 + m[0][0] + m[1][1] + m[2][2])
        q = (w, 0.25 * (m[1][2] - m[2][1]) / w, 0.25 * (m[2][0] - m[0][2]) / w,
             0.25 * (m[0][1] - m[1][0]) / w)
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        a = 0.5 * math.sqrt(1 + m[0][0] - m[1][1] - m[2][2])
        q = (0.25 * (m[1][2] - m[2][1]) / a, a, 0.25 * (m[1][0] + m[0][1]) / a,
             0.25 * (m[2][0] + m[0][2]) / a)
    elif m[1][1] > m[2][2]:
        a = 0.5 * math.sqrt(1 - m[0][0] + m[1][1] - m[2][2])
        q = (0.25 * (m[2][0] - m[0][2]) / a, 0.25 * (m[1][0] + m[0][1]) / a, a,
             0.25 * (m[2][1] + m[1][2]) / a)
    else:
        a = 0.5 * math.sqrt(1 - m[0][0] - m[1][1] + m[2][2])
        q = (0.25 * (m[0][1] - m[1][0]) / a, 0.25 * (m[2][0] + m[0][2]) / a,
             0.25 * (m[2][1] + m[1][2]) / a, a)
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _cross(a: tuple[float, ...], b: tuple[float, ...]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _tf(pose: Pose) -> npt.NDArray[np.float64]:
    """The 4x4 transform of a pose."""
    return transforms.from_quaternion(pose[1], pose[0], scalar_first=True)


# -- the document -------------------------------------------------------------------------


class _Reader:
    """One MJCF document, its includes expanded, read into frames and joints."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.origin: dict[int, str] = {}        # id(element) -> its file, if included
        self.degree = True                      # MuJoCo's default angle unit
        self.eulerseq = "xyz"
        self.autolimits = True
        self.classes: dict[str, tuple[str | None, dict[str, dict[str, str]]]] = {}
        self._resolved: dict[tuple[str, str], dict[str, str]] = {}

    # -- messages and numbers -------------------------------------------------------------

    def what(self, e: ET.Element, body: str | None = None) -> str:
        """Where ``e`` is, for a message: its file, tag, name (and body)."""
        name = e.get("name")
        tag = f"<{e.tag} name={name!r}>" if name else f"<{e.tag}>"
        if body is not None and not name:
            tag += f" of body {body!r}"
        return f"{self.origin.get(id(e), self.where)}: {tag}"

    def floats(self, e: ET.Element, a: dict[str, str], attr: str, n: int,
               what: str) -> tuple[float, ...] | None:
        """Attribute ``attr`` of ``a`` (the element's resolved attributes):
        ``n`` finite numbers, or None when absent."""
        if attr not in a:
            return None
        probe = ET.Element(e.tag, {attr: a[attr]})
        return _floats(probe, attr, n, (), what)

    def angle(self, v: float) -> float:
        return v * math.pi / 180.0 if self.degree else v

    # -- includes --------------------------------------------------------------------------

    def expand(self, root: ET.Element, path: str | None) -> None:
        """Replace every ``<include file=...>`` by the children of the
        ``<mujoco>`` of that file, resolved relative to the including file
        (the current directory for a string), recursively.  A file included
        twice (a cycle too) raises ``ValueError``, as MuJoCo refuses it."""
        here = os.path.realpath(path) if path is not None else None
        self._seen: set[str] = {here} if here else set()
        todo: list[tuple[ET.Element, str | None, tuple[str, ...]]] = [
            (root, here, (here,) if here else ())]
        while todo:
            elem, file, stack = todo.pop()
            elem[:] = self._splice(list(elem), file, stack, todo)

    def _splice(self, children: list[ET.Element], file: str | None, stack: tuple[str, ...],
                todo: list[tuple[ET.Element, str | None, tuple[str, ...]]]) -> list[ET.Element]:
        """``children`` with each ``<include>`` replaced by the children of
        its file's ``<mujoco>`` (themselves spliced: a cycle is refused, so
        this recursion is as deep as the chain of files); every element kept
        goes on ``todo`` to have its own children spliced."""
        kids: list[ET.Element] = []
        for child in children:
            if child.tag != "include":
                kids.append(child)
                todo.append((child, file, stack))
                continue
            name = child.get("file")
            if not name:
                raise ValueError(f"{self.what(child)}: missing attribute 'file'")
            base = os.path.dirname(file) if file else os.getcwd()
            full = os.path.realpath(os.path.join(base, name))
            if full in stack:
                raise ValueError(f"{self.what(child)}: include cycle: {name!r} includes "
                                 f"itself (through {' -> '.join(map(os.path.basename, stack))})")
            if full in self._seen:
                raise ValueError(f"{self.what(child)}: {name!r} is already included "
                                 f"(MuJoCo includes a file once)")
            self._seen.add(full)
            if not os.path.isfile(full):
                raise ValueError(f"{self.what(child)}: file={name!r}: no such file {full!r}")
            sub = _parse(full)
            if sub.tag != "mujoco":
                raise ValueError(f"{full}: an included file's root element is <{sub.tag}>, "
                                 f"not <mujoco>")
            for e in sub.iter():
                self.origin[id(e)] = full
            kids += self._splice(list(sub), full, (*stack, full), todo)
        return kids

    # -- compiler and defaults ---------------------------------------------------------------

    def compiler(self, root: ET.Element) -> None:
        for e in root.iterfind("compiler"):
            angle = e.get("angle")
            if angle is not None:
                if angle not in ("degree", "radian"):
                    raise ValueError(f"{self.what(e)}: angle={angle!r} must be 'degree' or "
                                     f"'radian'")
                self.degree = angle == "degree"
            seq = e.get("eulerseq")
            if seq is not None:
                if len(seq) != 3 or any(c not in "xyzXYZ" for c in seq):
                    raise ValueError(f"{self.what(e)}: eulerseq={seq!r} must be 3 of "
                                     f"x y z X Y Z")
                self.eulerseq = seq
            lim = e.get("autolimits")
            if lim is not None:
                self.autolimits = self.boolean(e, "autolimits", lim)
            for attr in ("alignfree",):
                if self.boolean(e, attr, e.get(attr, "false")):
                    raise ValueError(f"{self.what(e)}: {attr}='true' moves bodies to their "
                                     f"inertial frames (not supported)")
            coord = e.get("coordinate")
            if coord is not None and coord != "local":
                raise ValueError(f"{self.what(e)}: coordinate={coord!r}: only local "
                                 f"coordinates are supported (as by MuJoCo 3)")

    def boolean(self, e: ET.Element, attr: str, v: str) -> bool:
        if v not in ("true", "false"):
            raise ValueError(f"{self.what(e)}: {attr}={v!r} must be 'true' or 'false'")
        return v == "true"

    def defaults(self, root: ET.Element) -> None:
        """The default classes: ``main`` (the top-level ``<default>``s) and
        the nested named ones, each with its parent class."""
        self.classes["main"] = (None, {})
        todo: list[tuple[ET.Element, str]] = []
        for e in root.iterfind("default"):
            cls = e.get("class", "main")
            if cls != "main":
                self.add_class(e, cls, "main")
            todo.append((e, cls))
        while todo:
            e, cls = todo.pop()
            own = self.classes[cls][1]
            for child in e:
                if child.tag == "default":
                    name = child.get("class")
                    if not name:
                        raise ValueError(f"{self.what(child)}: a nested <default> needs a "
                                         f"class")
                    self.add_class(child, name, cls)
                    todo.append((child, name))
                elif child.tag in ("joint", "site"):
                    attrs = dict(child.attrib)
                    self.one_orientation(child, attrs)
                    own[child.tag] = _merge(own.get(child.tag, {}), attrs)

    def add_class(self, e: ET.Element, name: str, parent: str) -> None:
        if name in self.classes:
            raise ValueError(f"{self.what(e)}: repeated default class {name!r}")
        self.classes[name] = (parent, {})

    def attrs(self, e: ET.Element, cls: str | None, body: str) -> dict[str, str]:
        """``e``'s attributes over those of its default class (its ``class``,
        else the ``childclass`` in effect, else ``main``)."""
        name = e.get("class", cls or "main")
        if name not in self.classes:
            raise ValueError(f"{self.what(e, body)}: unknown default class {name!r}")
        own = dict(e.attrib)
        self.one_orientation(e, own, body)
        return _merge(self.resolved(name, e.tag), own)

    def resolved(self, cls: str, tag: str) -> dict[str, str]:
        """The attributes class ``cls`` gives a ``tag`` element: its own over
        its parent's, up to ``main`` (a loop: any depth of classes)."""
        chain: list[str] = []
        c: str | None = cls
        while c is not None and (c, tag) not in self._resolved:
            chain.append(c)
            c = self.classes[c][0]
        base = {} if c is None else self._resolved[(c, tag)]
        for c in reversed(chain):
            base = _merge(base, self.classes[c][1].get(tag, {}))
            self._resolved[(c, tag)] = base
        return self._resolved[(cls, tag)]

    def one_orientation(self, e: ET.Element, attrs: dict[str, str],
                        body: str | None = None) -> None:
        given = [a for a in _ORIENT if a in attrs]
        if len(given) > 1:
            raise ValueError(f"{self.what(e, body)}: several orientations "
                             f"({', '.join(given)}): give one")

    # -- poses -------------------------------------------------------------------------------

    def quat(self, e: ET.Element, a: dict[str, str], what: str) -> Quat:
        """The orientation of an element from whichever of quat, axisangle,
        euler, xyaxes, zaxis it has (identity: none), as MuJoCo's compiler
        resolves it."""
        v = self.floats(e, a, "quat", 4, what)
        if v is not None:
            u = _unit(v, f"{what}: quat={a['quat']!r}")
            return (u[0], u[1], u[2], u[3])
        v = self.floats(e, a, "axisangle", 4, what)
        if v is not None:
            ax = _unit(v[:3], f"{what}: the axis of axisangle={a['axisangle']!r}")
            h = self.angle(v[3]) / 2
            return (math.cos(h), ax[0] * math.sin(h), ax[1] * math.sin(h), ax[2] * math.sin(h))
        v = self.floats(e, a, "euler", 3, what)
        if v is not None:
            q: Quat = (1.0, 0.0, 0.0, 0.0)
            for angle, axis in zip(v, self.eulerseq, strict=True):
                h = self.angle(angle) / 2
                k = "xyz".index(axis.lower())
                r = [math.cos(h), 0.0, 0.0, 0.0]
                r[1 + k] = math.sin(h)
                rq = (r[0], r[1], r[2], r[3])
                # lower case: axes that turn with the frame; upper case: fixed
                q = _qmul(q, rq) if axis.islower() else _qmul(rq, q)
            return q
        v = self.floats(e, a, "xyaxes", 6, what)
        if v is not None:
            x = _unit(v[:3], f"{what}: the x axis of xyaxes={a['xyaxes']!r}")
            d = sum(x[i] * v[3 + i] for i in range(3))
            y = _unit(tuple(v[3 + i] - d * x[i] for i in range(3)),
                      f"{what}: the y axis of xyaxes={a['xyaxes']!r} (orthogonal to x)")
            z = _unit(_cross(x, y), f"{what}: x cross y of xyaxes={a['xyaxes']!r}")
            return _frame2quat((x[0], x[1], x[2]), (y[0], y[1], y[2]), (z[0], z[1], z[2]))
        v = self.floats(e, a, "zaxis", 3, what)
        if v is not None:
            z = _unit(v, f"{what}: zaxis={a['zaxis']!r}")
            return _z2quat((z[0], z[1], z[2]))
        return (1.0, 0.0, 0.0, 0.0)

    def pose(self, e: ET.Element, a: dict[str, str], what: str) -> Pose:
        p = self.floats(e, a, "pos", 3, what) or (0.0, 0.0, 0.0)
        return ((p[0], p[1], p[2]), self.quat(e, a, what))

    def site_pose(self, e: ET.Element, a: dict[str, str], what: str) -> Pose:
        ft = self.floats(e, a, "fromto", 6, what)
        if ft is None:
            return self.pose(e, a, what)
        kind = a.get("type", "sphere")
        if kind not in _FROMTO_SITES:
            raise ValueError(f"{what}: fromto needs type {', '.join(_FROMTO_SITES)}, not "
                             f"{kind!r}")
        mid = ((ft[0] + ft[3]) / 2, (ft[1] + ft[4]) / 2, (ft[2] + ft[5]) / 2)
        # MuJoCo's z axis points from "to" to "from"
        return (mid, _z2quat((ft[0] - ft[3], ft[1] - ft[4], ft[2] - ft[5])))


def _merge(base: dict[str, str], own: dict[str, str]) -> dict[str, str]:
    """``own`` over ``base``; an orientation in ``own`` replaces any in ``base``."""
    out = dict(base)
    if any(k in own for k in _ORIENT):
        for k in _ORIENT:
            out.pop(k, None)
    out.update(own)
    return out


def _parse(path: str) -> ET.Element:
    text, where = _read_source(path, None, "MJCF")
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{where}: malformed XML: {exc}") from None


# -- the tree --------------------------------------------------------------------------------


class _Tree:
    """The frames in registration order (parents first) and the joints."""

    def __init__(self) -> None:
        self.frames: list[tuple[str, str, npt.NDArray[np.float64]]] = []
        self.taken: dict[str, str] = {WORLD: "body 'world'"}
        self.bodies: list[str] = [WORLD]
        self.sites: list[str] = []
        self.joints: list[Joint] = []
        self.qpos0: list[float] = []
        self.quats: list[int] = []      # start of each quaternion in qpos

    def add(self, name: str, parent: str, pose: Pose | npt.NDArray[np.float64],
            what: str) -> None:
        if name in self.taken:
            raise ValueError(f"{what}: frame name {name!r} is taken by {self.taken[name]}")
        self.taken[name] = what.split(": ", 1)[-1]
        tf = pose if isinstance(pose, np.ndarray) else _tf(pose)
        self.frames.append((name, parent, tf))


def _name(e: ET.Element, kind: str, index: int, names: set[str], r: _Reader,
          body: str | None = None) -> str:
    """An element's name, unique among its kind; ``#<id>`` when unnamed."""
    name = e.get("name") or f"#{index}"
    if name in names:
        raise ValueError(f"{r.what(e, body)}: repeated {kind} name {name!r}")
    names.add(name)
    return name


def _content(r: _Reader, elem: ET.Element, cls: str | None, body: str,
             ) -> list[tuple[ET.Element, Pose, str | None]]:
    """The joints, sites and bodies of a body (or of the world), in document
    order, with the pose of the ``<frame>``s around them and the default
    class in effect (``<frame>``s are flattened, as MuJoCo does)."""
    out: list[tuple[ET.Element, Pose, str | None]] = []
    todo: list[tuple[ET.Element, Pose, str | None]] = [
        (c, _IDENTITY, cls) for c in reversed(elem)]
    while todo:
        e, frame, c = todo.pop()
        if e.tag in ("body", "joint", "freejoint", "site"):
            out.append((e, frame, c))
        elif e.tag == "frame":
            what = r.what(e, body)
            attrs = dict(e.attrib)
            r.one_orientation(e, attrs, body)
            inner = _compose(frame, r.pose(e, attrs, what))
            kc = e.get("childclass", c)
            if kc is not None and kc not in r.classes:
                raise ValueError(f"{what}: unknown childclass {kc!r}")
            todo.extend((k, inner, kc) for k in reversed(e))
        elif e.tag in _UNSUPPORTED:
            raise ValueError(f"{r.what(e, body)}: {_UNSUPPORTED[e.tag]}")
        elif e.tag not in _IGNORED and isinstance(e.tag, str):
            raise ValueError(f"{r.what(e, body)}: unknown element <{e.tag}> in a body")
    return out


def _read(r: _Reader, root: ET.Element) -> _Tree:
    """The world's sites, then each body in depth-first pre-order (MuJoCo's
    body ids): its joint frames, the body, its sites.  No recursion: any
    depth of bodies and frames reads."""
    t = _Tree()
    names: dict[str, set[str]] = {"body": {WORLD}, "site": set(), "joint": set()}
    items: list[tuple[ET.Element, Pose, str | None]] = []
    for wb in root.iterfind("worldbody"):
        cc = wb.get("childclass")
        if cc is not None and cc not in r.classes:
            raise ValueError(f"{r.what(wb)}: unknown childclass {cc!r}")
        items += _content(r, wb, cc, WORLD)
    for e, _, _ in items:
        if e.tag in ("joint", "freejoint"):
            raise ValueError(f"{r.what(e, WORLD)}: the world body cannot have joints")
    _sites(r, t, WORLD, items, names["site"])
    stack = [(e, WORLD, f, c) for e, f, c in reversed(items) if e.tag == "body"]
    while stack:
        e, parent, frame, cls = stack.pop()
        body, kids = _body(r, t, e, parent, frame, cls, names)
        stack.extend((k, body, f, c) for k, f, c in reversed(kids) if k.tag == "body")
    return t


def _sites(r: _Reader, t: _Tree, body: str, items: list[tuple[ET.Element, Pose, str | None]],
           names: set[str]) -> None:
    for e, frame, cls in items:
        if e.tag != "site":
            continue
        name = _name(e, "site", len(t.sites), names, r, body)
        what = r.what(e, body)
        pose = _compose(frame, r.site_pose(e, r.attrs(e, cls, body), what))
        t.add(SITE + name, body, pose, what)
        t.sites.append(SITE + name)


def _body(r: _Reader, t: _Tree, e: ET.Element, parent: str, frame: Pose, cls: str | None,
          names: dict[str, set[str]]) -> tuple[str, list[tuple[ET.Element, Pose, str | None]]]:
    """One body: its joint frames (each below the previous one, the first
    below the parent body), the body below the last, then its sites.

    With anchors ``p_k``, the chain is ``T_body @ T(p_1) @ J_1(q) @
    T(p_2 - p_1) @ J_2(q) ... @ T(-p_n)``: MuJoCo turns the body about each
    anchor in turn, ``T(p) R T(-p)``.  A hinge's or slide's ``ref`` is folded
    into its frame's origin (``R(axis, -ref)``, ``T(-ref axis)``), so that
    the joint value is MuJoCo's qpos, and the body is at its defined pose at
    ``qpos = ref``.  A free joint replaces the body's pose in the world: its
    frame hangs from the world with the identity."""
    name = _name(e, "body", len(t.bodies), names["body"], r)
    what = r.what(e)
    attrs = dict(e.attrib)
    r.one_orientation(e, attrs)
    pose = _compose(frame, r.pose(e, attrs, what))
    cc = e.get("childclass", cls)
    if cc is not None and cc not in r.classes:
        raise ValueError(f"{what}: unknown childclass {cc!r}")
    items = _content(r, e, cc, name)
    up, anchor, dofs, ball = parent, None, 0, False
    for k, f, c in items:
        if k.tag not in ("joint", "freejoint"):
            continue
        jname = _name(k, "joint", len(t.joints), names["joint"], r, name)
        jwhat = r.what(k, name)
        if k.tag == "freejoint":
            a = dict(k.attrib)
            jtype = "free"
        else:
            a = r.attrs(k, c, name)
            jtype = a.get("type", "hinge")
        if jtype not in _JOINT_TYPES:
            raise ValueError(f"{jwhat}: unknown joint type={jtype!r} (one of "
                             f"{', '.join(_JOINT_TYPES)})")
        kind = _JOINT_TYPES[jtype]
        if jtype in ("hinge", "ball") and ball:
            raise ValueError(f"{jwhat}: a ball joint before it in body {name!r}: MuJoCo "
                             f"refuses a rotation after a ball joint")
        ball = ball or jtype == "ball"
        dofs += _registry.JOINT_NV[kind]
        if dofs > 6:
            raise ValueError(f"{jwhat}: more than 6 degrees of freedom in body {name!r} "
                             f"(as MuJoCo refuses)")
        axis = np.array([1.0, 0.0, 0.0])
        lower, upper = -math.inf, math.inf
        if jtype == "free":
            if parent != WORLD:
                raise ValueError(f"{jwhat}: a free joint must be in a top-level body "
                                 f"(a child of the world), as MuJoCo requires")
            if r.boolean(k, "align", a.get("align", "false")):
                raise ValueError(f"{jwhat}: align='true' moves the body to its inertial "
                                 f"frame (not supported)")
            origin = np.eye(4)
            p: Vec = (0.0, 0.0, 0.0)
            t.qpos0 += [*pose[0], *pose[1]]
            t.quats.append(len(t.qpos0) - 4)
        else:
            p0 = r.floats(k, a, "pos", 3, jwhat) or (0.0, 0.0, 0.0)
            fp = _qrot(f[1], (p0[0], p0[1], p0[2]))
            p = (f[0][0] + fp[0], f[0][1] + fp[1], f[0][2] + fp[2])
            base = _tf(pose) if anchor is None else transforms.translation(
                [-anchor[0], -anchor[1], -anchor[2]])
            origin = base @ transforms.translation(p)
            if jtype == "ball":
                t.qpos0 += [1.0, 0.0, 0.0, 0.0]
                t.quats.append(len(t.qpos0) - 4)
            else:
                ax = r.floats(k, a, "axis", 3, jwhat) or (0.0, 0.0, 1.0)
                ax = _unit(_qrot(f[1], (ax[0], ax[1], ax[2])), f"{jwhat}: axis={a.get('axis')!r}")
                axis = np.array(ax)
                (ref,) = r.floats(k, a, "ref", 1, jwhat) or (0.0,)
                if jtype == "hinge":
                    ref = r.angle(ref)
                    origin = origin @ transforms.about_axis(axis, -ref)
                else:
                    origin = origin @ transforms.translation(-ref * axis)
                t.qpos0.append(ref)
                lower, upper = _limits(r, k, a, jtype, jwhat)
        t.add(JOINT + jname, up, origin, jwhat)
        t.joints.append(Joint(jname, kind, up, JOINT + jname, origin, axis, lower, upper, None))
        up, anchor = JOINT + jname, p
    tf = _tf(pose) if anchor is None else transforms.translation(
        [-anchor[0], -anchor[1], -anchor[2]])
    t.add(name, up, tf, what)
    t.bodies.append(name)
    _sites(r, t, name, items, names["site"])
    return name, items


def _limits(r: _Reader, e: ET.Element, a: dict[str, str], jtype: str,
            what: str) -> tuple[float, float]:
    """A hinge's or slide's range when it is limited (``limited="true"``, or
    ``"auto"`` with a range and ``autolimits``), else infinite."""
    rng = r.floats(e, a, "range", 2, what)
    limited = a.get("limited", "auto")
    if limited not in ("true", "false", "auto"):
        raise ValueError(f"{what}: limited={limited!r} must be 'true', 'false' or 'auto'")
    if limited == "false" or (limited == "auto" and (rng is None or not r.autolimits)):
        return -math.inf, math.inf
    if rng is None:
        raise ValueError(f"{what}: limited='true' needs a range (as MuJoCo refuses)")
    lo, hi = rng
    if not lo < hi:
        if limited == "auto":       # MuJoCo's autolimits: only an increasing range limits
            return -math.inf, math.inf
        raise ValueError(f"{what}: range={a['range']!r} must have its lower end below the "
                         f"upper (as MuJoCo refuses)")
    if jtype == "hinge":
        lo, hi = r.angle(lo), r.angle(hi)
    return lo, hi


# -- the model -------------------------------------------------------------------------------


class MjcfModel(Model):
    """A model loaded from MJCF (``load_mjcf``): a ``Model`` whose frames
    are MuJoCo's bodies, sites and joints.

    Frames: ``"world"`` (MuJoCo's body 0, under the ``parent`` given to
    ``load_mjcf``), each body by its name, each site as ``"site:<name>"``
    and each joint as ``"joint:<name>"``, the frame it moves: at its anchor,
    turned (or moved) by the joint, so that its origin is MuJoCo's
    ``xanchor`` for a hinge or ball joint, and its axis ``xaxis``.  An
    element without a name is named ``#<id>`` (its MuJoCo id: ``"#3"``,
    ``"site:#0"``).  ``body_names`` and ``site_names`` list the frames in
    MuJoCo's id order: ``poses(names=model.body_names)`` is ``xpos``/``xmat``
    as 4x4 transforms.  Geoms, cameras and lights are not frames.

    Joint values: ``q`` holds MuJoCo's ``qpos`` entries in MuJoCo's order,
    with ninpos's quaternion order (``qx qy qz qw``, last) where MuJoCo puts
    ``qw`` first; ``set_qpos`` and ``poses(qpos=...)`` take ``qpos`` exactly
    as MuJoCo lays it out, and ``qpos`` reads it back.  Hinge and slide
    values are MuJoCo's (radians, metres), ``ref`` included: a body is at
    its defined pose at ``qpos0`` (``ref``, identity quaternions, a free
    body's defined pose), where a loaded model starts.  Joint types as
    ``Joint.type``: hinge ``revolute``, slide ``prismatic``, ``ball``, free
    ``floating``.
    """

    # -- construction (load_mjcf) ------------------------------------------------------

    def _build_mjcf(self, name: str, tree: _Tree, parent: Coordsys | WCS_t) -> None:
        root_cs = Coordsys(parent, np.eye(4), name=WORLD)
        self._setup(WORLD, root_cs, Rigid3)
        for frame, up, tf in tree.frames:
            self.add(frame, up, tf)
        self._robot_name = name
        self._joints = tuple(tree.joints)
        self._floating_base = False
        self._mjcf_setup(tuple(tree.bodies), tuple(tree.sites), tree.qpos0, tree.quats)
        self._joints_in_c([WORLD, *(f[0] for f in tree.frames)])
        self.set_qpos(self._qpos0)

    def _mjcf_setup(self, bodies: tuple[str, ...], sites: tuple[str, ...],
                    qpos0: Iterable[float], quats: Iterable[int]) -> None:
        self._body_names, self._site_names = bodies, sites
        self._qpos0 = _readonly(np.array(list(qpos0), dtype=np.float64).reshape(-1))
        self._qpos_quats = tuple(quats)
        nq = self._qpos0.shape[0]
        perm = np.arange(nq, dtype=np.intp)             # q = qpos[perm]
        for k in self._qpos_quats:                      # w x y z -> x y z w
            perm[k:k + 4] = (k + 1, k + 2, k + 3, k)
        unperm = np.argsort(perm).astype(np.intp)       # qpos = q[unperm]
        perm.setflags(write=False)
        unperm.setflags(write=False)
        self._perm: npt.NDArray[np.intp] = perm
        self._unperm: npt.NDArray[np.intp] = unperm
        self._qshape = (nq,)

    # -- description ---------------------------------------------------------------------

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies' frames in MuJoCo's body order (``"world"`` first)."""
        return self._body_names

    @property
    def site_names(self) -> tuple[str, ...]:
        """The sites' frames (``"site:<name>"``) in MuJoCo's site order."""
        return self._site_names

    @property
    def qpos0(self) -> npt.NDArray[np.float64]:
        """MuJoCo's ``qpos0`` ``(nq,)``, read-only: hinge and slide ``ref``
        (radians, metres), identity quaternions ``1 0 0 0`` of ball joints,
        and the defined pose (``x y z qw qx qy qz``) of free bodies."""
        return self._qpos0

    @property
    def qpos(self) -> npt.NDArray[np.float64]:
        """The present joint values in MuJoCo's ``qpos`` layout, a copy
        (quaternions ``qw qx qy qz``, normalised)."""
        q: npt.NDArray[np.float64] = self._reg_q()[self._unperm]
        return q

    # -- joint values ---------------------------------------------------------------------

    def _as_qpos(self, qpos: Any, ndim: tuple[int, ...]) -> npt.NDArray[np.float64]:
        a = self._as_q(qpos, ndim, "qpos")
        return a if not self._qpos_quats else a[..., self._perm]

    def set_qpos(self, qpos: Any, *, stamp: float | None = None) -> None:
        """Set every joint from MuJoCo's ``qpos``, in one step.

        Parameters
        ----------
        qpos : array_like, shape (nq,)
            Finite real values in MuJoCo's order and layout (``data.qpos``):
            a free joint ``x y z qw qx qy qz``, a ball joint ``qw qx qy qz``,
            a hinge its angle (radians), a slide its displacement, ``ref``
            included (the body is at its defined pose at ``qpos == ref``).
            Quaternions are normalised.
        stamp : float, optional
            As for ``set_q``.

        Raises
        ------
        TypeError
            ``qpos`` is not real numbers.
        ValueError
            A wrong shape, a NaN or infinite value, or a zero quaternion;
            nothing changes.
        """
        if stamp is None and type(qpos) is np.ndarray and qpos.shape == self._qshape:
            if self._reg_set_q_fast(qpos.take(self._perm) if self._qpos_quats else qpos):
                return
        self._reg_set_q(self._as_qpos(qpos, (1,)), stamp, None)

    def poses(self, q: Any = None, *, qpos: Any = None, names: Iterable[str] | None = None,
              out: npt.NDArray[np.float64] | None = None,
              stamp: float | Literal["latest"] | None = None,
              hop_limit: int | None = None) -> npt.NDArray[np.float64]:
        """World poses of the frames, as ``Model.poses``; with ``qpos``, for
        MuJoCo configurations.

        Parameters
        ----------
        q : array_like, optional
            ``(nq,)`` or ``(B, nq)`` in ninpos's layout (``Model.poses``).
        qpos : array_like, optional
            ``(nq,)`` or ``(B, nq)`` MuJoCo ``qpos`` rows (as ``set_qpos``
            takes them): ``(n, 4, 4)`` or ``(B, n, 4, 4)`` poses computed in
            one call in C, the model unchanged.  Not with ``q`` or ``stamp``.
        names, out, stamp, hop_limit
            As for ``Model.poses``.

        Returns
        -------
        ndarray
            ``(n, 4, 4)`` or ``(B, n, 4, 4)`` (``out`` when given).

        Raises
        ------
        ValueError
            ``qpos`` with ``q`` or ``stamp``; a ``qpos`` of the wrong shape,
            not finite, or with a zero quaternion.
        TypeError
            ``qpos`` is not real numbers.
        """
        if qpos is not None:
            if q is not None:
                raise ValueError("poses: give q (ninpos's layout) or qpos (MuJoCo's), not both")
            q = self._as_qpos(qpos, (1, 2))
        elif q is None and names is None and out is None and stamp is None and \
                hop_limit is None:
            return self._reg_fresh_poses()      # the control-rate call, short
        return super().poses(q, names=names, out=out, stamp=stamp, hop_limit=hop_limit)

    # -- registry rules ----------------------------------------------------------------------

    def remove(self, name: str) -> None:
        """As ``Frames.remove``; a frame of the MJCF (a body, site or joint)
        cannot be removed (``ValueError``)."""
        if name in self._links:
            raise ValueError(f"{name!r} is a frame of the MJCF model {self._robot_name!r}")
        Model.remove(self, name)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore_mjcf, (self._state(), self._robot_name, self._joints, self.q,
                                [n for n in self.names if n in self._links],
                                self._body_names, self._site_names, self._qpos0,
                                self._qpos_quats))

    def __repr__(self) -> str:
        return (f"<MjcfModel {self._robot_name!r} {len(self._body_names)} bodies, "
                f"{len(self._site_names)} sites, nq={self.nq}>")


def _restore_mjcf(state: tuple[Any, ...], name: str, joints: tuple[Joint, ...],
                  q: npt.NDArray[np.float64], links: list[str], bodies: tuple[str, ...],
                  sites: tuple[str, ...], qpos0: npt.NDArray[np.float64],
                  quats: tuple[int, ...]) -> MjcfModel:
    m = MjcfModel.__new__(MjcfModel)
    m._restore(state)
    m._robot_name = name
    m._joints = tuple(joints)
    m._floating_base = False
    m._mjcf_setup(bodies, sites, qpos0, quats)
    m._joints_in_c(links)
    m._reg_restore_q(np.array(q, dtype=np.float64))
    return m


def load_mjcf(source: str | os.PathLike[str], *,
              parent: Coordsys | WCS_t = WCS) -> MjcfModel:
    """Load the kinematics of an MJCF (MuJoCo XML) model as an ``MjcfModel``.

    Parameters
    ----------
    source : str or os.PathLike
        A path, or the MJCF XML itself (a string that starts with ``<`` once
        leading whitespace and a byte-order mark are stripped).
    parent : Coordsys or WCS
        Where the world body goes (with the identity); a Rigid3 frame.

    Read: ``<worldbody>`` and the body tree (``pos`` and every orientation:
    ``quat``, ``axisangle``, ``euler`` with ``<compiler eulerseq>``,
    ``xyaxes``, ``zaxis``), ``<frame>`` (its pose composed into its
    children), sites (``fromto`` too), ``hinge``, ``slide``, ``ball`` and
    ``free`` joints and ``<freejoint>`` (``pos``: the anchor, ``axis``,
    ``ref``, ``range`` with ``limited``/``autolimits``; several joints in a
    body apply in document order), ``<compiler angle>`` (``degree``, the
    default, or ``radian``), ``<default>`` classes (nested, ``class=`` and
    ``childclass``) and ``<include file=...>``, resolved relative to the
    including file (a string's relative to the current directory; MuJoCo
    looks in the main file's folder first, which differs only when both
    folders hold the name).  Geoms, cameras, lights, inertials, assets,
    actuators and the rest do not move frames and are not read.

    Raises
    ------
    ValueError
        Bad MJCF, naming the element and the attribute: malformed XML, any
        document type declaration or entity (in included files too), a root
        other than ``<mujoco>``, a missing or twice-included file (a cycle
        too), numbers that are not numbers, the wrong count of them, or not
        finite; a zero quaternion or axis (an axis shorter than ``1e-14``,
        as MuJoCo), several orientations on one element, an unknown joint
        type or default class, repeated names, a free joint below another
        body or with other joints (more than 6 degrees of freedom in a
        body), joints in the world body, a bad ``<compiler>`` ``angle`` or
        ``eulerseq``; elements that generate or move bodies, which are not
        supported: ``<replicate>``, ``<attach>``, ``<composite>``,
        ``<flexcomp>``, ``<compiler alignfree="true">``, ``<freejoint
        align="true">``.
    TypeError
        ``source`` is neither a path nor a string; ``parent`` is not a
        Rigid3 frame.
    FileNotFoundError
        A path that does not exist.

    Notes
    -----
    An ``<include>`` reads the file it names, wherever it is: load MJCF
    strings and files you trust, or check their includes first.

    Examples
    --------
    >>> import numpy as np
    >>> import ninpos
    >>> arm = ninpos.load_mjcf('''
    ... <mujoco>
    ...   <worldbody>
    ...     <body name="upper" pos="0 0 1">
    ...       <joint name="shoulder" axis="0 1 0"/>
    ...       <body name="lower" pos="0 0 0.5">
    ...         <joint name="elbow" axis="0 1 0" pos="0 0 0.1" ref="90"/>
    ...         <site name="tip" pos="0 0 0.4"/>
    ...       </body>
    ...     </body>
    ...   </worldbody>
    ... </mujoco>''')
    >>> arm.body_names, arm.site_names, arm.qpos0.round(4)
    (('world', 'upper', 'lower'), ('site:tip',), array([0.    , 1.5708]))
    >>> arm.set_qpos([0.3, np.pi / 2])
    >>> arm["site:tip"].tf_to_WCS()[:3, 3].round(4)
    array([0.266 , 0.    , 1.8598])
    >>> arm.names
    ['world', 'joint:shoulder', 'upper', 'joint:elbow', 'lower', 'site:tip']
    >>> arm.poses(qpos=np.zeros((10, arm.nq))).shape
    (10, 6, 4, 4)
    """
    if not isinstance(parent, (Coordsys, WCS_t)):
        raise TypeError(f"parent must be a Coordsys or WCS, got {type(parent).__name__}")
    if isinstance(parent, Coordsys) and parent.traits is not Rigid3:
        raise TypeError(f"an MJCF model needs a Rigid3 parent, got {parent.traits.name}")
    text, where = _read_source(source, None, "MJCF")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{where}: malformed XML: {exc}") from None
    if root.tag != "mujoco":
        raise ValueError(f"{where}: the root element is <{root.tag}>, not <mujoco>")
    r = _Reader(where)
    r.expand(root, where if isinstance(text, bytes) else None)   # a file's bytes: its path
    r.compiler(root)
    r.defaults(root)
    tree = _read(r, root)
    model = MjcfModel.__new__(MjcfModel)
    model._build_mjcf(root.get("model", "MuJoCo Model"), tree, parent)
    return model
