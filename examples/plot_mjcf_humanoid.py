"""
A MuJoCo humanoid from MJCF: load, pose from qpos, plot
=======================================================

Load dm_control's ``suite/humanoid.xml`` with :func:`ninpos.load_mjcf` (the
file is found where the ``dm-control`` package installed it, without
importing that package; a small stick figure stands in when it is absent),
pose it from a ``qpos`` laid out as MuJoCo lays it out (the free joint
``x y z qw qx qy qz``, then one angle a hinge), check the poses against
MuJoCo's own ``mj_kinematics`` when ``mujoco`` is installed, and draw every
body's axes with :func:`ninpos.plot_frames`.
"""

import importlib.util
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ninpos import load_mjcf, plot_frames

STICK_FIGURE = """
<mujoco model="stick figure">
  <default><joint axis="0 1 0" range="-150 150"/><geom type="capsule" size=".04"/></default>
  <worldbody>
    <body name="torso" pos="0 0 1.3">
      <freejoint name="root"/><geom fromto="0 0 -.3 0 0 .2"/>
      <body name="head" pos="0 0 .35"><geom type="sphere" size=".1"/></body>
      <body name="right_thigh" pos="0 -.1 -.35"><joint name="right_hip_y"/>
        <geom fromto="0 0 0 0 0 -.4"/>
        <body name="right_shin" pos="0 0 -.42"><joint name="right_knee" axis="0 -1 0"/>
          <geom fromto="0 0 0 0 0 -.4"/></body></body>
      <body name="left_thigh" pos="0 .1 -.35"><joint name="left_hip_y"/>
        <geom fromto="0 0 0 0 0 -.4"/>
        <body name="left_shin" pos="0 0 -.42"><joint name="left_knee" axis="0 -1 0"/>
          <geom fromto="0 0 0 0 0 -.4"/></body></body>
      <body name="right_upper_arm" pos="0 -.2 .15"><joint name="right_shoulder1" axis="1 0 0"/>
        <geom fromto="0 0 0 0 0 -.3"/>
        <body name="right_lower_arm" pos="0 0 -.32"><joint name="right_elbow"/>
          <geom fromto="0 0 0 0 0 -.3"/></body></body>
      <body name="left_upper_arm" pos="0 .2 .15"><joint name="left_shoulder1" axis="-1 0 0"/>
        <geom fromto="0 0 0 0 0 -.3"/>
        <body name="left_lower_arm" pos="0 0 -.32"><joint name="left_elbow"/>
          <geom fromto="0 0 0 0 0 -.3"/></body></body>
    </body>
  </worldbody>
</mujoco>
"""


def dm_control_humanoid():
    """dm_control's humanoid.xml, or None when dm-control is not installed."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(list(spec.submodule_search_locations)[0]) / "suite" / "humanoid.xml"
    return path if path.is_file() else None


source = dm_control_humanoid()
human = load_mjcf(source if source is not None else STICK_FIGURE)
print(human)
print("bodies:", human.body_names)
print("nq =", human.nq, "; joints:", human.joint_names[:6], "...")

# %%
# A qpos as MuJoCo lays it out, built with NumPy: start from ``qpos0`` (each
# body at its defined pose) and set joints by name; a joint's entries in
# ``qpos`` are ``q_slice(name)``, as in ``q``.  Angles are radians.
qpos = human.qpos0.copy()
qpos[0:3] = [0.0, 0.0, 1.2]                               # the free joint: x y z
half = np.radians(15) / 2
qpos[3:7] = [np.cos(half), 0.0, 0.0, np.sin(half)]        # qw qx qy qz: 15 deg about z
pose = {"right_hip_y": -0.9, "right_knee": -1.3, "left_hip_y": 0.3, "left_knee": -0.2,
        "right_shoulder1": 0.8, "right_elbow": -1.0, "left_shoulder1": -0.4,
        "abdomen_y": 0.2}
for name, value in pose.items():
    if name in human.joint_names:
        qpos[human.q_slice(name)] = value
human.set_qpos(qpos)
poses = human.poses(names=human.body_names)               # MuJoCo's xpos/xmat, as 4x4
print("head at", np.round(human["head"].tf_to_WCS()[:3, 3], 3))

# %%
# The same poses from MuJoCo itself, when it is installed.
if importlib.util.find_spec("mujoco") is not None:
    import mujoco

    m = (mujoco.MjModel.from_xml_path(str(source)) if source is not None
         else mujoco.MjModel.from_xml_string(STICK_FIGURE))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    err = max(np.abs(poses[:, :3, 3] - d.xpos).max(),
              np.abs(poses[:, :3, :3] - d.xmat.reshape(-1, 3, 3)).max())
    print(f"largest difference from mujoco.mj_kinematics over {m.nbody} bodies: {err:.1e}")
else:
    print("mujoco is not installed: no cross-check (pip install mujoco)")

# %%
# Every body's axes (x red, y green, z blue), joined to its parent body.
fig = plt.figure(figsize=(6, 6))
ax = fig.add_subplot(projection="3d")
plot_frames([human[b] for b in human.body_names[1:]], ax, length=0.08, labels=False)
ax.set_title(f"{human.name}: set_qpos from a MuJoCo qpos")
ax.view_init(elev=10, azim=-60)
plt.show()
