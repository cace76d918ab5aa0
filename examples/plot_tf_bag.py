"""
A ROS bag's tf tree
===================

Write a small ROS 2 bag with ``rosbags``' own writer (a robot driving a
circle in ``odom``, a static lidar mount, a turning sensor head), read its
``/tf`` and ``/tf_static`` with :func:`ninpos.io.read_tf_bag`, print the
tree, look a transform up at a stamp, and plot a frame's trajectory with
:func:`ninpos.tf_series`.  ROS is not needed: ``rosbags`` is pure Python
(``pip install "ninpos[ros]"``).
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from ninpos import show_tree, tf_series, transforms
from ninpos.io import read_tf_bag, ros_stamp

store = get_typestore(Stores.ROS2_HUMBLE)
T = store.types
T0 = 1_700_000_000                     # bag stamps are epoch seconds


def tf_message(parent, child, sec, nanosec, m):
    """A ``geometry_msgs/TransformStamped`` from a 4x4 matrix."""
    x, y, z, w = transforms.as_quaternion(m)
    return T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
            frame_id=parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=m[0, 3], y=m[1, 3], z=m[2, 3]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)))


def pose_of_base(t):
    """The robot drives a circle of radius 2 m about the odom origin, 0.5 rad/s."""
    a = 0.5 * t
    return transforms.from_euler("z", a + np.pi / 2, [2 * np.cos(a), 2 * np.sin(a), 0.0])


# %%
# Write the bag: ``/tf`` at 10 Hz for 6 s (``base_link`` in ``odom``, a
# ``head`` turning on ``base_link``), and one ``/tf_static`` message
# (``lidar`` on ``head``).
tftype = "tf2_msgs/msg/TFMessage"
tmp = tempfile.TemporaryDirectory()
bag = Path(tmp.name) / "drive"
with Writer(bag, version=9) as writer:
    tf_topic = writer.add_connection("/tf", tftype, typestore=store)
    static_topic = writer.add_connection("/tf_static", tftype, typestore=store)
    mount = tf_message("head", "lidar", T0, 0, transforms.translation([0.1, 0.0, 0.3]))
    writer.write(static_topic, T0 * 10**9,
                 store.serialize_cdr(T[tftype](transforms=[mount]), tftype))
    for k in range(61):
        sec, ns = T0 + k // 10, (k % 10) * 100_000_000
        t = k / 10
        head = transforms.from_euler("z", np.sin(2.0 * t), [0.2, 0.0, 0.4])
        msg = T[tftype](transforms=[tf_message("odom", "base_link", sec, ns, pose_of_base(t)),
                                    tf_message("base_link", "head", sec, ns, head)])
        writer.write(tf_topic, sec * 10**9 + ns, store.serialize_cdr(msg, tftype))

# %%
# Read it back: every transform becomes a sample of its child frame's
# history (static ones a fixed pose).  ``odom`` hangs under the registry's
# root ``world``, marked unconnected since no transform joins them; look-ups
# within the bag's tree never cross that edge.
fr = read_tf_bag(bag)
print(show_tree(fr))
stamps, _ = fr["base_link"].history()
print(f"base_link: {len(stamps)} samples, {stamps[-1] - stamps[0]:.1f} s")

# %%
# A look-up at a stamp between two samples (interpolated), checked against
# the motion that was written, and one at the newest common time.
t_q = ros_stamp(T0 + 2, 250_000_000)             # 2.25 s into the bag
lidar_in_odom = fr.lookup("odom", "lidar", stamp=t_q)
print("lidar in odom at 2.25 s:", np.round(lidar_in_odom.tf[:3, 3], 4))
head = transforms.from_euler("z", np.sin(2.0 * 2.25), [0.2, 0.0, 0.4])
exact = pose_of_base(2.25) @ head @ transforms.translation([0.1, 0.0, 0.3])
print("written motion at 2.25 s:", np.round(exact[:3, 3], 4),
      "(samples 0.1 s apart, interpolated between)")
print("latest:", fr.lookup("odom", "lidar", stamp="latest").stamp - T0, "s")
print("can look up 10 s in:", fr.can_lookup("odom", "lidar", stamp=T0 + 10.0))

# %%
# The lidar's trajectory in odom, 600 stamped walks in one call, with the
# robot's own path and the lidar's pose at the queried stamp.
ts = np.linspace(stamps[0], stamps[-1], 600)
lidar = tf_series(fr["lidar"], fr["odom"], ts)[:, :3, 3]
robot = tf_series(fr["base_link"], fr["odom"], ts)[:, :3, 3]

fig, ax = plt.subplots(figsize=(5.5, 5))
ax.plot(robot[:, 0], robot[:, 1], color="0.5", label="base_link")
sc = ax.scatter(lidar[:, 0], lidar[:, 1], c=ts - T0, s=3, cmap="viridis", label="lidar")
ax.scatter(*lidar_in_odom.tf[:2, 3], color="tab:red", s=50, zorder=3,
           label="lidar at 2.25 s (lookup)")
fig.colorbar(sc, ax=ax, shrink=0.7, label="time in the bag (s)")
ax.set_aspect("equal")
ax.set_xlabel("x in odom (m)")
ax.set_ylabel("y in odom (m)")
ax.set_title("Trajectories read from a ROS 2 bag")
ax.legend(loc="lower left", fontsize=8)
tmp.cleanup()
