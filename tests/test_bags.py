"""ROS bags and stamps (docs/design.md, "Named frames and robot models").

Bags are written here with rosbags' own writers (``rosbags.rosbag1.Writer``,
``rosbags.rosbag2.Writer``) and typestores, ROS 1 and ROS 2, then read back
with ``ninpos.io.read_tf_bag``; lookups at the written stamps are compared
with the matrices the messages were built from (SciPy rotations), and
between stamps with SciPy's ``Slerp``.  Bags that are not bags must raise
``ValueError`` naming the path.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ninpos import Frames
from ninpos.io import read_tf_bag, ros_stamp

rosbags = pytest.importorskip("rosbags", reason="needs rosbags (pip install 'ninpos[test-peers]')")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

T0 = 1_700_000_000          # an epoch time: stamps where float resolution matters


def typestore(ros1):
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        defs = {}
        for name in ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"):
            defs.update(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", name))
        ts.register(defs)
    return ts


def samples(rng, n=6):
    """(parent, child, sec, nanosec, 4x4) of a small tree, stamps out of order."""
    out = []
    for k in rng.permutation(n):
        ns = int(rng.integers(0, 1_000_000_000))
        for parent, child in [("world", "base"), ("base", "cam")]:
            m = np.eye(4)
            m[:3, :3] = Rotation.from_rotvec(rng.normal(size=3) * 0.5).as_matrix()
            m[:3, 3] = rng.normal(size=3)
            out.append((parent, child, T0 + int(k), ns, m))
    return out


def tf_msg(ts, parent, child, sec, ns, m, ros1):
    t = ts.types
    q = Rotation.from_matrix(m[:3, :3]).as_quat()
    hdr = dict(stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=parent)
    if ros1:
        hdr["seq"] = 0
    return t["geometry_msgs/msg/TransformStamped"](
        header=t["std_msgs/msg/Header"](**hdr), child_frame_id=child,
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=m[0, 3], y=m[1, 3], z=m[2, 3]),
            rotation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))


def write_bag(path, msgs, *, ros1, msgtype="tf2_msgs/msg/TFMessage", slash=False):
    """``msgs``: {topic: [(parent, child, sec, ns, m), ...]}, one TFMessage each."""
    ts = typestore(ros1)
    mt = "tf/msg/tfMessage" if ros1 and msgtype == "tf" else msgtype
    pre = "/" if slash else ""
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    with writer:
        for topic, items in msgs.items():
            conn = writer.add_connection(topic, mt, typestore=ts)
            for parent, child, sec, ns, m in items:
                msg = ts.types[mt](transforms=[tf_msg(ts, pre + parent, pre + child,
                                                      sec, ns, m, ros1)])
                data = ts.serialize_ros1(msg, mt) if ros1 else ts.serialize_cdr(msg, mt)
                writer.write(conn, sec * 1_000_000_000 + ns, data)
    return path


def bag_path(tmp_path, ros1):
    return tmp_path / ("tf.bag" if ros1 else "tf_bag")


@pytest.mark.parametrize("ros1, msgtype", [(True, "tf2_msgs/msg/TFMessage"), (True, "tf"),
                                            (False, "tf2_msgs/msg/TFMessage")])
@pytest.mark.parametrize("slash", [False, True])
def test_read_tf_bag_round_trip(tmp_path, ros1, msgtype, slash):
    rng = np.random.default_rng(1)
    dyn = samples(rng)
    laser = np.eye(4)
    laser[:3, 3] = [0.1, 0.2, 0.3]
    path = write_bag(bag_path(tmp_path, ros1),
                     {"/tf": dyn, "/tf_static": [("cam", "laser", T0, 0, laser)]},
                     ros1=ros1, msgtype=msgtype, slash=slash)
    fr = read_tf_bag(path)
    assert isinstance(fr, Frames) and set(fr.names) == {"world", "base", "cam", "laser"}
    assert fr.parent_of("cam") == "base" and fr.parent_of("laser") == "cam"
    assert fr["base"].cache_time == math.inf        # a bag longer than 10 s is kept whole
    assert len(fr["laser"].history()[0]) == 0        # static: no stamp
    np.testing.assert_allclose(fr["laser"].tf, laser, atol=1e-15)
    by = {}
    for parent, child, sec, ns, m in dyn:
        t = ros_stamp(sec, ns)
        by.setdefault(child, {})[t] = m
        # ros_stamp hits the sample exactly: no extrapolation, the sample itself
        np.testing.assert_allclose(fr.lookup(parent, child, stamp=t).tf, m, atol=1e-12)
    for child, s in by.items():
        np.testing.assert_array_equal(fr[child].history()[0], sorted(s))
    # between stamps: SciPy Slerp and linear translation, composed world <- cam
    ks = sorted(by["cam"])
    t = 0.5 * (ks[1] + ks[2])

    def at(child):
        st = sorted(by[child])
        m = np.eye(4)
        m[:3, :3] = Slerp(st, Rotation.from_matrix([by[child][k][:3, :3] for k in st]))(
            [t]).as_matrix()[0]
        m[:3, 3] = [np.interp(t, st, [by[child][k][i, 3] for k in st]) for i in range(3)]
        return m
    np.testing.assert_allclose(fr.lookup("world", "laser", stamp=t).tf,
                               at("base") @ at("cam") @ laser, atol=1e-9)


def test_read_tf_bag_topics_and_given_frames(tmp_path):
    rng = np.random.default_rng(2)
    path = write_bag(bag_path(tmp_path, False),
                     {"/tf": samples(rng, 2),
                      "/other_static": [("world", "map", T0, 0, np.eye(4))]},
                     ros1=False)
    fr = Frames(cache_time=100.0)
    assert read_tf_bag(path, topics=["/other_static"], frames=fr) is fr
    assert fr.names == ["world", "map"] and len(fr["map"].history()[0]) == 0
    assert fr["map"].cache_time == 100.0
    only = read_tf_bag(path, topics=("/tf",))
    assert "map" not in only and "cam" in only
    with pytest.raises(TypeError):
        read_tf_bag(path, topics="/tf")
    with pytest.raises(TypeError):
        read_tf_bag(path, frames={})


def test_read_tf_bag_refuses_other_types_and_no_transforms(tmp_path):
    ts = typestore(False)
    path = tmp_path / "str_bag"
    with Writer2(path, version=9) as w:
        c = w.add_connection("/tf", "std_msgs/msg/String", typestore=ts)
        w.write(c, 1, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x"),
                                       "std_msgs/msg/String"))
    with pytest.raises(ValueError, match="std_msgs/msg/String") as e:
        read_tf_bag(path)
    assert str(path) in str(e.value)
    with pytest.raises(ValueError, match="no transform") as e:
        read_tf_bag(path, topics=("/nothing",))
    assert str(path) in str(e.value)


def corrupt_cases(tmp_path):
    rng = np.random.default_rng(3)
    ros1 = write_bag(tmp_path / "good.bag", {"/tf": samples(rng)}, ros1=True)
    ros2 = write_bag(tmp_path / "good2", {"/tf": samples(rng)}, ros1=False)
    data = ros1.read_bytes()
    cases = {}
    cases["missing"] = tmp_path / "missing.bag"
    p = tmp_path / "empty.bag"
    p.write_bytes(b"")
    cases["empty file"] = p
    p = tmp_path / "text.bag"
    p.write_text("this is not a bag\n")
    cases["not a bag"] = p
    p = tmp_path / "trunc.bag"
    p.write_bytes(data[: len(data) // 2])
    cases["truncated ROS 1"] = p
    p = tmp_path / "garbled.bag"
    b = bytearray(data)
    for k in range(200, len(b) - 50, 97):
        b[k] ^= 0xFF
    p.write_bytes(bytes(b))
    cases["corrupt ROS 1"] = p
    p = tmp_path / "header_only.bag"
    p.write_bytes(b"#ROSBAG V2.0\n")
    cases["header only"] = p
    d = tmp_path / "emptydir"
    d.mkdir()
    cases["empty directory"] = d
    db = next(ros2.glob("*.db3"))
    raw = db.read_bytes()
    db.write_bytes(raw[: len(raw) // 3])
    cases["truncated ROS 2"] = ros2
    return cases


def test_not_bags_raise_value_error_naming_the_path(tmp_path):
    for what, path in corrupt_cases(tmp_path).items():
        fr = Frames()
        with pytest.raises(ValueError) as e:
            read_tf_bag(path, frames=fr)
        assert str(path) in str(e.value), what
        assert fr.names == ["world"], what         # nothing partial


def test_corrupt_bags_never_crash(tmp_path):
    # in a subprocess: a crash of the interpreter would show as a signal
    cases = corrupt_cases(tmp_path)
    code = ("import sys\nfrom ninpos.io import read_tf_bag\n"
            "for p in sys.argv[1:]:\n"
            "    try:\n        read_tf_bag(p)\n    except ValueError:\n        pass\n"
            "    else:\n        sys.exit('read ' + p)\n")
    r = subprocess.run([sys.executable, "-c", code, *map(str, cases.values())],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_ros_stamp_rule():
    rng = np.random.default_rng(4)
    for _ in range(1000):
        sec = int(rng.integers(0, 2_000_000_000))
        ns = int(rng.integers(0, 1_000_000_000))
        want = float(sec * 1_000_000_000 + ns) / 1e9
        assert ros_stamp(sec, ns) == want
    assert ros_stamp(np.int64(3), np.uint32(5)) == 3.000000005
    # rospy's sec + nsec / 1e9 differs for some epoch stamps: the rule is the other one
    diff = [(s, n) for s, n in [(T0, k * 7919) for k in range(2000)]
            if T0 + n / 1e9 != ros_stamp(s, n)]
    assert diff
    for bad in (1.5, "1", None, True):
        with pytest.raises(TypeError):
            ros_stamp(bad, 0)
        with pytest.raises(TypeError):
            ros_stamp(0, bad)
    for ns in (-1, 1_000_000_000):
        with pytest.raises(ValueError, match="nanosec"):
            ros_stamp(0, ns)


def test_import_ninpos_does_not_import_rosbags():
    code = ("import sys, ninpos, ninpos.io\n"
            "assert not any(m.startswith('rosbags') for m in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
