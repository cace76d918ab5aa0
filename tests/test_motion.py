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
from test_urdf_crosscheck import MOVING, ROBOTS, ROBOTS_DIR, TOL, needs_robots

import ninpos
from ninpos import Frames, load_urdf, transforms
from ninpos.errors import ExtrapolationError

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"
FRAMES = ("world", "local", "aligned")


# -- Jacobians against Pinocchio ---------------------------------------------------------

class PinocchioRef:
    """Pinocchio's model of a URDF, and the maps from ninpos's ``q`` to
    Pinocchio's ``q`` and from Pinocchio's ``v`` columns to ninpos's."""

    def __init__(self, model, path):
        self.pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference "
                                       "(pip install 'ninpos[test-peers]')")
        self.model = model
        self.pm = self.pin.buildModelFromUrdf(str(path))
        self.pd = self.pm.createData()
        self.refs = {"world": self.pin.WORLD, "local": self.pin.LOCAL,
                     "aligned": self.pin.LOCAL_WORLD_ALIGNED}
        qi = {n: i for i, n in enumerate(model.joint_names)}
        # fold: ninpos column i = sum of multiplier x Pinocchio's column of
        # every joint that i drives (itself with 1, its mimics).
        self.fold = np.zeros((self.pm.nv, model.nq))
        for j in model.joints:
            if j.type in MOVING:
                drv, mult = (j.mimic[0], j.mimic[1]) if j.mimic else (j.name, 1.0)
                self.fold[self.pm.joints[self.pm.getJointId(j.name)].idx_v, qi[drv]] += mult

    def frame_id(self, name):
        fid = self.pm.getFrameId(name)
        assert fid < len(self.pm.frames), name
        return fid

    def update(self, q):
        vals = dict(zip(self.model.joint_names, q, strict=True))
        qp = self.pin.neutral(self.pm)
        for j in self.model.joints:
            if j.type not in MOVING:
                continue
            v = j.mimic[1] * vals[j.mimic[0]] + j.mimic[2] if j.mimic else vals[j.name]
            jm = self.pm.joints[self.pm.getJointId(j.name)]
            if jm.nq == 2:                      # continuous: (cos, sin)
                qp[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
            else:
                qp[jm.idx_q] = v
        self.pin.forwardKinematics(self.pm, self.pd, qp)
        self.pin.computeJointJacobians(self.pm, self.pd, qp)
        self.pin.updateFramePlacements(self.pm, self.pd)

    def jacobian(self, name, frame):
        J = self.pin.getFrameJacobian(self.pm, self.pd, self.frame_id(name), self.refs[frame])
        return J @ self.fold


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
    for frame in FRAMES:
        batch = {name: model.jacobian(name, Q, frame=frame) for name in names}
        for b, q in enumerate(Q):
            ref.update(q)
            for name in names:
                want = ref.jacobian(name, frame)
                got = model.jacobian(name, q, frame=frame)
                assert got.shape == (6, model.nq)
                np.testing.assert_allclose(got, want, atol=TOL, rtol=0, err_msg=name)
                np.testing.assert_array_equal(batch[name][b], got)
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


# -- Jacobians: finite differences, the present, zeros ----------------------------------

def _fd_jacobian(model, name, q, frame, h=1e-6):
    """Central differences of ``poses(q)``: the frame's origin velocity and
    the angular velocity ``log(R+ R-^T) / 2h`` (SciPy), per joint value;
    ``"local"`` rotated into the frame; ``"world"`` the velocity of the point
    at the world origin, ``v_o - w x p``."""
    k = model.names.index(name)
    T = model.poses(q)[k]
    J = np.zeros((6, model.nq))
    for i in range(model.nq):
        dq = np.zeros(model.nq)
        dq[i] = h
        Tp, Tm = model.poses(q + dq)[k], model.poses(q - dq)[k]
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


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 1e-4, 0.3, 2.0, 2 * np.pi / 3 - 1e-9,
                                   2 * np.pi / 3 + 1e-9, 3.0, np.pi - 1e-7, np.pi])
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
