"""Benchmark of reading ROS bags: ``python -m benchmarks.bags``.

A bag of ``N`` ``tf2_msgs/msg/TFMessage`` messages on ``/tf`` (two
transforms each: a three-frame chain moving) is written once with rosbags'
own writers, ROS 1 and ROS 2 (sqlite3), in a temporary folder.  Measured in
the same run, in transforms per second:

* ``ninpos.io.read_tf_bag(path)``: read, deserialise and record every
  transform as a stamped sample in a new ``Frames``;
* its floor, rosbags alone: ``AnyReader`` reading and deserialising the same
  messages (what read_tf_bag cannot go below, since it calls it);
* the rest: ``Frames.set_msg`` on the already deserialised transforms.

Prints a Markdown table (median of repeats; ``--quick`` for a smaller bag).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import ninpos
from ninpos import Frames
from ninpos.io import read_tf_bag

from benchmarks.common import measure

QUICK = "--quick" in sys.argv
N = 2_000 if QUICK else 20_000


def _typestore(ros1):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                       "tf2_msgs/msg/TFMessage"))
    return ts


def write_bag(path, n, ros1):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    ts = _typestore(ros1)
    T = ts.types
    mt = "tf2_msgs/msg/TFMessage"
    rng = np.random.default_rng(5)
    q = rng.normal(size=(n, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    t = rng.normal(size=(n, 2, 3))
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    with writer:
        conn = writer.add_connection("/tf", mt, typestore=ts)
        for k in range(n):
            sec, ns = 1_700_000_000 + k // 100, (k % 100) * 10_000_000
            tfs = []
            for j, (parent, child) in enumerate([("world", "base"), ("base", "cam")]):
                hdr = dict(stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns),
                           frame_id=parent)
                if ros1:
                    hdr["seq"] = k
                tfs.append(T["geometry_msgs/msg/TransformStamped"](
                    header=T["std_msgs/msg/Header"](**hdr), child_frame_id=child,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](*t[k, j]),
                        rotation=T["geometry_msgs/msg/Quaternion"](*q[k, j]))))
            msg = T[mt](transforms=tfs)
            data = ts.serialize_ros1(msg, mt) if ros1 else ts.serialize_cdr(msg, mt)
            writer.write(conn, sec * 1_000_000_000 + ns, data)
    return path


def rosbags_floor(path):
    """Read and deserialise every /tf message with rosbags alone; the messages."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == "/tf"]
        for conn, _, raw in r.messages(connections=conns):
            out.append(r.deserialize(raw, conn.msgtype))
    return out


def _median(fn, repeat):
    """Seconds of one call: the median of ``repeat`` calls (the suite's timer)."""
    return measure({"fn": fn}, number=1, repeat=repeat, warmup=0, stat="median")["fn"]


def main():
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for ros1 in (True, False):
            label = "ROS 1" if ros1 else "ROS 2 (sqlite3)"
            path = write_bag(Path(tmp) / ("tf.bag" if ros1 else "tf2"), N, ros1)
            n_tf = 2 * N
            fr = read_tf_bag(path)                    # the check: every sample is there
            assert len(fr["cam"].history()[0]) == N
            t_read = _median(lambda p=path: read_tf_bag(p), 3)
            t_floor = _median(lambda p=path: rosbags_floor(p), 3)
            msgs = rosbags_floor(path)

            def set_all(msgs=msgs):
                f = Frames(cache_time=float("inf"))
                for m in msgs:
                    for tf in m.transforms:
                        f.set_msg(tf)
            t_set = _median(set_all, 3)
            rows.append((f"{label}, {n_tf} transforms", "ninpos read_tf_bag", n_tf / t_read,
                         1.0))
            rows.append(("", "rosbags AnyReader + deserialize (floor)", n_tf / t_floor,
                         t_read / t_floor))
            rows.append(("", "Frames.set_msg alone (the rest)", n_tf / t_set,
                         t_read / t_set))

    from importlib.metadata import version
    print(f"ninpos {ninpos.__version__}, rosbags {version('rosbags')}, NumPy "
          f"{np.__version__}, Python {sys.version.split()[0]}")
    print("| bag | implementation | transforms per second | rate of ninpos / rate |")
    print("|---|---|---|---|")
    for op, impl, rate, r in rows:
        print(f"| {op} | {impl} | {rate:,.0f} | {1 / r:.2f} |")


if __name__ == "__main__":
    main()
