"""
A camera's point cloud, mapped at its stamp
===========================================

A camera rides on the tool of the arm shipped with ninpos
(``ninpos/data/arm.urdf``).  The joint states arrive as a stream,
``set_q(q, stamp=t)``, while the arm sweeps for one second; every link then
holds a history of its pose.  The camera takes one picture at t = 0.43 s, and
the cloud arrives later, once the arm has moved on.

A cloud made with ``stamp=0.43`` is mapped into the base frame with the
poses *at 0.43* (interpolated between the joint samples at 0.4 and 0.5), so
it lands on the object it saw.  Mapping the same numbers with the present
pose (the arm at t = 1.0) puts it somewhere else.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import ninpos
from ninpos import load_urdf, transforms

arm = load_urdf(Path(ninpos.__file__).with_name("data") / "arm.urdf")
camera = arm.add("camera", "tool", transforms.translation([0.0, 0.0, 0.02]))
base = arm["base"]

# %%
# The joint-state stream: the pan joint sweeps 0.8 rad and the elbow bends,
# one sample every 0.1 s (ten of them a second, stamps in seconds).
q0 = np.array([-0.4, -0.3, 0.8, 0.0, 0.02])
dq = np.array([0.8, 0.2, -0.4, 0.5, 0.0])
for t in np.round(np.arange(0.0, 1.01, 0.1), 2):
    arm.set_q(q0 + t * dq, stamp=t)
print("present q (t = 1.0):", np.round(arm.q, 3))
stamps_held, _ = arm["turntable"].history()
print("turntable history:", len(stamps_held), "samples from", stamps_held[0], "to", stamps_held[-1])

# %%
# A synthetic picture.  The object is a small square patch of points in the
# base frame, 0.25 m in front of where the camera was at t = 0.43; the camera
# measures it in its own coordinates at that instant.  (Here we build those
# camera coordinates by mapping the patch into the camera at 0.43.)
t_shot = 0.43
cam_at_shot = arm.lookup("base", "camera", stamp=t_shot)      # camera -> base at 0.43
ahead = cam_at_shot([0.0, 0.0, 0.25])                          # 25 cm along the camera's z
u, v = np.meshgrid(np.linspace(-0.04, 0.04, 9), np.linspace(-0.04, 0.04, 9))
patch = ahead + np.c_[u.ravel(), v.ravel(), np.zeros(u.size)]  # the object, in base
measured = base.cloud(patch, stamp=t_shot).array_in(camera)   # what the camera saw
print("cloud:", measured.shape, "points, first in camera coordinates:",
      np.round(measured[0], 4))

# %%
# The cloud arrives with its stamp.  ``.to(base)`` maps it with every link's
# pose at 0.43; without a stamp the present poses (t = 1.0) are used.
cloud = camera.cloud(measured, stamp=t_shot)
right = cloud.to(base)
wrong = camera.cloud(measured).to(base)
print("stamp kept:", right.stamp)
print(f"at its stamp, largest error: {np.abs(right.array - patch).max():.1e} m")
miss = np.linalg.norm(wrong.array - patch, axis=1).mean()
print(f"at the present pose, mean error: {miss:.3f} m")

# %%
# The tool's path over the second (one stamped walk per time, in one call),
# the camera at the shot and now, and the two mappings of the cloud.
stamps = np.linspace(0.0, 1.0, 200)
path = ninpos.tf_series(arm["tool"], base, stamps)[:, :3, 3]
cam_now = camera.tf_to_WCS()[:3, 3]

fig = plt.figure(figsize=(6, 5.5))
ax = fig.add_subplot(projection="3d")
ax.plot(*path.T, color="0.5", lw=1, label="tool path, t = 0 to 1 s")
ax.scatter(*cam_at_shot.tf[:3, 3], color="tab:blue", s=40, marker="^",
           label=f"camera at t = {t_shot}")
ax.scatter(*cam_now, color="tab:red", s=40, marker="^", label="camera at t = 1.0")
ax.scatter(*patch.T, facecolors="none", edgecolors="k", s=30, label="object")
ax.scatter(*right.array.T, color="tab:blue", s=8, label="cloud mapped at its stamp")
ax.scatter(*wrong.array.T, color="tab:red", s=8, label="cloud mapped at the present")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_zlabel("z (m)")
ax.set_title("A cloud stamped 0.43 s, in the base frame")
ax.legend(loc="upper left", fontsize=7)
ax.view_init(elev=30, azim=-70)
ax.set_aspect("equal")
ax.locator_params(nbins=4)
