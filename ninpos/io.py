"""ROS stamps and bags: ``ros_stamp`` and ``read_tf_bag``.

``read_tf_bag`` reads through the optional ``rosbags`` package (the extra
``ninpos[ros]``), imported only when it is called: ``import ninpos`` and
``import ninpos.io`` never import it (docs/design.md, "Named frames and robot
models").

>>> from ninpos.io import ros_stamp
>>> ros_stamp(12, 500_000_000)
12.5
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from ninpos._ros import ros_stamp
from ninpos.frames import Frames

__all__ = ["read_tf_bag", "ros_stamp"]

#: Message types read from the topics: ROS 2 (and ROS 1 ``tf2_msgs``) and ROS 1 ``tf``.
TF_MSGTYPES = frozenset({"tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"})


def _open_error(path: str, e: BaseException) -> ValueError:
    return ValueError(f"{path!r} is not a readable ROS bag ({type(e).__name__}: {e})")


def read_tf_bag(path: str | os.PathLike[str], *, topics: Iterable[str] = ("/tf", "/tf_static"),
                frames: Frames | None = None) -> Frames:
    """Read the transforms of a ROS 1 or ROS 2 bag into a ``Frames``.

    Every ``tf2_msgs/msg/TFMessage`` (or ROS 1 ``tf/tfMessage``) on
    ``topics`` is read, in bag order; the result is what
    ``frames.set_msg(transform, static=...)`` of each of its transforms, in
    bag order, gives: ``set(child, parent, tf, stamp=ros_stamp(header
    stamp))``, with a leading ``/`` stripped from the frame ids.  A topic
    whose name ends in ``_static`` holds static transforms, set without a
    stamp (they set the present transform, not the history).

    rosbags reads the container only (ROS 1 ``.bag``, ROS 2 sqlite3 or
    mcap); the messages are decoded in C (``ninpos/src/pos_rosmsg.h``: ROS
    1 serialisation, CDR in either byte order) and each frame's samples are
    recorded in bulk (``Frames.set_series``), bit for bit what the
    per-message path gives: the same frame names in the same order, the
    same parents (re-parenting mid-bag clears a frame's history), the same
    samples, present transforms and connectivity.

    Parameters
    ----------
    path : str or os.PathLike
        A ROS 1 ``.bag`` file or a ROS 2 bag directory.
    topics : iterable of str, optional
        Topics to read (default ``("/tf", "/tf_static")``).
    frames : Frames, optional
        Registry to add to; by default a new ``Frames(cache_time=inf)``, so
        that a bag longer than 10 s is kept whole.  The ``cache_time`` of
        every frame of ``frames`` that receives a stamped transform is set to
        ``inf`` first, for the same reason.

    Returns
    -------
    Frames

    Raises
    ------
    ImportError
        ``rosbags`` is not installed (``pip install ninpos[ros]``).
    ValueError
        ``path`` is not a bag, or is empty, truncated or corrupt (a message
        that cannot be decoded is named by its index and topic), holds no
        transform on ``topics``, holds another message type on one of them
        (naming the topic and its type), or holds a transform ``set_msg``
        refuses (naming the message: an empty frame id, a non-unit
        quaternion, a cycle, the root frame as a child ...).  The message
        names the path.  The whole bag is read and checked before any frame
        is set, so a refused bag leaves ``frames`` unchanged.
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:        # pragma: no cover - rosbags is in the test extra
        raise ImportError("ninpos.io.read_tf_bag needs the rosbags package: "
                          "pip install 'ninpos[ros]'") from e
    from pathlib import Path

    from ninpos._ros import RosMsgError, decode_tf_messages

    if isinstance(topics, str):
        raise TypeError("topics must be an iterable of topic names, not a str")
    wanted = set(topics)
    if frames is not None and not isinstance(frames, Frames):
        raise TypeError(f"frames must be a ninpos.Frames, got {type(frames).__name__}")
    name = os.fspath(path)
    if not os.path.exists(name):
        raise ValueError(f"{name!r} is not a readable ROS bag (no such file or directory)")
    raws: list[Any] = []
    conn_of: list[Any] = []
    ros1 = False
    try:
        with AnyReader([Path(name)],
                       default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            ros1 = not reader.is2
            conns = [c for c in reader.connections if c.topic in wanted]
            for c in conns:
                if c.msgtype not in TF_MSGTYPES:
                    raise ValueError(f"{name!r}: topic {c.topic!r} holds {c.msgtype}, "
                                     f"not tf2_msgs/msg/TFMessage")
            # (an empty connection list would mean every connection to rosbags)
            for conn, _, raw in reader.messages(connections=conns) if conns else ():
                raws.append(raw)
                conn_of.append(conn)
    except ValueError as e:
        if str(e).startswith(repr(name)):
            raise
        raise _open_error(name, e) from e
    except Exception as e:          # rosbags' readers, sqlite3, struct, zstd ...
        raise _open_error(name, e) from e
    topic_of = [c.topic for c in conn_of]
    static_of = [t.endswith("_static") for t in topic_of]
    try:
        decoded = decode_tf_messages(raws, static_of, ros1)
    except RosMsgError as e:
        where = f"message {e.index} on {topic_of[e.index]!r}"
        if e.malformed:
            raise ValueError(f"{name!r} is not a readable ROS bag ({where}: {e})") from None
        raise ValueError(f"{name!r}: {where}: {e}") from None
    if not len(decoded[0]):
        raise ValueError(f"{name!r} holds no transform on the topics {sorted(wanted)}")
    fr = Frames(cache_time=float("inf")) if frames is None else frames
    try:
        _record(fr, decoded, static_of, frames is not None)
    except _Refused as e:
        k = e.args[0]
        raise ValueError(f"{name!r}: message {k} on {topic_of[k]!r}: {e.args[1]}") from None
    return fr


class _Refused(Exception):
    """(message index, reason): a transform ``set`` would refuse."""


def _record(fr: Frames, decoded: tuple[Any, ...], static_of: list[bool],
            given: bool) -> None:
    """Record the decoded transforms into ``fr`` as ``set_msg`` of each, in
    order, would.

    Only the transforms that change the tree's structure (a new frame, a
    re-parented one) need to be replayed in order, with ``set``; the
    structure is first simulated on names, so that a transform ``set``
    would refuse (a cycle, the root as a child, a frame its own parent) is
    found before anything changes.  Then each frame receives the samples it
    keeps: those after its last re-parenting (which cleared its history),
    in order, as runs of ``set_series`` (stamped) and ``set`` (static).
    """
    import numpy as np

    msg, parent, child, stamps, tfs, names = decoded
    traits = fr.traits
    try:
        traits.validate(tfs[0])
    except (TypeError, ValueError) as e:
        raise _Refused(int(msg[0]), str(e)) from None
    root = fr.root
    n = len(child)
    # Structural candidates: each child's first transform, a change of
    # parent, a parent's first appearance.
    order = np.argsort(child, kind="stable")
    c_sorted, p_sorted = child[order], parent[order]
    first = np.ones(n, dtype=bool)
    first[1:] = c_sorted[1:] != c_sorted[:-1]
    changed = np.zeros(n, dtype=bool)
    changed[1:] = ~first[1:] & (p_sorted[1:] != p_sorted[:-1])
    cand = np.zeros(n, dtype=bool)
    cand[order[first | changed]] = True
    cand[np.unique(parent, return_index=True)[1]] = True
    # Simulate, on names, what each candidate does; record the replays.
    up: dict[str, str | None] = {f: fr.parent_of(f) for f in fr}
    start: dict[int, int] = {}          # child id -> first transform it keeps
    replay: list[int] = []
    for k in np.flatnonzero(cand).tolist():
        p, c = names[parent[k]], names[child[k]]
        if c == root:
            raise _Refused(int(msg[k]), f"the root frame {c!r} has no parent to set")
        if c == p:
            raise _Refused(int(msg[k]), f"frame {c!r} cannot be its own parent")
        if p not in up:
            up[p] = root
        if c in up and up[c] == p:
            continue
        if c in up:
            a: str | None = p
            while a is not None:
                if a == c:
                    raise _Refused(int(msg[k]),
                                   "set_parent would make a cycle: the new parent is the "
                                   "node itself or one of its descendants")
                a = up.get(a)
        up[c] = p
        start[int(child[k])] = k
        replay.append(k)
    for k in replay:                     # in bag order: names registered as set_msg does
        fr.set(names[child[k]], names[parent[k]], tfs[k])
    # The samples each frame keeps, by runs of static and stamped transforms.
    static_t = np.asarray(static_of, dtype=bool)[msg]
    bounds = np.flatnonzero(first).tolist() + [n]
    for g in range(len(bounds) - 1):
        idx = order[bounds[g]:bounds[g + 1]]
        cid = int(child[idx[0]])
        idx = idx[idx >= start.get(cid, 0)]
        c = names[cid]
        p = names[parent[idx[0]]]
        st = static_t[idx]
        if given and not st.all() and fr[c].cache_time != float("inf"):
            fr[c].cache_time = float("inf")
        cuts = [0] + (np.flatnonzero(st[1:] != st[:-1]) + 1).tolist() + [len(idx)]
        for a0, b0 in zip(cuts[:-1], cuts[1:], strict=True):
            run = idx[a0:b0]
            if st[a0]:
                fr.set(c, p, tfs[run[-1]])
            else:
                fr.set_series(c, p, stamps[run], tfs[run])
