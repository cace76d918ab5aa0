"""
Inverse kinematics of the UR5 with ``jacobian``
===============================================

Damped least squares: move the UR5's tool (``tool0``) through a circle of
targets, each step solving ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the
Jacobian ``model.jacobian("tool0", q, frame="aligned")`` (the tool's own
velocity, in world axes) and ``e`` the error of the tool's position and
orientation.  The tool's path is drawn against the targets.
"""

import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial.transform import Rotation

from ninpos import load_urdf
from ninpos.urdf import example_robots


def follow(ur5, targets, q, orientation):
    """Damped least squares to each target in turn; the tool's positions."""
    k = ur5.names.index("tool0")
    path = []
    for target in targets:
        for _ in range(20):                     # a few damped Gauss-Newton steps
            T = ur5.poses(q)[k]
            e = np.r_[target - T[:3, 3],        # position and orientation error
                      Rotation.from_matrix(orientation @ T[:3, :3].T).as_rotvec()]
            if np.linalg.norm(e) < 1e-6:
                break
            J = ur5.jacobian("tool0", q, frame="aligned")
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), e)
        path.append(ur5.poses(q)[k][:3, 3])
    return np.array(path)


robots = example_robots()
if robots is None:
    print("example-robot-data is not installed: pip install example-robot-data")
else:
    ur5 = load_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    start = ur5.poses(q0)[ur5.names.index("tool0")]
    angles = np.linspace(0.0, 2 * np.pi, 60)
    targets = start[:3, 3] + 0.15 * np.c_[np.zeros(60), np.cos(angles) - 1, np.sin(angles)]
    path = follow(ur5, targets, q0, start[:3, :3])
    print("largest distance from a target:", f"{np.abs(path - targets).max():.2e} m")
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*targets.T, "o", color="grey", markersize=3, label="targets")
    ax.plot(*path.T, "-", color="tab:blue", label="tool0")
    # One scale on every axis (the targets lie in a plane of constant x,
    # which alone would stretch x to its rounding noise).
    centre = (path.max(axis=0) + path.min(axis=0)) / 2
    half = (path.max(axis=0) - path.min(axis=0)).max() / 2
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
           zlim=(centre[2] - half, centre[2] + half), xlabel="x (m)", ylabel="y (m)",
           zlabel="z (m)")
    ax.set_title("UR5: damped least squares with jacobian()")
    ax.legend()
    ax.view_init(elev=15, azim=-30)
