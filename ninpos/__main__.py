"""``python -m ninpos``: a short tour on a small arm.

Builds a base, a two-joint planar arm with a tool and a camera on the base,
moves a joint, locks the arm, and prints the transforms along the way; then
loads a robot from URDF (the arm shipped in ``ninpos/data/arm.urdf``), moves
its joints, reads its tool frame's pose and every link's pose in one call.
"""

from pathlib import Path

import numpy as np

from ninpos import WCS, Coordsys, load_urdf, mapCS


def _rot_z(angle, t=(0.0, 0.0, 0.0)):
    """Pose with a rotation of ``angle`` radians about z and translation ``t``."""
    c, s = np.cos(angle), np.sin(angle)
    tf = np.eye(4)
    tf[:2, :2] = [[c, -s], [s, c]]
    tf[:3, 3] = t
    return tf


def _show(label, value):
    value = np.asarray(value) + 0.0  # print -0.0 as 0.0
    print(f"{label:<44} {np.array2string(value, precision=3, suppress_small=True)}")


def main():
    np.set_printoptions(precision=3, suppress=True)
    base = Coordsys(WCS, _rot_z(0.0, (1.0, 0.0, 0.0)), name="base")
    shoulder = Coordsys(base, _rot_z(0.0, (0.0, 0.0, 0.5)), name="shoulder")
    elbow = Coordsys(shoulder, _rot_z(0.0, (1.0, 0.0, 0.0)), name="elbow")
    tool = Coordsys(elbow, _rot_z(0.0, (0.5, 0.0, 0.0)), name="tool")
    camera = Coordsys(base, _rot_z(np.pi, (0.0, 0.0, 2.0)), name="camera")

    print("A small arm: WCS <- base <- shoulder <- elbow <- tool; base <- camera\n")
    print(repr(tool), "\n")
    _show("tool origin in WCS:", tool.origin_to(WCS))
    _show("tool origin as the camera sees it:", tool.origin_to(camera))

    print("\nRotate the shoulder by 90 degrees about z:")
    shoulder.tf = _rot_z(np.pi / 2, (0.0, 0.0, 0.5))
    _show("tool origin in WCS:", tool.origin_to(WCS))
    tip = tool.point([0.1, 0.0, 0.0])
    _show("a point 0.1 ahead of the tool, in WCS:", tip.q_in(WCS))
    _show("the same point in the camera:", tip.q_in(camera))

    t = mapCS(tool, camera)
    print("\nmapCS(tool, camera), a snapshot; the tool -> camera transform:")
    print(t.tf)

    print("\nLock the elbow: walks through it stop at its cached world pose.")
    elbow.lock()
    shoulder.tf = _rot_z(0.0, (0.0, 0.0, 0.5))
    _show("shoulder moved back; tool in WCS (locked):", tool.origin_to(WCS))
    elbow.unlock()
    _show("after unlock; tool in WCS:", tool.origin_to(WCS))

    print("\nLinked copies share the backend; copies clone it:")
    print("  tool.linked_copy() == tool:", tool.linked_copy() == tool)
    print("  Coordsys(tool) == tool:    ", Coordsys(tool) == tool)

    robot()


def robot():
    """A robot from URDF: names, joints, a tool pose, all poses at once."""
    arm = load_urdf(Path(__file__).with_name("data") / "arm.urdf")
    print(f"\nA robot from URDF: {arm!r}")
    print("  fr.names:   ", arm.names)
    print("  joint_names:", arm.joint_names)
    _show("tool origin in WCS at q = 0:", arm["tool"].origin_to(WCS))
    arm.set_joints({"pan": np.pi / 2, "elbow": -np.pi / 4, "grip": 0.02})
    print(f"\nset_joints(pan=90 deg, elbow=-45 deg, grip=0.02); q = {arm.q}")
    _show("tool origin in WCS:", arm["tool"].origin_to(WCS))
    _show("fingers apart (left - right, in the wrist):",
          arm["finger_left"].origin_to(arm["wrist"]) - arm["finger_right"].origin_to(arm["wrist"]))
    poses = arm.poses()
    print(f"\narm.poses(): every link's world pose in one call, {poses.shape}; the tool's:")
    print(poses[arm.names.index("tool")] + 0.0)  # print -0.0 as 0.0
    Q = np.stack([arm.random_q(seed) for seed in range(1000)])
    tips = arm.poses(Q, names=["tool"])[:, 0, :3, 3]
    print(f"arm.poses(Q) for {len(Q)} random configurations: tool within "
          f"{np.linalg.norm(tips, axis=1).max():.3f} m of the base; the model is unchanged "
          f"(q = {arm.q})")


if __name__ == "__main__":
    main()
