"""Joint states from bags: ``ninpos.io.read_joint_states`` (docs/guide/time.md).

Bags are written with rosbags' own writers.  Each message's values are
checked against ``set_q`` on a fresh model, and poses between stamps against
SciPy's ``Slerp`` of each link's local transform.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import ninpos
from ninpos import load_urdf
from ninpos.errors import ExtrapolationError
from ninpos.io import read_joint_states, read_tf_bag, ros_stamp

pytest.importorskip("rosbags", reason="needs rosbags (pip install 'ninpos[test-peers]')")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ARM = ninpos.__file__.replace("__init__.py", "data/arm.urdf")
T0 = 1_700_000_000


def write(path, joint_msgs, *, ros1, tf_msgs=(), topic="/joint_states"):
    """``joint_msgs``: [(sec, ns, names, positions)]; ``tf_msgs``: [(sec, ns,
    parent, child, xyz)] on /tf."""
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    t = ts.types
    writer = Writer1(path) if ros1 else Writer2(path, version=9)

    def header(sec, ns, frame=""):
        kw = dict(stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=frame)
        if ros1:
            kw["seq"] = 0
        return t["std_msgs/msg/Header"](**kw)

    def ser(msg, mt):
        return ts.serialize_ros1(msg, mt) if ros1 else ts.serialize_cdr(msg, mt)

    with writer:
        mt = "sensor_msgs/msg/JointState"
        conn = writer.add_connection(topic, mt, typestore=ts)
        for sec, ns, names, pos in joint_msgs:
            msg = t[mt](header=header(sec, ns), name=list(names),
                        position=np.asarray(pos, dtype=np.float64),
                        velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(conn, sec * 10**9 + ns, ser(msg, mt))
        if tf_msgs:
            mt2 = "tf2_msgs/msg/TFMessage"
            if ros1:
                from rosbags.typesys import get_types_from_msg
                ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                               mt2))
            conn2 = writer.add_connection("/tf", mt2, typestore=ts)
            for sec, ns, parent, child, xyz in tf_msgs:
                tr = t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
                msg = t[mt2](transforms=[t["geometry_msgs/msg/TransformStamped"](
                    header=header(sec, ns, parent), child_frame_id=child, transform=tr)])
                writer.write(conn2, sec * 10**9 + ns, ser(msg, mt2))
    return path


@pytest.fixture(params=[True, False], ids=["ros1", "ros2"])
def ros1(request):
    return request.param


def bag(tmp_path, ros1):
    return tmp_path / ("js.bag" if ros1 else "js_bag")


def test_each_message_as_set_q_and_slerp_between(tmp_path, ros1):
    arm = load_urdf(ARM)
    rng = np.random.default_rng(0)
    names = list(arm.joint_names)
    msgs = [(T0 + k, 250_000_000 * (k % 4), names, rng.uniform(-1, 1, arm.nq))
            for k in range(8)]
    path = write(bag(tmp_path, ros1), msgs, ros1=ros1)
    got = read_joint_states(path, arm)
    assert (got.messages, got.skipped) == (8, 0)
    assert got.samples == 8 * len(arm._links_moved_by(names))
    for sec, ns, _, q in msgs:
        fresh = load_urdf(ARM)
        fresh.set_q(q)
        np.testing.assert_allclose(arm.poses(stamp=ros_stamp(sec, ns)), fresh.poses(),
                                   atol=1e-12)
    np.testing.assert_array_equal(arm.q, msgs[-1][3])
    # between two stamps: each moving link's local transform is SciPy's slerp
    t1, t2 = ros_stamp(*msgs[2][:2]), ros_stamp(*msgs[3][:2])
    mid = 0.3 * t1 + 0.7 * t2
    for link in arm._links_moved_by(names):
        stamps, tfs = arm[link].history()
        k = int(np.searchsorted(stamps, t1))
        slerp = Slerp([t1, t2], Rotation.from_matrix(tfs[k:k + 2, :3, :3]))
        m = arm[link].tf_at(mid)
        np.testing.assert_allclose(m[:3, :3], slerp([mid]).as_matrix()[0], atol=1e-12)
        s = (mid - t1) / (t2 - t1)
        np.testing.assert_allclose(m[:3, 3], (1 - s) * tfs[k, :3, 3] + s * tfs[k + 1, :3, 3],
                                   atol=1e-12)
    assert all(arm[x].cache_time == math.inf for x in arm._links_moved_by(names))


def test_partial_messages_and_skipped_names(tmp_path, ros1):
    arm = load_urdf(ARM)
    msgs = [(T0, 0, ["pan", "shoulder", "nope", "grip_mirror"], [0.1, 0.2, 9.0, 1.0]),
            (T0 + 1, 0, ["pan"], [0.5]),
            (T0 + 2, 0, ["tool_mount", "pan", "shoulder"], [1.0, 0.7, 0.3])]
    path = write(bag(tmp_path, ros1), msgs, ros1=ros1)
    got = read_joint_states(path, arm)
    assert got.messages == 3
    assert got.skipped == 3 and got.skipped_names == ("grip_mirror", "nope", "tool_mount")
    pan = arm._links_moved_by(["pan"])[0]
    shoulder = arm._links_moved_by(["shoulder"])[0]
    assert list(arm[pan].history()[0]) == [T0, T0 + 1, T0 + 2]
    assert list(arm[shoulder].history()[0]) == [T0, T0 + 2]       # not in message 1
    assert got.samples == 2 + 1 + 2          # pan and shoulder move one link each
    assert arm.can_lookup(arm.root, pan, stamp=T0 + 1.5)


def test_a_free_joint_named_in_a_message_is_skipped(tmp_path, ros1):
    """A JointState position is one number a joint: the free joint of a
    floating base (7 values in q) is not read from it."""
    arm = load_urdf(ARM, floating_base=True)
    msgs = [(T0, 0, ["root_joint", "pan"], [0.5, 0.25])]
    got = read_joint_states(write(bag(tmp_path, ros1), msgs, ros1=ros1), arm)
    assert got.skipped_names == ("root_joint",) and got.samples == 1
    np.testing.assert_array_equal(arm.q[:7], [0, 0, 0, 0, 0, 0, 1])
    assert arm.q[arm.q_slice("pan")][0] == 0.25


def test_short_position_is_refused_and_nothing_recorded(tmp_path, ros1):
    arm = load_urdf(ARM)
    msgs = [(T0, 0, ["pan"], [0.1]), (T0 + 1, 0, ["pan", "shoulder"], [0.2])]
    path = write(bag(tmp_path, ros1), msgs, ros1=ros1)
    before = arm.poses()
    with pytest.raises(ValueError, match="message 1"):
        read_joint_states(path, arm)
    np.testing.assert_array_equal(arm.poses(), before)
    assert all(arm[x].history()[0].size == 0 for x in arm.names)


def test_other_type_on_the_topic_and_not_a_bag(tmp_path):
    arm = load_urdf(ARM)
    path = write(tmp_path / "x.bag", [(T0, 0, ["pan"], [0.1])], ros1=True,
                 tf_msgs=[(T0, 0, "odom", "base", (0.0, 0.0, 0.0))])
    with pytest.raises(ValueError, match="/tf.*TFMessage"):
        read_joint_states(path, arm, topic="/tf")
    with pytest.raises(ValueError, match="not a readable ROS bag"):
        read_joint_states(tmp_path / "missing.bag", arm)
    with pytest.raises(TypeError):
        read_joint_states(path, ninpos.Frames())


def test_robot_from_joint_states_and_world_from_tf(tmp_path, ros1):
    arm = load_urdf(ARM)
    tf = [(T0 + k, 0, "odom", arm.root, (float(k), 0.0, 0.0)) for k in range(3)]
    js = [(T0 + k, 0, ["pan"], [0.1 * k]) for k in range(3)]
    path = write(bag(tmp_path, ros1), js, ros1=ros1, tf_msgs=tf)
    read_tf_bag(path, frames=arm)
    read_joint_states(path, arm)
    pan = arm._links_moved_by(["pan"])[0]
    got = arm.lookup("odom", pan, stamp=T0 + 1.5).tf
    fresh = load_urdf(ARM)
    fresh.set_joint("pan", 0.15)
    want = fresh.poses()[fresh.names.index(pan)].copy()
    want[0, 3] += 1.5
    np.testing.assert_allclose(got, want, atol=1e-9)
    with pytest.raises(ExtrapolationError):
        arm.lookup("odom", pan, stamp=T0 + 3.5)
