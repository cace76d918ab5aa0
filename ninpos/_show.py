"""Seeing a tree: ``show_tree`` (text), ``to_dot`` (Graphviz) and ``plot_frames``
(matplotlib).

All three read the same description of a forest (``_forest``): the frames in
parents-first order, each with its parent's position, its label and its
handle.  ``x`` is a ``Frames`` or ``Model`` (labels are the registry's names,
the structure is the registry's) or any iterable of ``Coordsys`` (the forest
they span up to the world: their ancestors are drawn too, and the world is
drawn as ``WCS``).  Nothing here recurses, so chains of any depth are drawn.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ninpos._coordsys import Coordsys
from ninpos.frames import Frames

__all__ = ["plot_frames", "show_tree", "to_dot"]

#: Indentation levels drawn in full by ``show_tree``; deeper lines slide the
#: window (see ``show_tree``) so that the drawing stays linear in size.
MAX_INDENT = 32


class _Forest(NamedTuple):
    labels: list[str]
    parent: list[int]           # position of the parent, -1 for a root
    handles: list[Coordsys]
    marks: list[list[str]]      # extra marks per frame, e.g. "unconnected"


def _forest(x: Any) -> _Forest:
    """The forest drawn for ``x``, parents before children."""
    if isinstance(x, Frames):
        return _registry_forest(x)
    if isinstance(x, (str, bytes)) or not isinstance(x, Iterable):
        raise TypeError(f"expected a Frames, a Model or an iterable of Coordsys, "
                        f"got {type(x).__name__}")
    given = list(x)
    for i, cs in enumerate(given):
        if not isinstance(cs, Coordsys):
            raise TypeError(f"item {i} is a {type(cs).__name__}, not a Coordsys")
    # Walk each handle up until a frame already placed (or the world), then
    # place the path top-down: parents first, each frame once, no recursion.
    pos: dict[Coordsys, int] = {}
    handles: list[Coordsys] = []
    parent: list[int] = []
    wcs_of: dict[str, int] = {}             # traits name -> position of its WCS
    preferred = {cs: cs for cs in given}    # the caller's own handle of a node
    for cs in given:
        path: list[Coordsys] = []
        cur: Coordsys | None = cs
        while cur is not None and not cur.is_wcs and cur not in pos:
            path.append(cur)
            cur = cur.parent
        if cur is None or cur.is_wcs:
            top_traits = (path[-1] if path else cs).traits.name
            top = wcs_of.get(top_traits)
            if top is None:
                top = wcs_of[top_traits] = len(handles)
                handles.append(path[-1].parent if path else cs)  # type: ignore[arg-type]
                parent.append(-1)
        else:
            top = pos[cur]
        for node in reversed(path):
            pos[node] = len(handles)
            handles.append(preferred.get(node, node))
            parent.append(top)
            top = pos[node]
    many_worlds = len(wcs_of) > 1
    labels = []
    for cs in handles:
        if cs.is_wcs:
            labels.append(f"WCS {cs.traits.name}" if many_worlds else "WCS")
        else:
            labels.append(cs.name if cs.name is not None else "<unnamed>")
    return _Forest(labels, parent, handles, [[] for _ in handles])


def _registry_forest(fr: Frames) -> _Forest:
    # One state of the registry, read in one call: O(n).
    names, parent, handles, unconnected = fr._reg_forest()
    marks = [["unconnected"] if u else [] for u in unconnected]
    return _Forest(names, parent, handles, marks)


def _children(parent: list[int]) -> tuple[list[int], list[list[int]]]:
    roots: list[int] = []
    kids: list[list[int]] = [[] for _ in parent]
    for i, p in enumerate(parent):
        (roots if p < 0 else kids[p]).append(i)
    return roots, kids


def _history(cs: Coordsys) -> dict[str, float] | None:
    """Summary of ``cs.history()`` (stamps, transforms) when the node holds
    samples: sample count, first and newest stamp, mean rate (None below two
    samples or over a zero span).  None for a static node (no samples)."""
    if cs.is_wcs:
        return None
    stamps = np.asarray(cs.history()[0], dtype=np.float64).ravel()
    n = stamps.size
    if n == 0:
        return None
    t0, t1 = float(stamps.min()), float(stamps.max())
    out = {"samples": n, "first": t0, "newest": t1}
    if n >= 2 and t1 > t0:
        out["rate"] = (n - 1) / (t1 - t0)
    return out


def _stamp_text(t: float) -> str:
    """A stamp as a reader wants it: a plausible Unix epoch time (1973 to
    2100, as ROS bags hold) as its UTC date and time to the millisecond,
    anything else as seconds."""
    if 1e8 < t < 4.1e9:
        import datetime

        when = datetime.datetime.fromtimestamp(t, datetime.timezone.utc)
        return when.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"
    return f"{t:.6g} s"


def _history_text(h: dict[str, float]) -> str:
    """``history: 11 samples from 10 s over 1 s, 10 Hz``: where the samples
    start, how long they span and how often they come (epoch stamps as a
    date: printed as seconds they would all read 1.7e+09)."""
    n = int(h["samples"])
    if n == 1:
        return f"history: 1 sample at {_stamp_text(h['first'])}"
    text = (f"history: {n} samples from {_stamp_text(h['first'])} over "
            f"{h['newest'] - h['first']:.6g} s")
    if "rate" in h:
        text += f", {h['rate']:.4g} Hz"
    return text


def _marks(f: _Forest, i: int) -> list[str]:
    cs = f.handles[i]
    marks = list(f.marks[i])
    if not cs.is_wcs and cs.locked:
        marks.insert(0, "locked")
    h = _history(cs)
    if h is not None:
        marks.append(_history_text(h))
    return marks


def show_tree(x: Any) -> str:
    """A text drawing of a frame tree, in the style of the ``tree`` command.

    Parameters
    ----------
    x : Frames, Model or iterable of Coordsys
        A registry (labels are its names; the drawing starts at its root) or
        handles (the forest they span up to the world, drawn as ``WCS``;
        labels are ``cs.name`` or ``<unnamed>``).

    Returns
    -------
    str
        One line a frame, parents before children, each child under its
        parent with a ``├──``/``└──`` connector.  Marks follow the label in
        brackets: ``[locked]``, ``[unconnected]`` (a ``Frames`` parent that
        was never set) and, for a node with a ``history()``, its sample count,
        time range, mean rate and newest stamp.

    Notes
    -----
    Lines deeper than ``MAX_INDENT`` (32) levels are drawn with only their
    last 32 levels of indentation, after a ``(+k)`` prefix that counts the
    levels left out, so a chain of any depth gives a drawing of linear size.
    ``str(frames)`` is ``show_tree(frames)``.

    Examples
    --------
    >>> from ninpos import Frames, show_tree
    >>> fr = Frames()
    >>> _ = fr.add("base", "world"); _ = fr.add("arm", "base"); _ = fr.add("cam", "world")
    >>> fr["arm"].lock()
    >>> print(show_tree(fr))
    world
    ├── base
    │   └── arm [locked]
    └── cam
    """
    f = _forest(x)
    roots, kids = _children(f.parent)
    lines: list[str] = []
    # Stack of (frame, depth, is_last); ``bars`` holds one "│   "/"    " per
    # level above the current line.
    stack = [(r, 0, True) for r in reversed(roots)]
    bars: list[str] = []
    while stack:
        i, depth, last = stack.pop()
        del bars[max(depth - 1, 0):]
        label = f.labels[i]
        marks = _marks(f, i)
        if marks:
            label += " " + " ".join(f"[{m}]" for m in marks)
        if depth == 0:
            lines.append(label)
        else:
            shown = bars[-(MAX_INDENT - 1):] if MAX_INDENT > 1 else []
            hidden = depth - 1 - len(shown)
            lead = f"(+{hidden}) " if hidden else ""
            lines.append(lead + "".join(shown) + ("└── " if last else "├── ") + label)
            bars.append("    " if last else "│   ")
        ch = kids[i]
        for k in range(len(ch) - 1, -1, -1):
            stack.append((ch[k], depth + 1, k == len(ch) - 1))
    return "\n".join(lines)


def _translation(cs: Coordsys) -> npt.NDArray[np.float64]:
    tf = np.asarray(cs.tf)
    return tf if tf.ndim == 1 else tf[:-1, -1]


def _dot_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def to_dot(x: Any) -> str:
    """Graphviz DOT source of a frame tree (what tf2's ``view_frames`` draws).

    Parameters
    ----------
    x : Frames, Model or iterable of Coordsys
        As for `show_tree`.

    Returns
    -------
    str
        A ``digraph``: one node a frame (``f0``, ``f1``, ... in `show_tree`'s
        order, labelled with the frame's label and its marks), one edge from
        each parent to each child, labelled ``t = [x, y, z]`` with the child's
        local translation (``%.6g``), for a link of a ``Model`` the joint
        that moves it (``joint: name (type)``), and for a node with a
        history its sample count, first stamp (a UTC date for epoch
        stamps), span and mean rate.

    Examples
    --------
    >>> from ninpos import Frames, to_dot, transforms
    >>> fr = Frames()
    >>> _ = fr.add("base", "world", transforms.translation([1.0, 0.0, 0.5]))
    >>> print(to_dot(fr), end="")
    digraph frames {
      node [shape=box, style=rounded];
      f0 [label="world"];
      f1 [label="base"];
      f0 -> f1 [label="t = [1, 0, 0.5]"];
    }
    """
    f = _forest(x)
    out = ["digraph frames {", "  node [shape=box, style=rounded];"]
    for i, label in enumerate(f.labels):
        marks = [m for m in _marks(f, i) if not m.startswith("history")]
        text = label + "".join(f"\n[{m}]" for m in marks)
        out.append(f"  f{i} [label={_dot_str(text)}];")
    joints = getattr(x, "joints", ()) if isinstance(x, Frames) else ()
    joint_of = {j.child: j for j in joints}
    for i, p in enumerate(f.parent):
        if p < 0:
            continue
        t = ", ".join(f"{v:.6g}" for v in _translation(f.handles[i]) + 0.0)
        text = f"t = [{t}]"
        j = joint_of.get(f.labels[i])
        if j is not None:
            text += f"\njoint: {j.name} ({j.type})"
        h = _history(f.handles[i])
        if h is not None:
            text += f"\nsamples: {int(h['samples'])}\nfrom: {_stamp_text(h['first'])}"
            if h["newest"] > h["first"]:
                text += f"\nspan: {h['newest'] - h['first']:.6g} s"
            if "rate" in h:
                text += f"\nrate: {h['rate']:.4g} Hz"
        out.append(f"  f{p} -> f{i} [label={_dot_str(text)}];")
    out.append("}")
    return "\n".join(out) + "\n"


def _world_poses(f: _Forest) -> npt.NDArray[np.float64]:
    """World pose of every frame as a 4x4 (2-D frames at z = 0), composed
    top-down once per frame; a locked frame's pose is its cache, as in a walk."""
    n = len(f.handles)
    out = np.empty((n, 4, 4))
    for i, cs in enumerate(f.handles):
        shape = cs.traits.tf_shape
        if shape not in ((4, 4), (3, 3)):
            raise TypeError(f"plot_frames draws 2-D and 3-D frames with a matrix pose, "
                            f"not {cs.traits.name}")
        if cs.is_wcs or cs.locked or f.parent[i] < 0:
            m = cs.tf_to_WCS()
        else:
            m = cs.tf
        if shape == (3, 3):
            m3 = np.eye(4)
            m3[:2, :2], m3[:2, 3] = m[:2, :2], m[:2, 2]
            m = m3
        p = f.parent[i]
        out[i] = m if (p < 0 or cs.locked) else out[p] @ m
    return out


#: The ``labels=`` modes of `plot_frames`.
_LABEL_MODES = ("leaves", "all", "none")
#: Origins closer than this fraction of the drawing's size coincide: one text.
COINCIDE = 1e-9
#: With ``labels="leaves"``, texts closer than this fraction of the drawing's
#: size are merged into one (a gripper's fingertips, a camera's frames).
NEAR = 0.08


def _coinciding(origins: npt.NDArray[np.float64], tol: float) -> list[list[int]]:
    """Groups of points linked by steps of at most ``tol`` (per coordinate):
    single linkage, each group in index order, groups in the order of their
    first point.  A grid of cells of side ``tol`` finds the neighbours."""
    n = len(origins)
    root = list(range(n))

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    cells: dict[tuple[int, ...], list[int]] = {}
    near = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]
    for m, o in enumerate(origins):
        key = tuple(int(c) for c in np.floor(o / tol))
        for d in near:
            for other in cells.get((key[0] + d[0], key[1] + d[1], key[2] + d[2]), ()):
                if np.abs(origins[other] - o).max() <= tol:
                    root[find(m)] = find(other)
        cells.setdefault(key, []).append(m)
    groups: dict[int, list[int]] = {}
    for m in range(n):
        groups.setdefault(find(m), []).append(m)
    return sorted(groups.values())


def _label_texts(f: _Forest, origins: npt.NDArray[np.float64], size: float,
                 labels: Any) -> list[tuple[int, str]]:
    """(frame the text sits at, text) for each text `plot_frames` writes:
    ``labels`` as it takes it, checked before anything is drawn; ``size`` is
    the drawing's."""
    groups = _coinciding(origins, COINCIDE * size)
    near = NEAR * size
    if labels is True:
        labels = "all"
    elif labels is False:
        labels = "none"
    if isinstance(labels, str):
        if labels not in _LABEL_MODES:
            raise ValueError(f"labels must be one of {', '.join(map(repr, _LABEL_MODES))} "
                             f"or an iterable of frame labels, got {labels!r}")
        if labels == "none":
            return []
        if labels == "all":
            chosen = set(range(len(f.labels)))
        else:
            roots, kids = _children(f.parent)
            chosen = set(roots) | {i for i, k in enumerate(kids) if not k}
        keep = None             # a chosen group shows all its frames
    elif isinstance(labels, Iterable):
        wanted = list(labels)
        bad = [w for w in wanted if not isinstance(w, str)]
        if bad:
            raise TypeError(f"labels: frame labels are str, got {type(bad[0]).__name__}")
        known = set(f.labels)
        unknown = [w for w in wanted if w not in known]
        if unknown:
            raise ValueError(f"labels: no frame labelled {', '.join(map(repr, unknown))}")
        asked = set(wanted)
        chosen = {i for i, name in enumerate(f.labels) if name in asked}
        keep = chosen           # only the frames asked for
    else:
        raise TypeError(f"labels must be a str or an iterable of frame labels, "
                        f"got {type(labels).__name__}")
    out = []
    for g in groups:
        if chosen.isdisjoint(g):
            continue
        shown = [i for i in g if keep is None or i in keep]
        out.append((g[0], [f.labels[i] for i in shown]))
    if isinstance(labels, str) and labels == "leaves":
        out = _merge_near(out, origins, near)
    return [(i, ", ".join(names)) for i, names in out]


#: A merged text longer than this many characters is shortened.
_MERGED_CHARS = 40


def _merge_near(texts: list[tuple[int, list[str]]], origins: npt.NDArray[np.float64],
                near: float) -> list[tuple[int, list[str]]]:
    """Texts whose frames lie within ``near`` of each other become one: their
    labels joined when short (``finger_left, finger_right, tool``), else the
    common start of the labels, up to a separator, and how many frames it
    stands for (``gripper_left_* (5 frames)``), else the first label and a
    count (``wrist + 3 more``)."""
    at = [i for i, _ in texts]
    out = []
    for cluster in _coinciding(origins[at], near):
        names = [n for c in cluster for n in texts[c][1]]
        joined = ", ".join(names)
        if len(cluster) == 1 or len(joined) <= _MERGED_CHARS:
            out.append((texts[cluster[0]][0], names))
            continue
        stem = os.path.commonprefix(names)
        cut = max(stem.rfind(c) for c in "_-./ ")
        stem = stem[:cut + 1] if cut >= 0 else stem
        text = (f"{stem}* ({len(names)} frames)" if len(stem) >= 3
                else f"{names[0]} + {len(names) - 1} more")
        out.append((texts[cluster[0]][0], [text]))
    return out


def plot_frames(x: Any, ax: Any = None, *, length: float = 0.1, labels: Any = "leaves",
                legend: bool = True) -> Any:
    """Draw each frame's axes and a line to its parent on a matplotlib 3-D axes.

    Parameters
    ----------
    x : Frames, Model or iterable of Coordsys
        As for `show_tree`; poses are world poses (a ``Model`` at its
        current ``q``).  2-D frames are drawn in the plane z = 0.
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D, optional
        Axes to draw on; a new figure with 3-D axes when None.
    length : float
        Length of each drawn axis, in world units.
    labels : {"leaves", "all", "none"} or iterable of str
        Which frames get their label written at their origin.  ``"leaves"``
        (the default): the roots and the leaves of the tree (a robot's base,
        tool, feet, sensors), which keeps a drawing of many frames readable,
        and leaves within 8 % of the drawing's size of each other share one
        text (joined if short, else ``"gripper_left_* (5 frames)"``);
        ``"all"``: every frame; ``"none"``: no text; an iterable of labels:
        those frames only.  Frames whose origins coincide (within ``1e-9``
        times the drawing's size) share one text, their labels joined in
        tree order (``"world, base_link, base"``); an iterable lists only
        the frames it names.  ``True`` and ``False`` mean ``"all"`` and
        ``"none"``.
    legend : bool
        Add a legend saying which colour is which axis.

    Returns
    -------
    Axes3D
        The axes.  Each frame adds three lines from its origin ``o`` to
        ``o + length * axis``: x red, y green, z blue (labels
        ``"_x <frame>"``, ``"_y <frame>"``, ``"_z <frame>"``), and a frame
        with a parent adds a grey line from the parent's origin to its own
        (label ``"_link <frame>"``).  The limits make a cube around the
        frames so the drawing keeps its proportions, with at most five ticks
        an axis.

    Raises
    ------
    ImportError
        matplotlib is missing: install the ``plot`` extra (``pip install
        "ninpos[plot]"``).
    ValueError
        ``length`` is not a positive finite number, ``ax`` is not a 3-D
        axes, ``labels`` is an unknown mode or names a frame not drawn.
    TypeError
        ``labels`` is neither a str nor an iterable of str.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from ninpos import Frames, plot_frames, transforms
    >>> fr = Frames()
    >>> _ = fr.add("base", "world")                  # at the world's origin
    >>> _ = fr.add("tool", "base", transforms.translation([0.0, 0.0, 0.5]))
    >>> ax = plot_frames(fr)
    >>> [t.get_text().strip() for t in ax.texts]
    ['world, base', 'tool']
    """
    try:
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
        from matplotlib.ticker import MaxNLocator
    except ImportError as e:
        raise ImportError('plot_frames needs matplotlib: pip install "ninpos[plot]"') from e
    if not (isinstance(length, (int, float)) and np.isfinite(length) and length > 0):
        raise ValueError(f"length must be a positive finite number, got {length!r}")
    if ax is not None and getattr(ax, "name", None) != "3d":
        raise ValueError("ax must be a matplotlib 3-D axes (projection='3d')")
    f = _forest(x)
    poses = _world_poses(f)
    origins = poses[:, :3, 3]
    lo = origins.min(axis=0) - length
    hi = origins.max(axis=0) + length
    size = float((hi - lo).max())
    texts = _label_texts(f, origins, size, labels)
    if ax is None:
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
    colours = ("red", "green", "blue")
    for i, label in enumerate(f.labels):
        o = origins[i]
        p = f.parent[i]
        if p >= 0:
            q = origins[p]
            ax.plot([q[0], o[0]], [q[1], o[1]], [q[2], o[2]], color="0.5", lw=1.0,
                    label=f"_link {label}")
        for k, (axis, colour) in enumerate(zip("xyz", colours, strict=True)):
            tip = o + length * poses[i, :3, k]
            ax.plot([o[0], tip[0]], [o[1], tip[1]], [o[2], tip[2]], color=colour, lw=2.0,
                    label=f"_{axis} {label}")
    for i, text in texts:
        o = origins[i]
        ax.text(o[0], o[1], o[2], " " + text, fontsize=7,
                bbox={"boxstyle": "square,pad=0.1", "facecolor": "white", "alpha": 0.6,
                      "edgecolor": "none"})
    mid, half = (lo + hi) / 2, size / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    for name, a in zip("xyz", (ax.xaxis, ax.yaxis, ax.zaxis), strict=True):
        a.set_major_locator(MaxNLocator(nbins=4))
        a.set_label_text(name)
    ax.tick_params(labelsize=7)
    if legend:
        ax.legend(handles=[Line2D([], [], color=c, lw=2.0, label=f"{a} axis")
                           for a, c in zip("xyz", colours, strict=True)],
                  loc="upper left", fontsize=7, frameon=False)
    return ax
