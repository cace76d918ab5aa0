"""Robot models against Pinocchio and pytransform3d on real robots.

The URDFs are those of the ``example-robot-data`` package, which installs only
the files, under ``cmeel.prefix/share/example-robot-data/robots/`` in
site-packages: UR5, Panda, Talos full v2 (60 links, mimic joints) and PR2
(continuous joints).  Joints are mapped by name (Pinocchio orders them
depth-first, and its continuous joints take ``(cos, sin)``); mimic joints get
``multiplier * q_ref + offset`` on the other side.  Every link's world pose,
from ``poses()``, ``poses(q)``, ``poses(Q)`` and ``model[link].tf_to_WCS()``,
must agree within 1e-10 for random configurations.
"""

import warnings

import numpy as np
import pytest

from ninpos import load_urdf
from ninpos.urdf import example_robots

ROBOTS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "talos": "talos_data/robots/talos_full_v2.urdf",
    "pr2": "pr2_description/urdf/pr2.urdf",
}
MOVING = ("revolute", "continuous", "prismatic")
TOL = 1e-10
ROBOTS_DIR = example_robots()
needs_robots = pytest.mark.skipif(
    ROBOTS_DIR is None, reason="example-robot-data is not installed "
                               "(pip install 'ninpos[test-peers]'): "
    "it ships the UR5, Panda, Talos and PR2 URDFs")


def _path(robot):
    return ROBOTS_DIR / ROBOTS[robot]


def joint_values(model, q):
    """Values of every moving joint (mimics included) for ``q``, by name: a
    number for one-value joints, an array for free and planar joints."""
    vals = {name: q[model.q_slice(name)] for name in model.joint_names}
    out = {name: v for name, v in vals.items() if v.size > 1}
    for j in model.joints:
        if j.type in MOVING:
            ref = vals[j.mimic[0] if j.mimic else j.name][0]
            out[j.name] = j.mimic[1] * ref + j.mimic[2] if j.mimic else ref
    return out


@needs_robots
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_against_pinocchio(robot):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference "
                                                  "(pip install 'ninpos[test-peers]')")
    model = load_urdf(_path(robot))
    pm = pin.buildModelFromUrdf(str(_path(robot)))
    pd = pm.createData()
    frame_ids = {}
    for name in model.names:
        fid = pm.getFrameId(name, pin.BODY)
        assert fid < len(pm.frames), f"Pinocchio has no frame for link {name!r}"
        frame_ids[name] = fid
    if robot == "talos":
        assert len(model) == 60 and any(j.mimic for j in model.joints)
    if robot == "pr2":
        assert any(j.type == "continuous" for j in model.joints)
    rng = np.random.default_rng(11)
    Q = np.stack([model.random_q(rng) for _ in range(6)])
    batch = model.poses(Q)
    for b, q in enumerate(Q):
        pin.forwardKinematics(pm, pd, pinocchio_q(model, pm, q))
        pin.updateFramePlacements(pm, pd)
        model.set_q(q)
        present, of_q = model.poses(), model.poses(q)
        for k, name in enumerate(model.names):
            want = pd.oMf[frame_ids[name]].homogeneous
            for got in (present[k], of_q[k], batch[b, k], model[name].tf_to_WCS()):
                np.testing.assert_allclose(got, want, atol=TOL, rtol=0, err_msg=name)


@needs_robots
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_against_pytransform3d(robot):
    urdf_mod = pytest.importorskip("pytransform3d.urdf",
                                   reason="needs pytransform3d (pip install 'ninpos[test-peers]')")
    model = load_urdf(_path(robot))
    tm = urdf_mod.UrdfTransformManager()
    tm.load_urdf(_path(robot).read_text())
    rng = np.random.default_rng(12)
    for _ in range(4):
        q = model.random_q(rng)
        vals = joint_values(model, q)
        # pytransform3d clips values to the limits (ninpos and Pinocchio accept
        # them); a mimic can fall outside its own limits: links below such a
        # joint are not compared.
        clipped = set()
        for j in model.joints:
            if j.name in vals:
                tm.set_joint(j.name, vals[j.name])
                if not j.lower <= vals[j.name] <= j.upper:
                    clipped.add(j.child)
        model.set_q(q)
        p = model.poses()
        compared = 0
        for k, name in enumerate(model.names):
            up, below_clipped = name, False
            while up is not None:
                below_clipped |= up in clipped
                up = model.parent_of(up)
            if below_clipped:
                continue
            np.testing.assert_allclose(p[k], tm.get_transform(name, model.root), atol=TOL,
                                       rtol=0, err_msg=name)
            compared += 1
        assert compared >= len(model) - 4


ALL_URDFS = sorted(str(p.relative_to(ROBOTS_DIR)) for p in ROBOTS_DIR.rglob("*.urdf")) \
    if ROBOTS_DIR is not None else []


def pinocchio_q(model, pm, q):
    """Pinocchio's configuration for ninpos's ``q``: each joint's values by
    name (Pinocchio orders joints depth-first, its continuous joints take
    ``(cos, sin)``); mimic joints, independent joints in Pinocchio, get
    ``multiplier * q_ref + offset``."""
    qp = pin_module().neutral(pm)
    for name, v in joint_values(model, q).items():
        jm = pm.joints[pm.getJointId(name)]
        if jm.shortname() == "JointModelPlanar":        # x y theta -> x y cos sin
            qp[jm.idx_q:jm.idx_q + 4] = [v[0], v[1], np.cos(v[2]), np.sin(v[2])]
        elif np.ndim(v):                                # free: x y z qx qy qz qw, the same
            qp[jm.idx_q:jm.idx_q + jm.nq] = v
        elif jm.nq == 2:                                # continuous: (cos, sin)
            qp[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            qp[jm.idx_q] = v
    return qp


def pin_module():
    return pytest.importorskip("pinocchio", reason="Pinocchio is the reference "
                                                   "(pip install 'ninpos[test-peers]')")


@needs_robots
@pytest.mark.parametrize("rel", ALL_URDFS)
def test_every_example_robot_pinocchio_loads(rel):
    """Every example-robot-data URDF that Pinocchio loads, ninpos loads, and
    every link's world pose agrees within 1e-10 at random configurations.
    The ``<mimic>`` elements urdfdom ignores (on fixed joints, or naming no
    joint) are ignored with a warning."""
    pin = pin_module()
    path = str(ROBOTS_DIR / rel)
    try:
        pm = pin.buildModelFromUrdf(path)
    except Exception as exc:        # noqa: BLE001 - the reference refuses the file
        pytest.skip(f"Pinocchio does not load it: {str(exc).replace(path, rel).splitlines()[0]}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        model = load_urdf(path)
    pd = pm.createData()
    ids = [pm.getFrameId(name, pin.BODY) for name in model.names]
    assert all(i < len(pm.frames) for i in ids)
    rng = np.random.default_rng(sum(map(ord, rel)))
    Q = np.stack([model.random_q(rng) for _ in range(4)])
    batch = model.poses(Q)
    for b, q in enumerate(Q):
        pin.framesForwardKinematics(pm, pd, pinocchio_q(model, pm, q))
        want = np.array([pd.oMf[i].homogeneous for i in ids])
        np.testing.assert_allclose(batch[b], want, atol=TOL, rtol=0)
        model.set_q(q)
        np.testing.assert_allclose(model.poses(), want, atol=TOL, rtol=0)


@needs_robots
@pytest.mark.parametrize("rel, joint", [
    ("talos_data/robots/talos_reduced.urdf", "gripper_left_inner_double_joint"),
    ("talos_data/robots/talos_left_arm.urdf", "gripper_left_inner_double_joint"),
    ("alex_description/urdf/alex_psyonic_hands.urdf", "Left_index_q2"),
])
def test_ignored_mimics_of_example_robots_warn(rel, joint):
    with pytest.warns(UserWarning, match=f"joint '{joint}'.*ignored"):
        model = load_urdf(ROBOTS_DIR / rel)
    assert all(j.mimic is None for j in model.joints if j.name == joint)


FLOATING = {
    "ur5": ROBOTS["ur5"],
    "talos": ROBOTS["talos"],
    "solo": "solo_description/robots/solo.urdf",
    "anymal": "anymal_b_simple_description/robots/anymal.urdf",
}


def assert_poses_match(model, pm, Q):
    """Every link's pose from ``poses(Q)``, ``set_q`` + ``poses()`` and the
    handles, against Pinocchio's, within TOL."""
    pin = pin_module()
    pd = pm.createData()
    ids = [pm.getFrameId(name, pin.BODY) for name in model.names]
    assert all(i < len(pm.frames) for i in ids)
    batch = model.poses(Q)
    for b, q in enumerate(Q):
        pin.framesForwardKinematics(pm, pd, pinocchio_q(model, pm, q))
        want = np.array([pd.oMf[i].homogeneous for i in ids])
        np.testing.assert_allclose(batch[b], want, atol=TOL, rtol=0)
        np.testing.assert_allclose(model.poses(q), want, atol=TOL, rtol=0)
        model.set_q(q)
        np.testing.assert_allclose(model.poses(), want, atol=TOL, rtol=0)
        for k, name in enumerate(model.names):
            np.testing.assert_allclose(model[name].tf_to_WCS(), want[k], atol=TOL, rtol=0)


@needs_robots
@pytest.mark.parametrize("robot", list(FLOATING))
def test_floating_base_against_pinocchio_free_flyer(robot):
    """``floating_base=True`` is Pinocchio's JointModelFreeFlyer root joint:
    the same name, first in q, the same ``x y z qx qy qz qw`` values."""
    pin = pin_module()
    path = str(ROBOTS_DIR / FLOATING[robot])
    model = load_urdf(path, floating_base=True)
    pm = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    assert model.joint_names[0] == "root_joint" == pm.names[1]
    assert model.q_slice("root_joint") == slice(0, 7) and pm.joints[1].idx_q == 0
    # Pinocchio (mimic=False) gives each mimic joint a velocity of its own.
    assert model.nv + sum(j.mimic is not None for j in model.joints) == pm.nv
    np.testing.assert_array_equal(model.q[:7], [0, 0, 0, 0, 0, 0, 1])
    rng = np.random.default_rng(sum(map(ord, robot)))
    Q = np.stack([model.random_q(rng) for _ in range(5)])
    np.testing.assert_allclose(np.linalg.norm(Q[:, 3:7], axis=1), 1.0, atol=1e-15)
    assert_poses_match(model, pm, Q)
    # A quaternion that is not unit is normalised (Pinocchio takes unit ones).
    q = Q[0].copy()
    q[3:7] *= 3.5
    model.set_q(q)
    np.testing.assert_allclose(model.q, Q[0], atol=1e-15, rtol=0)
    np.testing.assert_allclose(model.poses(), model.poses(Q[0]), atol=1e-15, rtol=0)


PLANAR_AND_FLOATING = """<robot name="pf">
  <link name="base"/><link name="cart"/><link name="arm"/><link name="drone"/>
  <link name="tip"/>
  <joint name="slide" type="planar">
    <parent link="base"/><child link="cart"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.7"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="turn" type="revolute">
    <parent link="cart"/><child link="arm"/>
    <origin xyz="0 0 0.5" rpy="0 0.4 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="fly" type="floating">
    <parent link="arm"/><child link="drone"/>
    <origin xyz="0.2 0 0.1" rpy="0.1 0.2 0.3"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="drone"/><child link="tip"/><origin xyz="0 0 0.05"/>
  </joint>
</robot>
"""


@pytest.mark.parametrize("floating_base", [False, True])
def test_planar_and_floating_joints_against_pinocchio(tmp_path, floating_base):
    """URDF ``planar`` (x y theta; Pinocchio x y cos sin) and ``floating``
    (x y z qx qy qz qw) joints, inside a chain, against Pinocchio."""
    pin = pin_module()
    path = tmp_path / "pf.urdf"
    path.write_text(PLANAR_AND_FLOATING)
    model = load_urdf(path, floating_base=floating_base)
    pm = (pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating_base
          else pin.buildModelFromUrdf(str(path)))
    assert pm.joints[pm.getJointId("slide")].shortname() == "JointModelPlanar"
    assert pm.joints[pm.getJointId("fly")].shortname() == "JointModelFreeFlyer"
    off = 7 if floating_base else 0
    assert model.joint_names == ("root_joint",) * floating_base + ("slide", "turn", "fly")
    assert model.nq == off + 3 + 1 + 7 and model.nv == off - floating_base + 3 + 1 + 6
    assert model.nv == pm.nv
    rng = np.random.default_rng(5)
    Q = np.stack([model.random_q(rng) for _ in range(6)])
    assert_poses_match(model, pm, Q)


def test_example_robots_finds_the_folder_or_says_none(tmp_path, monkeypatch):
    """``example_robots`` looks in site-packages and on ``sys.path``."""
    import site
    import sys
    import sysconfig

    empty = str(tmp_path / "empty")
    monkeypatch.setattr(sysconfig, "get_paths", lambda: {"purelib": empty, "platlib": empty})
    monkeypatch.setattr(site, "getsitepackages", lambda: [empty])
    monkeypatch.setattr(sys, "path", [empty])
    assert example_robots() is None
    robots = tmp_path / "sp" / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
    robots.mkdir(parents=True)
    monkeypatch.setattr(sys, "path", [empty, str(tmp_path / "sp")])
    assert example_robots() == robots


@needs_robots
def test_example_robots_holds_the_ur5():
    assert (example_robots() / ROBOTS["ur5"]).is_file()
