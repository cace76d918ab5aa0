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
    ROBOTS_DIR is None, reason="example-robot-data is not installed (pip install "
    "example-robot-data): it ships the UR5, Panda, Talos and PR2 URDFs")


def _path(robot):
    return ROBOTS_DIR / ROBOTS[robot]


def joint_values(model, q):
    """Value of every moving joint (mimics included) for ``q``, by name."""
    vals = dict(zip(model.joint_names, q, strict=True))
    out = {}
    for j in model.joints:
        if j.type in MOVING:
            out[j.name] = j.mimic[1] * vals[j.mimic[0]] + j.mimic[2] if j.mimic else vals[j.name]
    return out


@needs_robots
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_against_pinocchio(robot):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the reference")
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
        qp = pin.neutral(pm)
        for name, v in joint_values(model, q).items():
            jm = pm.joints[pm.getJointId(name)]
            if jm.nq == 2:                      # continuous: (cos, sin)
                qp[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
            else:
                qp[jm.idx_q] = v
        pin.forwardKinematics(pm, pd, qp)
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
    urdf_mod = pytest.importorskip("pytransform3d.urdf")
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
        if jm.nq == 2:                      # continuous: (cos, sin)
            qp[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            qp[jm.idx_q] = v
    return qp


def pin_module():
    return pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the "
                               "reference")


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
