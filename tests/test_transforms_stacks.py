"""ninpos.transforms on stacks, and the helpers about_axis, orthonormalize,
compose, invert and from_scipy (docs/design.md, "Transform helpers").

Every result is checked against an independent implementation: SciPy's
Rotation / RigidTransform, NumPy's SVD and inverse, or a loop of single
calls (which test_transforms.py checks against SciPy).
"""

import functools
import itertools
import warnings

import numpy as np
import pytest
import scipy
import scipy.spatial.transform as sst
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

import ninpos.transforms as tr

assert_close = functools.partial(assert_allclose, rtol=0, atol=1e-12)
HYP = settings(max_examples=60, deadline=None)

SEQS3 = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] != p[2]]
ALL_SEQS3 = SEQS3 + [s.upper() for s in SEQS3]
SEQS12 = ["x", "y", "z", "X", "Z", "xy", "zx", "YZ", "XZ"]

#: RigidTransform appeared in SciPy 1.16; older SciPy (the newest for Python
#: 3.10 is 1.15) has none to compare with.
RigidTransform = getattr(sst, "RigidTransform", None)
needs_rigid_transform = pytest.mark.skipif(
    RigidTransform is None, reason=f"SciPy {scipy.__version__} has no RigidTransform")

RNG = np.random.default_rng(7)


def stacked(mats, ts=None):
    n = len(mats)
    out = np.zeros((n, 4, 4))
    out[:, :3, :3] = mats
    out[:, :3, 3] = 0.0 if ts is None else ts
    out[:, 3, 3] = 1.0
    return out


def rotvecs_near_pi(n, rng):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.pi - rng.choice([0.0, 1e-12, 1e-9, 1e-6, 1e-3], size=n)
    return axis * angle[:, None]


sizes = st.integers(0, 6)
unit = st.floats(-1, 1, allow_subnormal=False)
wide = st.floats(-7, 7, allow_subnormal=False)
finite = st.floats(-1e3, 1e3, allow_subnormal=False)


def stack_of(width, elements):
    return sizes.flatmap(lambda n: arrays(np.float64, (n, width), elements=elements))


# --------------------------------------------------------------------------- #
# Builders on stacks, against SciPy
# --------------------------------------------------------------------------- #


@HYP
@given(v=stack_of(3, wide), data=st.data())
def test_from_rotvec_stack_matches_scipy(v, data):
    t = data.draw(arrays(np.float64, (len(v), 3), elements=finite))
    expected = stacked(Rotation.from_rotvec(v).as_matrix().reshape(-1, 3, 3), t)
    assert_close(tr.from_rotvec(v, t), expected)


def test_from_rotvec_near_pi_and_small_angles_match_scipy():
    v = np.concatenate([rotvecs_near_pi(200, RNG), 1e-5 * RNG.normal(size=(50, 3)),
                        np.zeros((1, 3))])
    assert_close(tr.from_rotvec(v), stacked(Rotation.from_rotvec(v).as_matrix()))


@HYP
@given(q=stack_of(4, unit).filter(lambda q: np.all(np.linalg.norm(q, axis=1) > 1e-6)),
       scalar_first=st.booleans())
def test_from_quaternion_stack_matches_scipy(q, scalar_first):
    expected = Rotation.from_quat(q, scalar_first=scalar_first).as_matrix().reshape(-1, 3, 3)
    assert_close(tr.from_quaternion(q, scalar_first=scalar_first), stacked(expected))


def test_from_quaternion_sign_does_not_matter():
    q = RNG.normal(size=(20, 4))
    assert_close(tr.from_quaternion(q), tr.from_quaternion(-q))


@pytest.mark.parametrize("seq", ALL_SEQS3)
@pytest.mark.parametrize("degrees", [False, True])
def test_from_euler_stack_matches_scipy(seq, degrees):
    angles = RNG.uniform(-7, 7, size=(40, 3))
    angles[:5, 1] = [0.0, np.pi / 2, -np.pi / 2, np.pi, 1e-9]  # gimbal lock
    if degrees:
        angles = np.rad2deg(angles)
    expected = Rotation.from_euler(seq, angles, degrees=degrees).as_matrix()
    assert_close(tr.from_euler(seq, angles, degrees=degrees), stacked(expected))


@pytest.mark.parametrize("seq", SEQS12)
def test_from_euler_short_sequence_stacks_match_scipy(seq):
    k = len(seq)
    angles = RNG.uniform(-4, 4, size=(9, k))
    # Compared one rotation at a time with (k,) angles, or a scalar for k = 1:
    # what SciPy makes of (1,) and (N,) changed between 1.15 and 1.17.
    expected = np.array([
        Rotation.from_euler(seq, a[0] if k == 1 else a).as_matrix() for a in angles])
    assert_close(tr.from_euler(seq, angles), stacked(expected))
    if k == 1:
        assert_close(tr.from_euler(seq, angles[:, 0]), stacked(expected))


def test_one_letter_sequence_shapes_do_not_depend_on_scipy():
    assert tr.from_euler("x", 0.5).shape == (4, 4)
    assert tr.from_euler("x", np.float64(0.5)).shape == (4, 4)
    assert tr.from_euler("x", [0.5]).shape == (4, 4)
    assert tr.from_euler("x", np.array([0.5])).shape == (4, 4)
    assert tr.from_euler("x", [0.5, 1.0]).shape == (2, 4, 4)
    assert tr.from_euler("x", [[0.5]]).shape == (1, 4, 4)
    assert tr.from_euler("x", np.zeros((3, 1))).shape == (3, 4, 4)
    assert tr.from_euler("x", np.zeros(0)).shape == (0, 4, 4)
    assert_array_equal(tr.from_euler("x", [0.5]), tr.from_euler("x", 0.5))


@HYP
@given(mats=sizes.flatmap(lambda n: st.just(Rotation.random(n, random_state=n).as_matrix())
                          if n else st.just(np.zeros((0, 3, 3)))),
       t=arrays(np.float64, 3, elements=finite))
def test_from_rotation_stack_embeds_matrices(mats, t):
    out = tr.from_rotation(mats, t)
    assert_array_equal(out, stacked(mats, np.broadcast_to(t, (len(mats), 3))))


def test_from_rotation_and_readers_accept_rotation_of_n():
    rot = Rotation.random(7, random_state=3)
    mats = rot.as_matrix()
    assert_array_equal(tr.from_rotation(rot), stacked(mats))
    assert_array_equal(tr.from_scipy(rot), stacked(mats))
    assert_close(tr.as_rotvec(rot), rot.as_rotvec())
    assert_close(tr.as_quaternion(rot), Rotation.from_matrix(mats).as_quat())
    assert_array_equal(tr.rotation_part(rot), mats)
    assert_array_equal(tr.translation_part(rot), np.zeros((7, 3)))


@needs_rigid_transform
def test_from_scipy_rigid_transform_single_and_stack():
    rot = Rotation.random(5, random_state=4)
    t = RNG.normal(size=(5, 3))
    rigid = RigidTransform.from_components(t, rot)
    assert_close(tr.from_scipy(rigid), rigid.as_matrix())
    assert_close(tr.from_scipy(rigid[2]), rigid[2].as_matrix())
    assert tr.from_scipy(rigid[2]).shape == (4, 4)
    assert_close(tr.as_euler(rigid, "zyx"), rot.as_euler("zyx"))


def test_from_scipy_single_rotation_and_bad_input():
    rot = Rotation.from_rotvec([0.1, 0.2, 0.3])
    assert_array_equal(tr.from_scipy(rot), stacked(rot.as_matrix()[None])[0])
    with pytest.raises(TypeError, match="obj must be a SciPy Rotation or RigidTransform"):
        tr.from_scipy(np.eye(4))

    class Bad:
        def as_matrix(self):
            return np.full((4, 4), 2.0)

    with pytest.raises(ValueError, match=r"obj.as_matrix\(\) is not homogeneous"):
        tr.from_scipy(Bad())


@HYP
@given(axis=arrays(np.float64, 3, elements=unit).filter(lambda a: np.linalg.norm(a) > 1e-3),
       angles=sizes.flatmap(lambda n: arrays(np.float64, n, elements=wide)))
def test_about_axis_matches_scipy_rotvec(axis, angles):
    unit_axis = axis / np.linalg.norm(axis)
    expected = Rotation.from_rotvec(angles[:, None] * unit_axis).as_matrix().reshape(-1, 3, 3)
    assert_close(tr.about_axis(axis, angles), stacked(expected))
    for i, a in enumerate(angles):
        assert_close(tr.about_axis(axis, float(a)), stacked(expected[i:i + 1])[0])


def test_about_axis_translation_and_zero_axis():
    out = tr.about_axis([0, 0, 1], [0.0, np.pi / 2], t=[[1, 2, 3], [4, 5, 6]])
    assert_array_equal(out[:, :3, 3], [[1, 2, 3], [4, 5, 6]])
    assert_close(out[1, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="axis has zero norm"):
        tr.about_axis([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="axis contains NaN or inf"):
        tr.about_axis([0, np.nan, 1], 1.0)
    with pytest.raises(ValueError, match="angle contains NaN or inf"):
        tr.about_axis([0, 0, 1], [0.0, np.inf])


@HYP
@given(t=stack_of(3, finite))
def test_translation_stack(t):
    out = tr.translation(t)
    expected = np.broadcast_to(np.eye(4), (len(t), 4, 4)).copy()
    expected[:, :3, 3] = t
    assert_array_equal(out, expected)


# --------------------------------------------------------------------------- #
# Readers on stacks, against SciPy
# --------------------------------------------------------------------------- #

READ_ROTS = np.concatenate([
    Rotation.random(100, random_state=5).as_matrix(),
    Rotation.from_rotvec(rotvecs_near_pi(60, np.random.default_rng(8))).as_matrix(),
    Rotation.from_rotvec(1e-5 * RNG.normal(size=(10, 3))).as_matrix(),
    Rotation.from_rotvec([[0, 0, 0], [np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi]]).as_matrix(),
])
READ_TFS = stacked(READ_ROTS, RNG.normal(size=(len(READ_ROTS), 3)))


@pytest.mark.parametrize("scalar_first", [False, True])
def test_as_quaternion_stack_matches_scipy_sign_included(scalar_first):
    expected = Rotation.from_matrix(READ_ROTS).as_quat(scalar_first=scalar_first)
    assert_close(tr.as_quaternion(READ_TFS, scalar_first=scalar_first), expected)


def test_as_rotvec_stack_matches_scipy_near_pi():
    assert_close(tr.as_rotvec(READ_TFS), Rotation.from_matrix(READ_ROTS).as_rotvec())


@pytest.mark.parametrize("seq", ALL_SEQS3)
def test_as_euler_stack_matches_scipy(seq):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the half turns are at gimbal lock for some seqs
        expected = Rotation.from_matrix(READ_ROTS).as_euler(seq)
        got = tr.as_euler(READ_TFS, seq)
    assert_close(got, expected)


@pytest.mark.parametrize("seq", ["xyz", "ZYX", "zxz", "XZX"])
def test_as_euler_stack_gimbal_lock_warns_once_like_scipy(seq):
    middle = 0.0 if seq[0] == seq[2] else np.pi / 2
    angles = RNG.uniform(-3, 3, size=(6, 3))
    angles[::2, 1] = middle
    mats = Rotation.from_euler(seq, angles).as_matrix()
    with warnings.catch_warnings(record=True) as theirs:
        warnings.simplefilter("always")
        expected = Rotation.from_matrix(mats).as_euler(seq)
    with warnings.catch_warnings(record=True) as ours:
        warnings.simplefilter("always")
        got = tr.as_euler(stacked(mats), seq)
    assert_close(got, expected)
    # SciPy 1.17 warns once per call, 1.15 once per locked item; ninpos once
    # per call, with SciPy's message.
    assert theirs and {str(w.message) for w in theirs} == {str(w.message) for w in ours}
    assert len(ours) == 1 and "Gimbal lock" in str(ours[0].message)
    assert ours[0].filename == __file__   # points at the caller


def test_rotation_and_translation_parts_of_stacks():
    assert_array_equal(tr.rotation_part(READ_TFS), READ_TFS[:, :3, :3])
    assert_array_equal(tr.translation_part(READ_TFS), READ_TFS[:, :3, 3])
    planar = np.zeros((3, 3, 3))
    planar[:, :2, :2] = [[1, 0], [0, 1]]
    planar[:, :2, 2] = [[1, 2], [3, 4], [5, 6]]
    planar[:, 2, 2] = 1.0
    assert_array_equal(tr.translation_part(planar), [[1, 2], [3, 4], [5, 6]])
    assert tr.rotation_part(planar).shape == (3, 2, 2)


# --------------------------------------------------------------------------- #
# Stacks equal loops of single calls; N = 0
# --------------------------------------------------------------------------- #

N = 9
Q = RNG.normal(size=(N, 4))
V = np.concatenate([RNG.normal(size=(N - 3, 3)), rotvecs_near_pi(3, RNG)])
E = RNG.uniform(-4, 4, size=(N, 3))
T = RNG.normal(size=(N, 3))
M = Rotation.random(N, random_state=9).as_matrix()
TF = stacked(M, T)
AFFINE = TF.copy()
AFFINE[:, :3, :3] *= RNG.uniform(0.5, 2.0, size=(N, 1, 3))

STACK_CALLS = {
    "translation": (lambda s: tr.translation(T[s]), N),
    "from_rotvec": (lambda s: tr.from_rotvec(V[s], T[s]), N),
    "from_quaternion": (lambda s: tr.from_quaternion(Q[s], T[s]), N),
    "from_quaternion_sf": (lambda s: tr.from_quaternion(Q[s], T[s], scalar_first=True), N),
    "from_euler": (lambda s: tr.from_euler("zYx".lower(), E[s], T[s], degrees=True), N),
    "from_euler_intrinsic": (lambda s: tr.from_euler("ZXZ", E[s], T[s]), N),
    "from_euler_one": (lambda s: tr.from_euler("y", E[s, 0], T[s]), N),
    "from_rotation": (lambda s: tr.from_rotation(M[s], T[s]), N),
    "about_axis": (lambda s: tr.about_axis([1, 2, 3], E[s, 0], T[s]), N),
    "as_quaternion": (lambda s: tr.as_quaternion(TF[s]), N),
    "as_rotvec": (lambda s: tr.as_rotvec(TF[s]), N),
    "as_euler": (lambda s: tr.as_euler(TF[s], "xzy", degrees=True), N),
    "rotation_part": (lambda s: tr.rotation_part(TF[s]), N),
    "translation_part": (lambda s: tr.translation_part(TF[s]), N),
    "orthonormalize": (lambda s: tr.orthonormalize(AFFINE[s]), N),
    "invert_rigid": (lambda s: tr.invert(TF[s]), N),
    "invert_affine": (lambda s: tr.invert(AFFINE[s]), N),
    "compose": (lambda s: tr.compose(TF[s], AFFINE[s], TF[0]), N),
}


@pytest.mark.parametrize("name", list(STACK_CALLS))
def test_stack_equals_loop_of_single_calls(name):
    call, n = STACK_CALLS[name]
    stack = call(slice(None))
    assert stack.shape[0] == n
    for i in range(n):
        single = call(i)
        assert single.shape == stack.shape[1:]
        assert_array_equal(stack[i], single)


@pytest.mark.parametrize("name", list(STACK_CALLS))
def test_empty_stack(name):
    call, _ = STACK_CALLS[name]
    out = call(slice(0, 0))
    assert out.shape[0] == 0 and out.dtype == np.float64
    assert out.shape[1:] == call(0).shape


# --------------------------------------------------------------------------- #
# Broadcasting translations
# --------------------------------------------------------------------------- #


def test_translation_broadcasts_against_rotations():
    one_rot = tr.from_rotvec(V[0], T)                 # one rotation, N translations
    assert one_rot.shape == (N, 4, 4)
    assert_array_equal(one_rot[:, :3, :3], np.broadcast_to(tr.from_rotvec(V[0])[:3, :3],
                                                           (N, 3, 3)))
    assert_array_equal(one_rot[:, :3, 3], T)
    one_t = tr.from_quaternion(Q, T[0])               # N rotations, one translation
    assert_array_equal(one_t[:, :3, 3], np.broadcast_to(T[0], (N, 3)))
    assert tr.from_rotvec(V[:1], T).shape == (N, 4, 4)   # a stack of one broadcasts
    assert tr.from_rotvec(V, T[:1]).shape == (N, 4, 4)


@pytest.mark.parametrize(
    "call",
    [
        lambda: tr.from_rotvec(V, T[:4]),
        lambda: tr.from_quaternion(Q[:2], T[:3]),
        lambda: tr.from_euler("xyz", E[:5], T),
        lambda: tr.from_euler("x", E[:5, 0], T),
        lambda: tr.from_rotation(M[:2], T),
        lambda: tr.about_axis([0, 0, 1], E[:2, 0], T),
        lambda: tr.compose(TF[:2], TF[:3]),
        lambda: tr.compose(TF, TF[0], TF[:2]),
    ],
)
def test_stacks_that_do_not_broadcast_raise(call):
    with pytest.raises(ValueError, match="do not broadcast"):
        call()


# --------------------------------------------------------------------------- #
# orthonormalize, invert, compose
# --------------------------------------------------------------------------- #


def svd_nearest_rotation(a):
    u, _, vt = np.linalg.svd(a)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


@pytest.mark.parametrize("noise", [0.0, 1e-9, 1e-3, 0.1, 0.5])
def test_orthonormalize_matches_numpy_svd(noise):
    rng = np.random.default_rng(11)
    mats = Rotation.random(50, random_state=11).as_matrix() + noise * rng.normal(size=(50, 3, 3))
    tfs = stacked(mats, rng.normal(size=(50, 3)))
    out = tr.orthonormalize(tfs)
    assert_close(out[:, :3, :3], svd_nearest_rotation(mats))
    assert_array_equal(out[:, :3, 3], tfs[:, :3, 3])
    assert_array_equal(out[:, 3], np.broadcast_to([0.0, 0, 0, 1], (50, 4)))
    # The result is a rotation: the strict readers accept it.
    tr.as_quaternion(out)


def test_orthonormalize_of_reflection_and_printed_matrix():
    # Distinct singular values, so that the nearest rotation is unique.
    refl = np.diag([1.0, 1.0, -1.0, 1.0]) @ tr.from_rotvec([0.3, 0.2, 0.1])
    refl = refl @ np.diag([3.0, 2.0, 1.0, 1.0])
    assert_close(tr.orthonormalize(refl)[:3, :3], svd_nearest_rotation(refl[:3, :3]))
    printed = np.round(tr.from_rotvec([0.3, -0.2, 0.5], [1, 2, 3]), 3)
    with pytest.raises(ValueError, match="transforms.orthonormalize"):
        tr.as_quaternion(printed)
    assert_close(tr.orthonormalize(printed)[:3, :3], svd_nearest_rotation(printed[:3, :3]))


def test_not_orthonormal_message_gives_deviation_and_names_orthonormalize():
    bad = np.eye(4)
    bad[0, 0] = 1.001
    match = (r"^rotation part of tf is not a rotation: not orthonormal "
             r"\(max \|R\^T R - I\| = 0.002 > 1e-06\); transforms.orthonormalize")
    with pytest.raises(ValueError, match=match):
        tr.as_rotvec(bad)


def test_invert_rigid_is_transposition():
    out = tr.invert(TF)
    expected = stacked(np.swapaxes(M, 1, 2), -np.einsum("nji,nj->ni", M, T))
    assert_close(out, expected)
    assert_close(out @ TF, np.broadcast_to(np.eye(4), (N, 4, 4)))


def test_invert_affine_matches_numpy():
    assert_close(tr.invert(AFFINE), np.linalg.inv(AFFINE))
    # Rigid to within 1e-6 still counts as rigid (transposition), beyond not.
    near = TF[0].copy()
    near[:3, :3] *= 1 + 1e-7
    assert_array_equal(tr.invert(near)[:3, :3], near[:3, :3].T)
    far = TF[0].copy()
    far[:3, :3] *= 1 + 1e-4
    assert_close(tr.invert(far), np.linalg.inv(far))
    reflection = np.diag([1.0, -1.0, 1.0, 1.0])
    assert_close(tr.invert(reflection), reflection)


def test_invert_singular_raises():
    with pytest.raises(ValueError, match="^tf is singular; it has no inverse"):
        tr.invert(np.diag([1.0, 0.0, 1.0, 1.0]))
    stack = np.array([np.eye(4), np.eye(4), np.eye(4)])
    stack[2, :2, :2] = [[1.0, 2.0], [2.0, 4.0]]      # rank 2
    with pytest.raises(ValueError, match=r"^tf\[2\] is singular"):
        tr.invert(stack)


def test_compose_matches_numpy_products():
    assert_close(tr.compose(TF, AFFINE, TF[::-1]), TF @ AFFINE @ TF[::-1])
    assert_close(tr.compose(TF[0], AFFINE), TF[0] @ AFFINE)
    assert_close(tr.compose(TF[0], AFFINE[1]), TF[0] @ AFFINE[1])
    assert_array_equal(tr.compose(TF[3]), TF[3])
    assert not np.shares_memory(tr.compose(TF[3]), TF)
    assert tr.compose(TF[:1], TF).shape == (N, 4, 4)
    with pytest.raises(TypeError, match="at least one transform"):
        tr.compose()


# --------------------------------------------------------------------------- #
# Bad items of stacks are named
# --------------------------------------------------------------------------- #


def test_bad_items_of_stacks_are_named():
    q = Q.copy()
    q[3] = 0.0
    with pytest.raises(ValueError, match=r"^q\[3\] has zero norm"):
        tr.from_quaternion(q)
    m = M.copy()
    m[4] *= 2.0
    with pytest.raises(ValueError, match=r"^R\[4\] is not a rotation: not orthonormal"):
        tr.from_rotation(m)
    tfs = TF.copy()
    tfs[5, 3, 0] = 1.0
    with pytest.raises(ValueError, match=r"^tf\[5\] is not homogeneous"):
        tr.as_rotvec(tfs)
    tfs = TF.copy()
    tfs[6, :3, :3] = -tfs[6, :3, :3]
    with pytest.raises(ValueError, match=r"^rotation part of tf\[6\] is not a rotation: determ"):
        tr.as_euler(tfs, "xyz")
    v = V.copy()
    v[2, 1] = np.nan
    with pytest.raises(ValueError, match="^v contains NaN or inf"):
        tr.from_rotvec(v)


# --------------------------------------------------------------------------- #
# The benchmark tables compare like with like
# --------------------------------------------------------------------------- #


def test_benchmark_peers_agree_with_ninpos(monkeypatch):
    """Every peer of benchmarks/transforms.py computes what ninpos computes
    (tiny sizes; this checks the comparison, not the speed)."""
    import importlib
    import os

    monkeypatch.setenv("NINPOS_BENCH_MODE", "tiny")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    monkeypatch.syspath_prepend(root)
    cases = importlib.reload(importlib.import_module("benchmarks.cases"))
    mod = importlib.reload(importlib.import_module("benchmarks.transforms"))
    checked = 0
    for op, (fn, _label, sizes) in mod.OPERATIONS.items():
        for size in sizes:
            impls = fn(size)
            ref = np.asarray(impls["ninpos"].result(), dtype=float)
            for name, case in impls.items():
                if isinstance(case, cases.Skip):
                    continue
                got = np.asarray(case.result(), dtype=float)
                assert got.shape == ref.shape, (op, size, name)
                assert_allclose(got, ref, rtol=0, atol=1e-9, err_msg=f"{op} {size} {name}")
                checked += 1
    assert checked >= 60
