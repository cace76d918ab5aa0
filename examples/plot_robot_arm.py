"""
A robot arm from URDF: load, move, plot
=======================================

Load the small arm shipped with ninpos (``ninpos/data/arm.urdf``), look at
its link tree, move its joints, read a link's pose, and draw every link's
axes with :func:`ninpos.plot_frames` (x red, y green, z blue; grey lines join
each link to its parent).  Then the same for real robots of
``example-robot-data``, when that package is installed: the UR5 arm and the
Talos humanoid.
"""

import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import ninpos
from ninpos import load_urdf, plot_frames, show_tree
from ninpos.urdf import example_robots

arm = load_urdf(Path(ninpos.__file__).with_name("data") / "arm.urdf")
print(show_tree(arm))
print("joints:", arm.joint_names)

# %%
# Move the joints: pan, shoulder, elbow, wrist roll (revolute or continuous,
# radians) and the gripper (prismatic, metres; both fingers follow it).
arm.set_q([0.6, -0.4, 0.9, 0.3, 0.03])
tool = arm["tool"].tf_to_WCS()
print("tool origin in the world:", np.round(tool[:3, 3], 4))

fig = plt.figure(figsize=(5, 5))
ax = fig.add_subplot(projection="3d")
plot_frames(arm, ax, length=0.08)
ax.set_title(f"{arm.name} at q = {np.round(arm.q, 2)}")
ax.view_init(elev=20, azim=-50)

# %%
# Every link's pose at once: one pass over the tree in C.
poses = arm.poses()
print(poses.shape, "- the tool's row equals its own walk:",
      np.allclose(poses[arm.names.index("tool")], tool))


# %%
# A real robot: the UR5
# ---------------------
# ``example-robot-data`` installs the URDFs of common robots under
# ``cmeel.prefix/share/example-robot-data/robots`` in site-packages;
# ``ninpos.urdf.example_robots()`` finds that folder.
robots = example_robots()
if robots is None:
    print("example-robot-data is not installed: pip install example-robot-data")
else:
    ur5 = load_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    ur5.set_q([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    print(show_tree(ur5))
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    plot_frames(ur5, ax, length=0.07)
    ax.set_title("UR5, shoulder lifted, elbow bent")
    ax.view_init(elev=20, azim=-60)


# %%
# A humanoid: Talos
# -----------------
# 60 links.  By default ``plot_frames`` writes the labels of the roots and
# the leaves only (``labels="all"`` writes every one, ``labels=[...]`` the
# frames named); frames at one point share one text, and so do leaves close
# together, such as a gripper's fingers or a camera's frames.
if robots is not None:
    with warnings.catch_warnings():
        # The gripper's mimic joints are fixed in this file: load_urdf says so.
        warnings.simplefilter("ignore", UserWarning)
        talos = load_urdf(robots / "talos_data" / "robots" / "talos_reduced.urdf")
    print(len(talos), "links")
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    plot_frames(talos, ax, length=0.08)
    ax.set_title("Talos at q = 0: the roots' and leaves' labels")
    ax.view_init(elev=20, azim=-70)
