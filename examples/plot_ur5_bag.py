"""
A recorded UR5: joint states and tf from one bag
================================================

Write a ROS 2 bag as a robot would record it: ``/joint_states`` of a UR5
(from example-robot-data) at 50 Hz, and ``/tf`` moving its base through
``odom`` at 20 Hz.  Read both into one :class:`ninpos.Model` with
:func:`ninpos.io.read_tf_bag` and :func:`ninpos.io.read_joint_states`
(robot_state_publisher and tf2, offline), look the tool up at the stamps of
a 30 Hz camera with one :meth:`~ninpos.Frames.lookup_series` call, and plot
its path.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from ninpos import load_urdf, transforms
from ninpos.io import read_joint_states, read_tf_bag, ros_stamp
from ninpos.urdf import example_robots

store = get_typestore(Stores.ROS2_HUMBLE)
T = store.types
T0 = 1_700_000_000
ur5 = load_urdf(example_robots() / "ur_description" / "urdf" / "ur5_robot.urdf")


def header(ns, frame=""):
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=T0 + ns // 10**9, nanosec=ns % 10**9),
        frame_id=frame)


def base_in_odom(t):
    """The base drives 0.2 m/s along x."""
    return transforms.translation([0.2 * t, 0.0, 0.0])


def arm_q(t):
    """Each joint swings at its own rate."""
    return 0.8 * np.sin(np.arange(1, ur5.nq + 1) * 0.4 * t)


# %%
# Write 5 s of data.
tmp = tempfile.TemporaryDirectory()
bag = Path(tmp.name) / "ur5"
js, tf = "sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage"
with Writer(bag, version=9) as writer:
    js_topic = writer.add_connection("/joint_states", js, typestore=store)
    tf_topic = writer.add_connection("/tf", tf, typestore=store)
    for ns in range(0, 5 * 10**9 + 1, 20_000_000):            # 50 Hz
        msg = T[js](header=header(ns), name=list(ur5.joint_names), position=arm_q(ns / 1e9),
                    velocity=np.zeros(0), effort=np.zeros(0))
        writer.write(js_topic, T0 * 10**9 + ns, store.serialize_cdr(msg, js))
    for ns in range(0, 5 * 10**9 + 1, 50_000_000):            # 20 Hz
        x = base_in_odom(ns / 1e9)[0, 3]
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=0.0, z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        msg = T[tf](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=header(ns, "odom"), child_frame_id=ur5.root, transform=tr)])
        writer.write(tf_topic, T0 * 10**9 + ns, store.serialize_cdr(msg, tf))

# %%
# Read: the world from ``/tf``, the arm from ``/joint_states``.
read_tf_bag(bag, frames=ur5)
summary = read_joint_states(bag, ur5)
print(summary)
print(ur5.names[:3], "...")

# %%
# The tool at each camera stamp (30 Hz, inside the recording), in one call,
# checked against a fresh model set to the recorded function at one stamp.
cam = ros_stamp(T0, 0) + np.arange(0.02, 4.98, 1 / 30)
tool = ur5.lookup_series("odom", "tool0", cam)
t = cam[40] - T0
fresh = load_urdf(example_robots() / "ur_description" / "urdf" / "ur5_robot.urdf")
fresh.set_q(arm_q(t))
want = base_in_odom(t) @ fresh.lookup(fresh.root, "tool0").tf
print("largest difference at one camera stamp (interpolation between 50 Hz samples):",
      float(np.abs(tool[40] - want).max()))

# %%
# The tool's path in ``odom``.
fig = plt.figure(figsize=(6, 4))
ax = fig.add_subplot(projection="3d")
ax.plot(tool[:, 0, 3], tool[:, 1, 3], tool[:, 2, 3], lw=1.5)
ax.scatter(*tool[0, :3, 3], color="green", label="start")
ax.scatter(*tool[-1, :3, 3], color="red", label="end")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_zlabel("z (m)")
ax.set_title("UR5 tool0 in odom, at 30 Hz camera stamps")
ax.legend()
plt.show()
