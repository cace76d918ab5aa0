"""Motion: ``Model.jacobian`` and ``Frames.lookup_twist``/``twist_series``.

Jacobians are checked against Pinocchio's ``getFrameJacobian`` (after
``forwardKinematics``, ``computeJointJacobians`` and
``updateFramePlacements``) on the robots of ``example-robot-data`` (UR5,
Panda, Talos with mimic joints, PR2 with continuous joints), in Pinocchio's
WORLD, LOCAL and LOCAL_WORLD_ALIGNED frames, and against finite differences
of ``poses(q)`` with SciPy's rotation log.  Pinocchio models mimic joints as
joints of their own: their columns are folded into the driver's with the
multiplier here, which is what ninpos computes directly.  Twists are checked
against motions whose velocity is known in closed form and against finite
differences of ``lookup`` written here.
"""

import _thread
import threading
import traceback
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_urdf_crosscheck import (
    FLOATING,
    PLANAR_AND_FLOATING,
    ROBOTS,
    ROBOTS_DIR,
    TOL,
    needs_robots,
    pinocchio_q,
)

import ninpos
from ninpos import Frames, load_urdf, transforms
from ninpos.errors import ExtrapolationError

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"
FRAMES = ("world", "local", "aligned")


# -- Jacobians against Pinocchio ---------------------------------------------------------

#: Velocity coordinates of a joint by type (Pinocchio's nv).
NV = {"floating": 6, "planar": 3, "ball": 3}


def velocity_starts(model):
    """The first velocity coordinate (Jacobian column) of each actuated
    joint: their velocities concatenated in ``joint_names`` order."""
    types = {j.name: j.type for j in model.joints} | {"root_joint": "floating"}
    starts = np.cumsum([0] + [NV.get(types[n], 1) for n in model.joint_names])
    return dict(zip(model.joint_names, starts[:-1].tolist(), strict=True))


class PinocchioRef:
    """Pinocchio's model of a URDF (or ``pm``), and the maps from ninpos's
    ``q`` to Pinocchio's ``q`` and from Pinocchio's ``v`` columns to
    ninpos's."""

    def __init__(self, model, path=None, *, floating_base=False, pm=None):
        self.pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference "
                                       "(pip install 'ninpos[test-peers]')")
        self.model = model
        if pm is None:
            pm = (self.pin.buildModelFromUrdf(str(path), self.pin.JointModelFreeFlyer())
                  if floating_base else self.pin.buildModelFromUrdf(str(path)))
        self.pm = pm
        self.pd = self.pm.createData()
        self.refs = {"world": self.pin.WORLD, "local": self.pin.LOCAL,
                     "aligned": self.pin.LOCAL_WORLD_ALIGNED}
        vi = velocity_starts(model)
        mimic = {j.name: j.mimic for j in model.joints}
        # fold: ninpos column i = sum of multiplier x Pinocchio's column of
        # every joint that i drives (itself with 1, its mimics); a joint of
        # several velocities maps them in order.
        self.fold = np.zeros((self.pm.nv, model.nv))
        for jid in range(1, self.pm.njoints):
            jm, name = self.pm.joints[jid], self.pm.names[jid]
            m = mimic.get(name)
            drv, mult = (m[0], m[1]) if m else (name, 1.0)
            for k in range(jm.nv):
                self.fold[jm.idx_v + k, vi[drv] + k] += mult

    def frame_id(self, name):
        fid = self.pm.getFrameId(name)
        assert fid < len(self.pm.frames), name
        return fid

    def update(self, q):
        qp = pinocchio_q(self.model, self.pm, q)
        self.pin.forwardKinematics(self.pm, self.pd, qp)
        self.pin.computeJointJacobians(self.pm, self.pd, qp)
        self.pin.updateFramePlacements(self.pm, self.pd)

    def jacobian(self, name, frame):
        J = self.pin.getFrameJacobian(self.pm, self.pd, self.frame_id(name), self.refs[frame])
        return J @ self.fold


def assert_jacobians_match(model, ref, Q, names):
    """Every frame of ``names`` in every reference frame, for each row of
    ``Q`` alone and for ``Q`` in one batch, against Pinocchio within TOL."""
    for frame in FRAMES:
        batch = {name: model.jacobian(name, Q, frame=frame) for name in names}
        for b, q in enumerate(Q):
            ref.update(q)
            for name in names:
                want = ref.jacobian(name, frame)
                got = model.jacobian(name, q, frame=frame)
                assert got.shape == (6, model.nv)
                np.testing.assert_allclose(got, want, atol=TOL, rtol=0, err_msg=name)
                np.testing.assert_array_equal(batch[name][b], got)


@needs_robots
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_jacobians_against_pinocchio(robot):
    path = ROBOTS_DIR / ROBOTS[robot]
    model = load_urdf(path)
    ref = PinocchioRef(model, path)
    if robot == "talos":
        assert any(j.mimic for j in model.joints)
    rng = np.random.default_rng(21)
    Q = np.stack([model.random_q(rng) for _ in range(3)])
    names = model.names if len(model) <= 20 else model.names[::3] + [model.names[-1]]
    assert model.nv == model.nq
    assert_jacobians_match(model, ref, Q, names)
    # the moving links have nonzero Jacobians: the comparison is not of zeros
    assert np.abs(model.jacobian(model.names[-1], Q[0])).max() > 0.1


@needs_robots
def test_jacobian_of_a_frame_added_under_a_link_against_pinocchio():
    pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference "
                                                  "(pip install 'ninpos[test-peers]')")
    path = ROBOTS_DIR / ROBOTS["ur5"]
    model = load_urdf(path)
    ref = PinocchioRef(model, path)
    tcp = transforms.from_euler("xyz", [0.3, -0.2, 0.5], [0.01, 0.02, 0.15])
    model.add("tcp", "tool0", tcp)
    f = ref.pm.frames[ref.frame_id("tool0")]
    ref.pm.addFrame(pin.Frame("tcp", f.parentJoint, ref.frame_id("tool0"),
                              f.placement * pin.SE3(tcp), pin.FrameType.OP_FRAME))
    ref.pd = ref.pm.createData()
    q = model.random_q(3)
    ref.update(q)
    for frame in FRAMES:
        np.testing.assert_allclose(model.jacobian("tcp", q, frame=frame),
                                   ref.jacobian("tcp", frame), atol=TOL, rtol=0)


# -- Jacobians of free, planar and ball joints --------------------------------------------

def pin_random_q(model, ref, seed):
    """A configuration from ``pin.randomConfiguration`` (base translation
    within [-2, 2] m, unbounded angles within [-pi, pi]), read back into
    ninpos's ``q`` by joint name."""
    pin, pm = ref.pin, ref.pm
    lo, hi = pm.lowerPositionLimit.copy(), pm.upperPositionLimit.copy()
    lo[~np.isfinite(lo)] = -np.pi
    hi[~np.isfinite(hi)] = np.pi
    lo[:3], hi[:3] = -2.0, 2.0                   # the free flyer's translation
    pin.seed(seed)
    qp = pin.randomConfiguration(pm, lo, hi)
    q = model.q
    for name in model.joint_names:
        jm, sl = pm.joints[pm.getJointId(name)], model.q_slice(name)
        v = qp[jm.idx_q:jm.idx_q + jm.nq]
        q[sl] = np.arctan2(v[1], v[0]) if jm.nq == 2 else v
    return q


@needs_robots
@pytest.mark.parametrize("robot", ["solo", "anymal", "talos"])
def test_floating_base_jacobians_against_pinocchio(robot):
    """``floating_base=True``: Pinocchio's JointModelFreeFlyer, its six
    columns first (``[v; w]`` in the base link's frame), for ninpos's and
    Pinocchio's random configurations, and a quaternion that is not unit."""
    path = ROBOTS_DIR / FLOATING[robot]
    model = load_urdf(path, floating_base=True)
    ref = PinocchioRef(model, path, floating_base=True)
    assert model.nv == model.nq - 1
    rng = np.random.default_rng(sum(map(ord, robot)))
    Q = np.stack([model.random_q(rng) for _ in range(2)]
                 + [pin_random_q(model, ref, s) for s in (1, 2)])
    assert np.abs(Q[:, :3]).max() > 0.5          # the base far from the origin
    names = model.names if len(model) <= 30 else model.names[::4] + [model.names[-1]]
    assert_jacobians_match(model, ref, Q, names)
    q = Q[0].copy()
    q[3:7] *= -3.5                              # the same rotation
    for frame in FRAMES:
        np.testing.assert_allclose(model.jacobian(names[-1], q, frame=frame),
                                   model.jacobian(names[-1], Q[0], frame=frame),
                                   atol=1e-14, rtol=0)
    # the base's own Jacobian is its free flyer's: identity in LOCAL
    np.testing.assert_allclose(model.jacobian(model.root, Q[0], frame="local"),
                               np.eye(6, model.nv), atol=1e-15, rtol=0)


@pytest.mark.parametrize("floating_base", [False, True])
def test_planar_and_floating_joint_jacobians_against_pinocchio(tmp_path, floating_base):
    """URDF ``planar`` (Pinocchio's JointModelPlanar: ``vx, vy, wz`` in the
    joint's frame) and ``floating`` joints inside a chain."""
    path = tmp_path / "pf.urdf"
    path.write_text(PLANAR_AND_FLOATING)
    model = load_urdf(path, floating_base=floating_base)
    ref = PinocchioRef(model, path, floating_base=floating_base)
    rng = np.random.default_rng(6)
    Q = np.stack([model.random_q(rng) for _ in range(4)])
    assert_jacobians_match(model, ref, Q, model.names)
    # every column moves the tip: the comparison is not of zeros
    assert (np.abs(model.jacobian("tip", Q[0])).max(axis=0) > 1e-3).all()


def _pose(xyz, rotvec):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    m[:3, 3] = xyz
    return m


#: A chain of every joint type, for formats other than URDF (ball joints):
#: (name, type, axis, origin) from link i to link i + 1.
ALL_JOINTS = [
    ("fly", "floating", [1.0, 0.0, 0.0], _pose([0.1, -0.2, 0.3], [0.2, -0.1, 0.4])),
    ("ball", "ball", [1.0, 0.0, 0.0], _pose([0.0, 0.1, 0.5], [0.0, 0.3, 0.0])),
    ("hinge", "revolute", [0.6, 0.0, 0.8], _pose([0.2, 0.0, 0.1], [0.1, 0.0, -0.2])),
    ("slide", "planar", [0.0, 0.0, 1.0], _pose([0.0, 0.3, 0.0], [-0.3, 0.2, 0.1])),
    ("push", "prismatic", [0.0, 0.8, -0.6], _pose([0.1, 0.1, 0.1], [0.0, 0.0, 0.5])),
    ("ball2", "ball", [1.0, 0.0, 0.0], _pose([0.0, 0.0, 0.2], [0.4, 0.0, 0.0])),
]
TCP = _pose([0.05, -0.1, 0.15], [0.3, 0.2, -0.1])


def all_joints_model():
    """ALL_JOINTS as a Model over links l0 .. l6, with a frame ``tcp``
    under the last link."""
    from ninpos.urdf import Joint, Model
    joints = tuple(Joint(name, jtype, f"l{i}", f"l{i + 1}", origin, np.array(axis),
                         -1.0 if jtype in ("revolute", "prismatic") else -np.inf,
                         1.0 if jtype in ("revolute", "prismatic") else np.inf, None)
                   for i, (name, jtype, axis, origin) in enumerate(ALL_JOINTS))
    m = Model.__new__(Model)
    m._build("all", "l0", [f"l{i}" for i in range(len(joints) + 1)], joints, ninpos.WCS)
    m.add("tcp", f"l{len(joints)}", TCP)
    return m


def all_joints_pinocchio():
    """ALL_JOINTS built in Pinocchio joint by joint."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the "
                              "reference")
    pm = pin.Model()
    make = {"floating": lambda a: pin.JointModelFreeFlyer(),
            "ball": lambda a: pin.JointModelSpherical(),
            "planar": lambda a: pin.JointModelPlanar(),
            "revolute": lambda a: pin.JointModelRevoluteUnaligned(*a),
            "prismatic": lambda a: pin.JointModelPrismaticUnaligned(*a)}
    fid = pm.addBodyFrame("l0", 0, pin.SE3.Identity(), 0)
    jid = 0
    for i, (name, jtype, axis, origin) in enumerate(ALL_JOINTS):
        jid = pm.addJoint(jid, make[jtype](axis), pin.SE3(origin), name)
        fid = pm.addBodyFrame(f"l{i + 1}", jid, pin.SE3.Identity(), fid)
    pm.addFrame(pin.Frame("tcp", jid, fid, pin.SE3(TCP), pin.FrameType.OP_FRAME))
    return pm


def test_ball_free_planar_jacobians_against_pinocchio():
    """Every joint type in one chain (ball joints as from formats other
    than URDF), against the same chain built in Pinocchio."""
    model = all_joints_model()
    assert (model.nq, model.nv) == (7 + 4 + 1 + 3 + 1 + 4, 6 + 3 + 1 + 3 + 1 + 3)
    ref = PinocchioRef(model, pm=all_joints_pinocchio())
    assert ref.pm.nv == model.nv
    rng = np.random.default_rng(11)
    Q = np.stack([model.random_q(rng) for _ in range(4)])
    assert_jacobians_match(model, ref, Q, model.names)
    assert (np.abs(model.jacobian("tcp", Q[0])).max(axis=0) > 1e-3).all()


def integrate(model, q, v):
    """``q`` moved by the velocities ``v`` (``(nv,)``) for a unit time, as
    ``pin.integrate`` to first order: velocities in each joint's frame after
    its motion (free: ``x y z += R v``, ``R <- R exp(w)``; ball:
    ``R <- R exp(w)``; planar: ``x y += Rz(theta) (vx, vy)``,
    ``theta += wz``), ``q + v`` for one-value joints."""
    out = q.copy()
    types = {j.name: j.type for j in model.joints} | {"root_joint": "floating"}
    for name, k in velocity_starts(model).items():
        s = model.q_slice(name).start
        if types[name] == "floating":
            R = Rotation.from_quat(q[s + 3:s + 7])
            out[s:s + 3] += R.apply(v[k:k + 3])
            out[s + 3:s + 7] = (R * Rotation.from_rotvec(v[k + 3:k + 6])).as_quat()
        elif types[name] == "ball":
            out[s:s + 4] = (Rotation.from_quat(q[s:s + 4])
                            * Rotation.from_rotvec(v[k:k + 3])).as_quat()
        elif types[name] == "planar":
            c, sn = np.cos(q[s + 2]), np.sin(q[s + 2])
            out[s] += c * v[k] - sn * v[k + 1]
            out[s + 1] += sn * v[k] + c * v[k + 1]
            out[s + 2] += v[k + 2]
        else:
            out[s] += v[k]
    return out


@pytest.mark.parametrize("frame", FRAMES)
def test_free_planar_ball_jacobians_against_finite_differences(frame):
    """Central differences of ``poses`` along each velocity coordinate,
    moved by ``integrate`` (the second-order terms of the first-order
    update cancel in a central difference)."""
    model = all_joints_model()
    rng = np.random.default_rng(12)
    for _ in range(2):
        q = model.random_q(rng)
        for name in model.names[1:]:
            np.testing.assert_allclose(
                model.jacobian(name, q, frame=frame),
                _fd_jacobian(model, name, q, frame, step=lambda q, v: integrate(model, q, v)),
                atol=1e-7, err_msg=name)


def test_free_joint_jacobian_refuses_bad_input_and_changes_nothing(tmp_path):
    path = tmp_path / "pf.urdf"
    path.write_text(PLANAR_AND_FLOATING)
    model = load_urdf(path, floating_base=True)
    model.set_q(model.random_q(3))
    q, poses = model.q, model.poses()
    Q = np.stack([model.random_q(s) for s in range(5)])
    zero = q.copy()
    zero[3:7] = 0.0
    Qzero = Q.copy()
    Qzero[3, model.q_slice("fly")][3:] = 0.0
    out = np.full((6, model.nv), 7.0)
    outs = np.full((5, 6, model.nv), 7.0)
    cases = [
        (ValueError, "quaternion q\\[3:7\\]", dict(q=zero)),
        (ValueError, "configuration 3: the quaternion", dict(q=Qzero, out=outs)),
        (ValueError, "shape", dict(q=np.zeros(model.nv))),
        (ValueError, None, dict(out=np.zeros((6, model.nq)))),
        (ValueError, None, dict(q=Q, out=np.zeros((5, 6, model.nq)))),
    ]
    for error, match, kw in cases:
        args = dict(name="tip", q=None, frame="world", out=out) | kw
        with pytest.raises(error, match=match):
            model.jacobian(args.pop("name"), **args)
        np.testing.assert_array_equal(out, 7.0)
        np.testing.assert_array_equal(outs, 7.0)
        np.testing.assert_array_equal(model.q, q)
        np.testing.assert_array_equal(model.poses(), poses)
    # a zero quaternion below the frame is not on its path: no error
    zero_fly = q.copy()
    zero_fly[model.q_slice("fly")][3:] = 0.0
    assert model.jacobian("arm", zero_fly).shape == (6, model.nv)


# -- Jacobians: finite differences, the present, zeros ----------------------------------

def _fd_jacobian(model, name, q, frame, h=1e-6, step=np.add):
    """Central differences of ``poses(q)``: the frame's origin velocity and
    the angular velocity ``log(R+ R-^T) / 2h`` (SciPy), per velocity
    coordinate (``q`` moved by ``step(q, v)``: ``q + v`` by default);
    ``"local"`` rotated into the frame; ``"world"`` the velocity of the point
    at the world origin, ``v_o - w x p``."""
    k = model.names.index(name)
    T = model.poses(q)[k]
    J = np.zeros((6, model.nv))
    for i in range(model.nv):
        dv = np.zeros(model.nv)
        dv[i] = h
        Tp, Tm = model.poses(step(q, dv))[k], model.poses(step(q, -dv))[k]
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * h)
        if frame == "world":
            v = v - np.cross(w, T[:3, 3])
        if frame == "local":
            v, w = T[:3, :3].T @ v, T[:3, :3].T @ w
        J[:, i] = np.r_[v, w]
    return J


@pytest.mark.parametrize("frame", FRAMES)
def test_jacobian_against_finite_differences(frame):
    arm = load_urdf(ARM)                    # revolute, prismatic and a mimic joint
    assert any(j.mimic for j in arm.joints)
    assert any(j.type == "prismatic" for j in arm.joints)
    arm.set(arm.root, "odom", transforms.from_euler("xyz", [0.1, 0.2, 0.3], [1.0, -2.0, 0.5]))
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = arm.random_q(rng)
        for name in arm.names[1:]:
            np.testing.assert_allclose(arm.jacobian(name, q, frame=frame),
                                       _fd_jacobian(arm, name, q, frame), atol=1e-7,
                                       err_msg=name)


def test_jacobian_of_the_present_and_of_static_frames():
    arm = load_urdf(ARM)
    q = arm.random_q(1)
    arm.set_q(q)
    for frame in FRAMES:
        np.testing.assert_array_equal(arm.jacobian("tool", frame=frame),
                                      arm.jacobian("tool", q, frame=frame))
    # the root and frames above every joint do not move with q
    arm.add("fixed_mark", arm.root, transforms.translation([1.0, 2.0, 3.0]))
    for name in (arm.root, "fixed_mark"):
        J = arm.jacobian(name, q)
        assert J.shape == (6, arm.nq) and not J.any()


def test_jacobian_batches_into_out():
    arm = load_urdf(ARM)
    Q = np.stack([arm.random_q(s) for s in range(7)])
    out = np.full((7, 6, arm.nq), np.nan)
    assert arm.jacobian("tool", Q, frame="local", out=out) is out
    for b in range(7):
        np.testing.assert_array_equal(out[b], arm.jacobian("tool", Q[b], frame="local"))
    o1 = np.empty((6, arm.nq))
    assert arm.jacobian("tool", Q[0], out=o1) is o1
    assert arm.jacobian("tool", np.zeros((0, arm.nq))).shape == (0, 6, arm.nq)


def test_jacobian_refuses_bad_input_and_changes_nothing():
    arm = load_urdf(ARM)
    arm.set_q(arm.random_q(2))
    q, poses = arm.q, arm.poses()
    out = np.full((6, arm.nq), 7.0)
    cases = [
        (KeyError, dict(name="nope")),
        (KeyError, dict(name=3)),
        (ValueError, dict(frame="WORLD")),
        (ValueError, dict(frame=None)),
        (ValueError, dict(q=np.zeros(arm.nq + 1))),
        (ValueError, dict(q=np.zeros((2, 2, arm.nq)))),
        (ValueError, dict(q=np.full(arm.nq, np.nan))),
        (TypeError, dict(q=np.zeros(arm.nq, dtype=bool))),
        (TypeError, dict(q="abc")),
        (TypeError, dict(out=[[0.0] * arm.nq] * 6)),
        (ValueError, dict(out=np.zeros((6, arm.nq + 1)))),
        (ValueError, dict(out=np.zeros((6, arm.nq), dtype=np.float32))),
        (ValueError, dict(out=np.zeros((arm.nq, 6)).T)),
    ]
    for error, kw in cases:
        args = dict(name="tool", q=None, frame="world", out=out) | kw
        with pytest.raises(error):
            arm.jacobian(args.pop("name"), **args)
        np.testing.assert_array_equal(out, 7.0)
        np.testing.assert_array_equal(arm.q, q)
        np.testing.assert_array_equal(arm.poses(), poses)


def test_jacobian_of_a_non_finite_mimic_transform_changes_nothing():
    src = ARM.read_text().replace('multiplier="-1"', 'multiplier="1e300"')
    assert "1e300" in src
    arm = load_urdf(src)
    link = next(j.child for j in arm.joints if j.mimic)
    Q = np.zeros((4, arm.nq))
    Q[2, arm.joint_names.index("grip")] = 1e10          # 1e300 * 1e10 overflows
    out = np.full((4, 6, arm.nv), 7.0)
    with pytest.raises(ValueError, match="configuration 2: .*not finite"):
        arm.jacobian(link, Q, out=out)
    with pytest.raises(ValueError, match="not finite"):
        arm.jacobian(link, Q[2])
    np.testing.assert_array_equal(out, 7.0)
    assert np.isfinite(arm.jacobian(link, Q[[0, 1, 3]])).all()


@pytest.mark.slow
def test_jacobians_of_many_configurations_answer_ctrl_c(sigint):
    """jacobian(Q) looks at Ctrl-C between chunks of configurations."""
    arm = load_urdf(ARM)
    Q = np.zeros((1_000_000, arm.nq))     # 240 MB of output
    timer = threading.Timer(0.05, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            arm.jacobian("tool", Q)
    finally:
        timer.cancel()
    files = [f.filename for f in traceback.extract_tb(info.tb)]
    assert any(f.endswith("_registry.pyx") for f in files), files


def test_frames_without_a_model_have_no_jacobian():
    assert not hasattr(Frames(), "jacobian")


# -- twists ------------------------------------------------------------------------------

def _screw_motion(ts, v, w, p0=(0.0, 0.0, 0.0), R0=None):
    """Poses ``[Rot(w t) R0 | p0 + v t]``: constant linear velocity ``v`` of
    the origin and constant angular velocity ``w``, both in the parent."""
    R0 = np.eye(3) if R0 is None else R0
    out = np.tile(np.eye(4), (len(ts), 1, 1))
    out[:, :3, :3] = Rotation.from_rotvec(np.outer(ts, w)).as_matrix() @ R0
    out[:, :3, 3] = np.asarray(p0) + np.outer(ts, v)
    return out


def _fd_twist(fr, target, source, t1, t2):
    """The twist from two ``lookup`` calls, with SciPy's rotation log."""
    a = fr.lookup(target, source, stamp=t1).tf
    b = fr.lookup(target, source, stamp=t2).tf
    v = (b[:3, 3] - a[:3, 3]) / (t2 - t1)
    w = Rotation.from_matrix(b[:3, :3] @ a[:3, :3].T).as_rotvec() / (t2 - t1)
    return np.r_[v, w]


@pytest.mark.parametrize("rate", [0.7, 310.0])       # 310 rad/s: 3.1 rad over dt
def test_twists_of_constant_velocity_motion(rate):
    ts = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    v = np.array([0.3, -1.2, 2.0])
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    R0 = Rotation.from_rotvec([0.2, -0.4, 0.9]).as_matrix()
    fr = Frames(cache_time=float("inf"))
    fr.set_series("body", "world", ts, _screw_motion(ts, v, rate * axis, [1.0, 2.0, 3.0], R0))
    stamps = np.random.default_rng(4).uniform(0.0, 2.0, 50)
    got = fr.twist_series("world", "body", stamps, dt=0.01)
    assert got.shape == (50, 6)
    np.testing.assert_allclose(got[:, :3], np.tile(v, (50, 1)), atol=1e-6, rtol=0)
    np.testing.assert_allclose(got[:, 3:], np.tile(rate * axis, (50, 1)), atol=1e-6 * rate,
                               rtol=0)
    lv, lw = fr.lookup_twist("world", "body", stamp=1.234, dt=0.01)
    np.testing.assert_array_equal(np.r_[lv, lw], fr.twist_series("world", "body", [1.234])[0])


def test_twists_against_finite_differences_of_lookup():
    """A curved motion on two branches of a tree: the twist of ``b`` in ``a``
    equals the difference of two lookups at the window's ends."""
    ts = np.linspace(0.0, 3.0, 301)
    fr = Frames(cache_time=float("inf"))
    fr.add("base", "world", transforms.translation([1.0, 0.0, 0.0]))
    tfa = np.tile(np.eye(4), (301, 1, 1))
    tfa[:, :3, :3] = Rotation.from_rotvec(np.c_[np.sin(ts), 0.5 * ts, ts ** 2]).as_matrix()
    tfa[:, :3, 3] = np.c_[np.cos(2 * ts), ts, 0.1 * ts ** 3]
    fr.set_series("a", "base", ts, tfa)
    ts_b = np.linspace(0.5, 2.5, 101)
    fr.set_series("b", "world", ts_b, _screw_motion(ts_b, [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]))
    stamps = np.array([0.6, 1.0, 1.37, 2.0, 2.4])
    dt = 0.02
    got = fr.twist_series("a", "b", stamps, dt=dt)
    for k, t in enumerate(stamps):
        np.testing.assert_allclose(got[k], _fd_twist(fr, "a", "b", t - dt / 2, t + dt / 2),
                                   atol=1e-9, rtol=0)
    # the data of the path is where both histories have samples: [0.5, 2.5]
    np.testing.assert_allclose(fr.twist_series("a", "b", [0.5, 2.5], dt=dt),
                               [_fd_twist(fr, "a", "b", 0.5, 0.5 + dt),
                                _fd_twist(fr, "a", "b", 2.5 - dt, 2.5)], atol=1e-9, rtol=0)


def test_twist_windows_shift_inside_the_data_at_the_ends():
    ts = np.linspace(0.0, 1.0, 101)
    fr = Frames()
    tfs = np.tile(np.eye(4), (101, 1, 1))
    tfs[:, 0, 3] = ts ** 2                 # accelerating: the window's place shows
    fr.set_series("x", "world", ts, tfs)
    dt = 0.1
    got = fr.twist_series("world", "x", [0.0, 0.01, 0.05, 0.5, 0.97, 1.0], dt=dt)
    # v = ((t2)^2 - (t1)^2) / dt = t1 + t2 for windows [t1, t2]
    want = [0.0 + 0.1, 0.0 + 0.1, 0.0 + 0.1, 0.45 + 0.55, 0.9 + 1.0, 0.9 + 1.0]
    np.testing.assert_allclose(got[:, 0], want, atol=1e-9)
    assert not got[:, 1:].any()


def test_twists_of_static_paths_are_zero():
    fr = Frames()
    fr.add("a", "world", transforms.from_euler("xyz", [0.1, 0.2, 0.3], [1.0, 2.0, 3.0]))
    fr.add("b", "a", transforms.translation([0.0, 1.0, 0.0]))
    got = fr.twist_series("world", "b", [-100.0, 0.0, 5.0])
    np.testing.assert_array_equal(got, np.zeros((3, 6)))
    assert fr.twist_series("world", "b", []).shape == (0, 6)


def test_twists_refuse_what_has_no_answer_and_change_nothing():
    ts = np.linspace(0.0, 0.05, 6)
    fr = Frames()
    fr.set_series("x", "world", ts, _screw_motion(ts, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]))
    before = fr.lookup_series("world", "x", ts)
    with pytest.raises(ExtrapolationError, match="less than dt"):
        fr.twist_series("world", "x", [0.02], dt=0.1)         # data spans 0.05 s
    with pytest.raises(ExtrapolationError):
        fr.lookup_twist("world", "x", stamp=0.02, dt=0.051)
    with pytest.raises(ExtrapolationError) as info:
        fr.twist_series("world", "x", [0.02, 0.3], dt=0.01)   # a stamp outside the data
    assert info.value.frame == "x"
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            fr.twist_series("world", "x", [0.02], dt=bad)
    for bad in ("0.01", None, True):
        with pytest.raises(TypeError, match="dt"):
            fr.lookup_twist("world", "x", stamp=0.02, dt=bad)
    with pytest.raises(ValueError):
        fr.twist_series("world", "x", [np.nan])
    with pytest.raises(ValueError):
        fr.lookup_twist("world", "x", stamp=float("nan"))
    with pytest.raises(TypeError):
        fr.twist_series("world", "x", np.array(["a"]))
    with pytest.raises(KeyError):
        fr.twist_series("world", "nope", [0.02])
    np.testing.assert_array_equal(fr.lookup_series("world", "x", ts), before)
    planar = Frames(traits=ninpos.Rigid2)
    planar.add("p", "world")
    with pytest.raises(TypeError, match="Rigid3"):
        planar.twist_series("world", "p", [0.0])


def test_jacobians_under_threads_see_one_state():
    """Workers started together on a Barrier compute Jacobians while another
    thread adds and removes frames, sets q and moves the frame ``tcp``
    between two placements: each result is one of the serial answers."""
    arm = load_urdf(ARM)
    Q = np.stack([arm.random_q(s) for s in range(64)])
    places = [transforms.translation([0.0, 0.0, 0.05]),
              transforms.from_euler("xyz", [0.3, 0.0, -0.2], [0.1, 0.0, 0.0])]
    arm.add("tcp", "tool", places[0])
    want_tool = arm.jacobian("tool", Q)
    want_tcp = []
    for tf in places:
        arm["tcp"].tf = tf
        want_tcp.append(arm.jacobian("tcp", Q, frame="local"))
    barrier = threading.Barrier(3)
    stop = threading.Event()
    errors = []

    def check():
        barrier.wait()
        try:
            for _ in range(200):
                np.testing.assert_array_equal(arm.jacobian("tool", Q), want_tool)
                got = arm.jacobian("tcp", Q, frame="local")
                assert any(np.array_equal(got, w) for w in want_tcp)
        except BaseException as exc:        # reported by the main thread
            errors.append(exc)

    def mutate():
        barrier.wait()
        k = 0
        while not stop.is_set():
            arm.add(f"extra{k}", arm.root)
            arm.set_q(Q[k % 64])
            arm["tcp"].tf = places[k % 2]
            arm.remove(f"extra{k}")
            k += 1

    workers = [threading.Thread(target=check) for _ in range(2)]
    mutator = threading.Thread(target=mutate)
    for t in workers + [mutator]:
        t.start()
    for t in workers:
        t.join()
    stop.set()
    mutator.join()
    assert not errors, errors[0]


# 0.1253 and 0.1254 rad: either side of asin(0.125), where the log's series ends
@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 1e-4, 0.05, 0.1253, 0.1254, 0.3, 2.0,
                                   2 * np.pi / 3 - 1e-9, 2 * np.pi / 3 + 1e-9, 3.0,
                                   np.pi - 1e-7, np.pi])
def test_twist_rotation_log_over_the_whole_range(angle):
    """Samples at the window's ends: ``w * dt`` is the rotation log of the
    relative rotation, against SciPy's ``as_rotvec``."""
    rng = np.random.default_rng(int(angle * 1e6))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R0 = Rotation.from_rotvec(rng.normal(size=3))
    R1 = Rotation.from_rotvec(angle * axis) * R0
    fr = Frames()
    tfs = np.tile(np.eye(4), (2, 1, 1))
    tfs[0, :3, :3], tfs[1, :3, :3] = R0.as_matrix(), R1.as_matrix()
    fr.set_series("x", "world", [0.0, 2.0], tfs)
    _, w = fr.lookup_twist("world", "x", stamp=1.0, dt=2.0)
    want = (R1 * R0.inv()).as_rotvec()
    if angle == np.pi:                  # log(R) at pi is +-axis * pi: either sign
        want = want if np.dot(want, w) >= 0 else -want
    np.testing.assert_allclose(w * 2.0, want, atol=1e-12, rtol=0)
