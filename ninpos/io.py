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

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ninpos._ros import msg_stamp, ros_stamp
from ninpos.frames import Frames

__all__ = ["JointStatesRead", "read_joint_states", "read_tf_bag", "ros_stamp"]

#: Message types read from the topics: ROS 2 (and ROS 1 ``tf2_msgs``) and ROS 1 ``tf``.
TF_MSGTYPES = frozenset({"tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"})


#: Message types of ``read_joint_states`` (ROS 2 and ROS 1 names).
JOINT_STATE_MSGTYPES = frozenset({"sensor_msgs/msg/JointState"})


def _open_error(path: str, e: BaseException) -> ValueError:
    return ValueError(f"{path!r} is not a readable ROS bag ({type(e).__name__}: {e})")


def _need_rosbags(what: str) -> None:
    """``ImportError`` naming the extra when rosbags is not installed."""
    try:
        import rosbags  # noqa: F401
    except ImportError as e:        # pragma: no cover - rosbags is in the test-peers extra
        raise ImportError(f"ninpos.io.{what} needs the rosbags package: "
                          f"pip install 'ninpos[ros]'") from e


def _read_bag(name: str, topics: set[str], msgtypes: frozenset[str], want: str,
              keep: Any) -> bool:
    """Read the messages on ``topics`` of the bag ``name`` in bag order, each
    handed to ``keep(reader, connection, raw bytes)``; True for a ROS 1 bag.
    A topic of another type than ``msgtypes`` raises ``ValueError`` naming it
    and its type (``want`` says what was expected), before any message is
    read; anything the readers raise becomes ``ValueError`` naming the path."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not os.path.exists(name):
        raise ValueError(f"{name!r} is not a readable ROS bag (no such file or directory)")
    try:
        with AnyReader([Path(name)],
                       default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for c in conns:
                if c.msgtype not in msgtypes:
                    raise ValueError(f"{name!r}: topic {c.topic!r} holds {c.msgtype}, "
                                     f"not {want}")
            # (an empty connection list would mean every connection to rosbags)
            for conn, _, raw in reader.messages(connections=conns) if conns else ():
                keep(reader, conn, raw)
            return not reader.is2
    except ValueError as e:
        if str(e).startswith(repr(name)):
            raise
        raise _open_error(name, e) from e
    except Exception as e:          # rosbags' readers, sqlite3, struct, zstd ...
        raise _open_error(name, e) from e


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
        ``frames``, or the new registry, with the bag's transforms.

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
    _need_rosbags("read_tf_bag")

    from ninpos._ros import RosMsgError, decode_tf_messages

    if isinstance(topics, str):
        raise TypeError("topics must be an iterable of topic names, not a str")
    wanted = set(topics)
    if frames is not None and not isinstance(frames, Frames):
        raise TypeError(f"frames must be a ninpos.Frames, got {type(frames).__name__}")
    name = os.fspath(path)
    raws: list[Any] = []
    conn_of: list[Any] = []

    def keep(reader: Any, conn: Any, raw: bytes) -> None:
        raws.append(raw)
        conn_of.append(conn)

    ros1 = _read_bag(name, wanted, TF_MSGTYPES, "tf2_msgs/msg/TFMessage", keep)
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
        if c == root and not fr._may_move_root:
            raise _Refused(int(msg[k]), f"the root frame {c!r} has no parent to set")
        if c == p:
            raise _Refused(int(msg[k]), f"frame {c!r} cannot be its own parent")
        if p not in up:
            up[p] = fr._unconnected_parent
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


@dataclass(frozen=True)
class JointStatesRead:
    """What ``read_joint_states`` read.

    Parameters
    ----------
    messages : int
        ``JointState`` messages read.
    samples : int
        Link samples recorded (mimic links included).
    skipped : int
        Distinct joint names skipped: names the model does not have, and
        mimic or fixed joints (their motion comes from elsewhere).
    skipped_names : tuple of str
        Those names, sorted.

    Notes
    -----
    A frozen dataclass: each parameter is the attribute of that name.
    """

    messages: int
    samples: int
    skipped: int
    skipped_names: tuple[str, ...] = ()


def read_joint_states(path: str | os.PathLike[str], model: Any, *,
                      topic: str = "/joint_states") -> JointStatesRead:
    """Read the ``sensor_msgs/JointState`` messages of a ROS 1 or ROS 2 bag
    into ``model`` (a ``Model``): robot_state_publisher, offline.

    For each message, the named joints' positions are recorded at its header
    stamp, as ``model.set_joints(values, stamp=ros_stamp(header stamp))``:
    a sample on each named joint's link and on the mimic links that follow
    it; the other joints keep their own histories (a partial message is
    answered as robot_state_publisher and tf2 would).  Names the model does
    not have, and names of mimic or fixed joints and of joints with
    several values in ``q`` (free, planar, ball), are skipped and counted.
    The ``cache_time`` of every link of a moving joint is set to ``inf``
    first, so that the whole bag is kept.  Then ``model.lookup(...,
    stamp=t)`` and ``model.poses(stamp=t)`` answer what tf2 would have
    answered during the recording; with ``read_tf_bag(path, frames=model)``
    one ``Model`` holds the robot from its joint states and the world from
    ``/tf``.

    Parameters
    ----------
    path : str or os.PathLike
        A ROS 1 ``.bag`` file or a ROS 2 bag directory.
    model : Model
        The robot to record the joint states into.
    topic : str, optional
        Default ``"/joint_states"``.

    Returns
    -------
    JointStatesRead
        ``messages``, ``samples`` and ``skipped``, readable as attributes.

    Raises
    ------
    ImportError
        ``rosbags`` is not installed (``pip install ninpos[ros]``).
    ValueError
        ``path`` is not a readable bag (naming it); ``topic`` holds another
        message type (naming the topic and its type); a message whose
        ``position`` is shorter than its ``name``, or holds a value that is
        not finite (naming the message index).  The whole bag is read and
        checked before anything is recorded: a refused bag leaves ``model``
        unchanged.
    """
    _need_rosbags("read_joint_states")

    from ninpos.urdf import Model

    if not isinstance(model, Model):
        raise TypeError(f"model must be a ninpos.Model, got {type(model).__name__}")
    if not isinstance(topic, str):
        raise TypeError(f"topic must be a str, got {type(topic).__name__}")
    name = os.fspath(path)
    read: list[tuple[float, list[str], Any]] = []

    def keep(reader: Any, conn: Any, raw: bytes) -> None:
        msg: Any = reader.deserialize(raw, conn.msgtype)
        read.append((msg_stamp(msg.header.stamp), list(msg.name),
                     np.asarray(msg.position, dtype=np.float64)))

    _read_bag(name, {topic}, JOINT_STATE_MSGTYPES, "sensor_msgs/msg/JointState", keep)
    # JointState positions are one number a joint: free, planar and ball
    # joints (several values in q) are not read from it.
    wanted = {j for j in model.joint_names
              if model.q_slice(j).stop - model.q_slice(j).start == 1}
    skipped: set[str] = set()
    plan: list[tuple[float, dict[str, float]]] = []
    for k, (stamp, names, position) in enumerate(read):
        if position.shape[0] < len(names):
            raise ValueError(f"{name!r}: message {k} on {topic!r}: position has "
                             f"{position.shape[0]} values for {len(names)} names")
        values = {}
        for joint, v in zip(names, position.tolist(), strict=False):
            if joint not in wanted:
                skipped.add(joint)
                continue
            if not math.isfinite(v):
                raise ValueError(f"{name!r}: message {k} on {topic!r}: joint {joint!r} "
                                 f"has a position that is not finite ({v})")
            values[joint] = v
        plan.append((stamp, values))
    for link in model._links_moved_by(wanted):      # keep the whole bag
        model[link].cache_time = math.inf
    samples = 0
    for stamp, values in plan:
        if values:
            model.set_joints(values, stamp=stamp)
            samples += len(model._links_moved_by(values))
    return JointStatesRead(len(read), samples, len(skipped), tuple(sorted(skipped)))
