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
    ``topics`` is read, in bag order; each of its transforms is
    ``frames.set_msg(transform, static=...)``: ``set(child, parent, tf,
    stamp=ros_stamp(header stamp))``, with a leading ``/`` stripped from the
    frame ids.  A topic whose name ends in ``_static`` holds static
    transforms, set without a stamp.

    Parameters
    ----------
    path : str or os.PathLike
        A ROS 1 ``.bag`` file or a ROS 2 bag directory.
    topics : iterable of str, optional
        Topics to read (default ``("/tf", "/tf_static")``).
    frames : Frames, optional
        Registry to add to; by default a new ``Frames(cache_time=inf)``, so
        that a bag longer than 10 s is kept whole.

    Returns
    -------
    Frames

    Raises
    ------
    ImportError
        ``rosbags`` is not installed (``pip install ninpos[ros]``).
    ValueError
        ``path`` is not a bag, or is empty, truncated or corrupt, holds no
        transform on ``topics``, holds another message type on one of them,
        or holds a transform ``set_msg`` refuses.  The message names the
        path.  The whole bag is read before any frame is set, so a bag that
        cannot be read leaves ``frames`` unchanged (a transform refused by
        ``set_msg`` is reported after the ones before it were set).
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:        # pragma: no cover - rosbags is in the test extra
        raise ImportError("ninpos.io.read_tf_bag needs the rosbags package: "
                          "pip install 'ninpos[ros]'") from e
    from pathlib import Path

    if isinstance(topics, str):
        raise TypeError("topics must be an iterable of topic names, not a str")
    wanted = set(topics)
    if frames is not None and not isinstance(frames, Frames):
        raise TypeError(f"frames must be a ninpos.Frames, got {type(frames).__name__}")
    name = os.fspath(path)
    if not os.path.exists(name):
        raise ValueError(f"{name!r} is not a readable ROS bag (no such file or directory)")
    read: list[tuple[str, Any, bool]] = []
    try:
        with AnyReader([Path(name)],
                       default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic in wanted]
            for c in conns:
                if c.msgtype not in TF_MSGTYPES:
                    raise ValueError(f"{name!r}: topic {c.topic!r} holds {c.msgtype}, "
                                     f"not tf2_msgs/msg/TFMessage")
            # (an empty connection list would mean every connection to rosbags)
            for conn, _, raw in reader.messages(connections=conns) if conns else ():
                msg = reader.deserialize(raw, conn.msgtype)
                read.append((conn.topic, msg, conn.topic.endswith("_static")))
    except ValueError as e:
        if str(e).startswith(repr(name)):
            raise
        raise _open_error(name, e) from e
    except Exception as e:          # rosbags' readers, sqlite3, struct, zstd ...
        raise _open_error(name, e) from e
    if not any(len(msg.transforms) for _, msg, _ in read):
        raise ValueError(f"{name!r} holds no transform on the topics {sorted(wanted)}")
    fr = Frames(cache_time=float("inf")) if frames is None else frames
    for k, (topic, msg, static) in enumerate(read):
        for tf in msg.transforms:
            try:
                fr.set_msg(tf, static=static)
            except ValueError as e:
                raise ValueError(f"{name!r}: message {k} on {topic!r}: {e}") from None
    return fr
