"""Benchmark of reading ROS bags and of time series: ``python -m benchmarks.bags``.

Every row is timed through ``benchmarks.common.measure`` (the cases of a
row take turns), on bags written once with rosbags' own writers in a
temporary folder, seeded.

* Reading: a bag of ``N`` ``tf2_msgs/msg/TFMessage`` messages on ``/tf``
  (two transforms each: a three-frame chain moving), ROS 1 and ROS 2
  (sqlite3), in transforms per second: ``ninpos.io.read_tf_bag(path)``
  (rosbags reads the container, ninpos decodes in C and records in bulk),
  against rosbags' read + deserialise and rosbags' raw read alone (no
  deserialise: what read_tf_bag cannot go below, since it calls it).
* Offline survey: a bag of ``M`` ``/tf`` messages (three moving frames at
  100, 50 and 100 Hz, one transform a message) and ``/tf_static`` (two
  sensors), and ``L`` look-ups ``odom <- cam`` at sensor stamps, end to end
  (read + look-ups): ninpos (``read_tf_bag`` + ``Frames.lookup_series``),
  the pipeline written by hand (rosbags deserialise, NumPy arrays, SciPy
  ``Slerp`` and ``np.interp`` per frame, composed with ``@``), and
  pytransform3d's ``TemporalTransformManager`` (built from the
  deserialised messages; its per-stamp ``get_transform_at_time`` timed on
  a subset and scaled to ``L``, and its array call on all of them).
* ``Coordsys.set_tf_series`` of 1e5 sorted samples (ns a sample, against a
  loop of ``set_tf``), ``Frames.lookup_series`` against ``tf_series`` (1e5
  stamps, three-node path), ``Frames.set_msg`` against ``Frames.set``.

Prints Markdown tables (``--quick`` for smaller bags: a smoke run).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import ninpos
from ninpos import WCS, Coordsys, Frames, tf_series, transforms
from ninpos.io import read_tf_bag

from benchmarks.common import SEED, measure

QUICK = "--quick" in sys.argv
N = 2_000 if QUICK else 20_000          # messages of the reading bags
M = 20_000 if QUICK else 200_000        # /tf messages of the survey bag
L = 10_000 if QUICK else 100_000        # look-ups of the survey
PT3D_SAMPLE = 100                       # pytransform3d per-stamp look-ups timed
MT = "tf2_msgs/msg/TFMessage"


def _typestore(ros1):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", MT))
    return ts


def _tf(T, parent, child, sec, ns, t, q, ros1):
    hdr = dict(stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=parent)
    if ros1:
        hdr["seq"] = 0
    return T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](**hdr), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](*t),
            rotation=T["geometry_msgs/msg/Quaternion"](*q)))


def _writer(path, ros1):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    return Writer1(path) if ros1 else Writer2(path, version=9)


def _serialise(ts, msg, ros1):
    return ts.serialize_ros1(msg, MT) if ros1 else ts.serialize_cdr(msg, MT)


def write_bag(path, n, ros1):
    """n messages of two transforms each (world -> base -> cam, moving)."""
    ts = _typestore(ros1)
    T = ts.types
    rng = np.random.default_rng(SEED)
    q = rng.normal(size=(n, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    t = rng.normal(size=(n, 2, 3))
    with _writer(path, ros1) as writer:
        conn = writer.add_connection("/tf", MT, typestore=ts)
        for k in range(n):
            sec, ns = 1_700_000_000 + k // 100, (k % 100) * 10_000_000
            tfs = [_tf(T, parent, child, sec, ns, t[k, j], q[k, j], ros1)
                   for j, (parent, child) in enumerate([("world", "base"), ("base", "cam")])]
            writer.write(conn, sec * 1_000_000_000 + ns, _serialise(ts, T[MT](transforms=tfs),
                                                                    ros1))
    return path


def _reader(path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    return AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def rosbags_deserialise(path, topics=("/tf",)):
    """Read and deserialise every message on ``topics`` with rosbags alone:
    [(topic, message)]."""
    out = []
    with _reader(path) as r:
        conns = [c for c in r.connections if c.topic in topics]
        for conn, _, raw in r.messages(connections=conns):
            out.append((conn.topic, r.deserialize(raw, conn.msgtype)))
    return out


def rosbags_raw(path):
    """rosbags' read alone: the raw bytes of every /tf message."""
    with _reader(path) as r:
        conns = [c for c in r.connections if c.topic == "/tf"]
        return [raw for _, _, raw in r.messages(connections=conns)]


def bench_read(rows, tmp):
    for ros1 in (True, False):
        label = "ROS 1" if ros1 else "ROS 2 (sqlite3)"
        path = write_bag(Path(tmp) / ("tf.bag" if ros1 else "tf2"), N, ros1)
        n_tf = 2 * N
        assert len(read_tf_bag(path)["cam"].history()[0]) == N   # every sample is there
        t = measure({"ninpos": lambda p=path: read_tf_bag(p),
                     "deser": lambda p=path: rosbags_deserialise(p),
                     "raw": lambda p=path: rosbags_raw(p)}, number=1, repeat=3, warmup=1)
        rows.append((f"read, {label}, {n_tf} transforms", "ninpos read_tf_bag",
                     f"{n_tf / t['ninpos']:,.0f} tf/s", "1.00"))
        rows.append(("", "rosbags read + deserialise", f"{n_tf / t['deser']:,.0f} tf/s",
                     f"{t['deser'] / t['ninpos']:.2f}"))
        rows.append(("", "rosbags raw read (no deserialise)", f"{n_tf / t['raw']:,.0f} tf/s",
                     f"{t['raw'] / t['ninpos']:.2f}"))


# -- the offline survey --------------------------------------------------------------

#: moving frames: (child, parent, rate in Hz); statics: (child, parent, tf)
MOVING = [("base", "odom", 100), ("arm", "base", 50), ("hand", "arm", 100)]
STATICS = [("cam", "hand", transforms.from_rotvec([0.0, 0.3, 0.0], [0.05, 0.0, 0.1])),
           ("laser", "base", transforms.translation([0.2, 0.0, 0.3]))]


def write_survey(path, m):
    """m /tf messages of one transform each, the moving frames interleaved
    in time; the statics once on /tf_static.  Returns (t0, t1) in seconds."""
    ts = _typestore(False)
    T = ts.types
    rng = np.random.default_rng(SEED + 1)
    events = []
    per_s = sum(r for _, _, r in MOVING)
    dur = m / per_s
    for child, parent, rate in MOVING:
        k = np.arange(int(round(dur * rate)))
        events += [(int(x) * 1_000_000_000 // rate, child, parent) for x in k]
    events.sort()
    events = events[:m]
    t0 = 1_700_000_000
    with _writer(path, False) as w:
        st = w.add_connection("/tf_static", MT, typestore=ts)
        tfs = []
        for child, parent, mat in STATICS:
            q = transforms.as_quaternion(mat)
            tfs.append(_tf(T, parent, child, t0, 0, mat[:3, 3], q, False))
        w.write(st, t0 * 1_000_000_000, _serialise(ts, T[MT](transforms=tfs), False))
        conn = w.add_connection("/tf", MT, typestore=ts)
        phase = rng.uniform(0, 2 * np.pi, size=3)
        for ns, child, parent in events:
            s = ns / 1e9
            j = [c for c, _, _ in MOVING].index(child)
            rv = 0.5 * np.array([np.sin(0.3 * s + phase[j]), np.cos(0.2 * s), 0.4])
            q = transforms.as_quaternion(transforms.from_rotvec(rv))
            tr = [np.sin(0.1 * s + j), np.cos(0.1 * s), 0.1 * j]
            sec, nsec = t0 + ns // 1_000_000_000, ns % 1_000_000_000
            w.write(conn, sec * 1_000_000_000 + nsec, _serialise(
                ts, T[MT](transforms=[_tf(T, parent, child, sec, nsec, tr, q, False)]), False))
    return t0 + 1.0, t0 + events[-1][0] / 1e9 - 1.0


def survey_ninpos(path, stamps):
    return read_tf_bag(path).lookup_series("odom", "cam", stamps)


def _hand_read(path):
    """rosbags deserialise, then per frame NumPy arrays (what a user writes)."""
    moving, static = {}, {}
    for topic, msg in rosbags_deserialise(path, ("/tf", "/tf_static")):
        for tf in msg.transforms:
            tr, r = tf.transform.translation, tf.transform.rotation
            s = tf.header.stamp
            row = (s.sec + s.nanosec * 1e-9, r.x, r.y, r.z, r.w, tr.x, tr.y, tr.z)
            if topic.endswith("_static"):
                static[tf.child_frame_id] = (tf.header.frame_id, row)
            else:
                moving.setdefault(tf.child_frame_id, (tf.header.frame_id, []))[1].append(row)
    return moving, static


def survey_by_hand(path, stamps):
    """The hand-written pipeline: SciPy Slerp and np.interp per frame, the
    chain composed with @."""
    from scipy.spatial.transform import Rotation, Slerp

    moving, static = _hand_read(path)
    parent_of = {c: p for c, (p, _) in moving.items()} | {c: p for c, (p, _) in static.items()}
    out = np.broadcast_to(np.eye(4), (len(stamps), 4, 4)).copy()
    frame = "cam"
    while frame != "odom":
        m = np.eye(4)
        if frame in static:
            row = static[frame][1]
            m[:3, :3] = Rotation.from_quat(row[1:5]).as_matrix()
            m[:3, 3] = row[5:8]
            out = m @ out
        else:
            a = np.array(moving[frame][1])
            a = a[np.argsort(a[:, 0], kind="stable")]
            mm = np.empty((len(stamps), 4, 4))
            mm[:, 3] = [0.0, 0.0, 0.0, 1.0]
            mm[:, :3, :3] = Slerp(a[:, 0], Rotation.from_quat(a[:, 1:5]))(stamps).as_matrix()
            for i in range(3):
                mm[:, i, 3] = np.interp(stamps, a[:, 0], a[:, 5 + i])
            out = mm @ out
        frame = parent_of[frame]
    return out


def pt3d_manager(path):
    from pytransform3d.transform_manager import (
        NumpyTimeseriesTransform,
        StaticTransform,
        TemporalTransformManager,
    )

    moving, static = _hand_read(path)
    tm = TemporalTransformManager(check=False)
    for child, (parent, rows) in moving.items():
        a = np.array(rows)
        a = a[np.argsort(a[:, 0], kind="stable")]
        # pq = (x, y, z, qw, qx, qy, qz)
        pq = np.column_stack([a[:, 5:8], a[:, 4], a[:, 1:4]])
        tm.add_transform(child, parent, NumpyTimeseriesTransform(a[:, 0], pq))
    for child, (parent, row) in static.items():
        m = np.eye(4)
        m[:3, :3] = transforms.rotation_part(transforms.from_quaternion(row[1:5]))
        m[:3, 3] = row[5:8]
        tm.add_transform(child, parent, StaticTransform(m))
    return tm


def bench_survey(rows, tmp):
    path = Path(tmp) / "survey"
    t0, t1 = write_survey(path, M)
    rng = np.random.default_rng(SEED + 2)
    stamps = np.sort(rng.uniform(t0, t1, size=L))
    mine = survey_ninpos(path, stamps)
    hand = survey_by_hand(path, stamps)
    # the hand pipeline converts stamps as sec + nanosec * 1e-9 (one float
    # step, 0.24 us, off ros_stamp at epoch times): agreement to 1e-6
    np.testing.assert_allclose(mine, hand, atol=1e-6)
    sub = stamps[:: L // PT3D_SAMPLE][:PT3D_SAMPLE]
    t = measure({"ninpos": lambda: survey_ninpos(path, stamps),
                 "hand": lambda: survey_by_hand(path, stamps)}, number=1, repeat=3, warmup=0)
    try:
        import pytransform3d  # noqa: F401
    except ImportError:
        pt = None
    else:
        tm = pt3d_manager(path)
        got = np.stack([tm.get_transform_at_time("cam", "odom", s) for s in sub])
        # ScLERP interpolation: the rotations agree with slerp, translations differ
        np.testing.assert_allclose(got[:, :3, :3], mine[:: L // PT3D_SAMPLE][:PT3D_SAMPLE,
                                                                          :3, :3], atol=1e-6)
        pt = measure({"build": lambda: pt3d_manager(path),
                      "one": lambda: [tm.get_transform_at_time("cam", "odom", s) for s in sub],
                      "array": lambda: tm.get_transform_at_time("cam", "odom", stamps)},
                     number=1, repeat=3, warmup=0)
    label = f"offline survey: {M} /tf messages, {L} look-ups, end to end"
    rows.append((label, "ninpos read_tf_bag + lookup_series", f"{t['ninpos'] * 1e3:.0f} ms",
                 "1.00"))
    rows.append(("", "by hand: rosbags + NumPy + SciPy Slerp, @",
                 f"{t['hand'] * 1e3:.0f} ms", f"{t['hand'] / t['ninpos']:.1f}"))
    if pt is not None:
        per = pt["build"] + pt["one"] * L / len(sub)
        rows.append(("", f"pytransform3d TemporalTransformManager (per stamp, {len(sub)} "
                     f"timed, scaled)", f"{per * 1e3:,.0f} ms", f"{per / t['ninpos']:.0f}"))
        arr = pt["build"] + pt["array"]
        rows.append(("", "pytransform3d, all stamps in one array call",
                     f"{arr * 1e3:,.0f} ms", f"{arr / t['ninpos']:.1f}"))


# -- series ---------------------------------------------------------------------------

def bench_series(rows):
    rng = np.random.default_rng(SEED + 3)
    n = 100_000
    st = np.arange(n) * 0.01
    tfs = transforms.from_rotvec(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))

    def series():
        c = Coordsys(WCS, np.eye(4))
        c.cache_time = float("inf")
        c.set_tf_series(st, tfs)

    loop_n = 10_000
    cs = Coordsys(WCS, np.eye(4))
    cs.cache_time = float("inf")
    few = list(zip(tfs[:loop_n], st[:loop_n], strict=True))

    def loop():
        cs.clear_history()
        for m, s in few:
            cs.set_tf(m, stamp=s)
    t = measure({"series": series, "loop": loop}, number=1, repeat=5)
    rows.append((f"set_tf_series, {n} sorted samples, new frame", "ninpos",
                 f"{t['series'] / n * 1e9:.1f} ns/sample", "1.00"))
    rows.append(("", "loop of set_tf", f"{t['loop'] / loop_n * 1e9:.1f} ns/sample",
                 f"{t['loop'] / loop_n / (t['series'] / n):.1f}"))

    fr = Frames(cache_time=float("inf"))
    for child, parent in [("base", "world"), ("arm", "base"), ("cam", "arm")]:
        k = 20_000
        s = np.sort(rng.uniform(0.0, 100.0, size=k))
        s[0], s[-1] = 0.0, 100.0
        fr.set_series(child, parent, s,
                      transforms.from_rotvec(rng.normal(size=(k, 3)), rng.normal(size=(k, 3))))
    q = np.sort(rng.uniform(0.0, 100.0, size=n))
    out = np.empty((n, 4, 4))
    t = measure({"lookup": lambda: fr.lookup_series("world", "cam", q, out=out),
                 "tf_series": lambda: tf_series(fr["cam"], fr["world"], q, out=out)},
                repeat=7)
    rows.append((f"lookup_series, {n} sorted stamps, 3-node path", "ninpos",
                 f"{t['lookup'] / n * 1e9:.1f} ns/stamp", "1.00"))
    rows.append(("", "tf_series", f"{t['tf_series'] / n * 1e9:.1f} ns/stamp",
                 f"{t['tf_series'] / t['lookup']:.2f}"))

    f2 = Frames(cache_time=float("inf"))
    m = np.eye(4)
    f2.set("a", "world", m, stamp=0.0)
    msg = {"header": {"stamp": {"sec": 1, "nanosec": 5}, "frame_id": "world"},
           "child_frame_id": "a",
           "transform": {"translation": {"x": 1.0, "y": 2.0, "z": 3.0},
                         "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}
    t = measure({"set": lambda: f2.set("a", "world", m, stamp=1.0),
                 "set_msg": lambda: f2.set_msg(msg)})
    rows.append(("Frames.set_msg (dict message) vs Frames.set", "set_msg",
                 f"{t['set_msg'] * 1e9:.0f} ns", "1.00"))
    rows.append(("", "set", f"{t['set'] * 1e9:.0f} ns", f"{t['set'] / t['set_msg']:.2f}"))


def main():
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        bench_read(rows, tmp)
        bench_survey(rows, tmp)
    bench_series(rows)

    from importlib.metadata import version
    print(f"ninpos {ninpos.__version__}, rosbags {version('rosbags')}, NumPy "
          f"{np.__version__}, Python {sys.version.split()[0]}")
    print("| case | implementation | figure | time of it / time of ninpos |")
    print("|---|---|---|---|")
    for op, impl, fig, r in rows:
        print(f"| {op} | {impl} | {fig} | {r} |")


if __name__ == "__main__":
    main()
