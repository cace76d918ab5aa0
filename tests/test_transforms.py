"""Tests for ninpos.transforms, cross-checked against scipy.spatial.transform.Rotation."""

import doctest
import functools
import inspect
import itertools
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

import ninpos.transforms as tr

# --------------------------------------------------------------------------- #
# Shared data
# --------------------------------------------------------------------------- #

# Absolute tolerance only: NumPy's default rtol=1e-7 would hide real differences.
assert_close = functools.partial(assert_allclose, rtol=0, atol=1e-12)

AXES_SEQS = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] != p[2]]
EXTRINSIC_SEQS = AXES_SEQS
INTRINSIC_SEQS = [s.upper() for s in AXES_SEQS]
ALL_SEQS = EXTRINSIC_SEQS + INTRINSIC_SEQS  # 12 sequences x {extrinsic, intrinsic}
SYMMETRIC_SEQS = [s for s in ALL_SEQS if s[0] == s[2]]

RNG = np.random.default_rng(20240601)
SEEDED_QUATS = RNG.normal(size=(64, 4))
SEEDED_ROTVECS = np.concatenate(
    [RNG.normal(size=(32, 3)), 1e-4 * RNG.normal(size=(16, 3)), 3.0 * RNG.normal(size=(16, 3))]
)
SEEDED_EULER_RAD = RNG.uniform(-2 * np.pi, 2 * np.pi, size=(64, 3))
SEEDED_EULER_DEG = np.rad2deg(SEEDED_EULER_RAD)
SEEDED_TRANSLATIONS = RNG.normal(scale=10.0, size=(64, 3))
SEEDED_MATRICES = Rotation.from_quat(SEEDED_QUATS).as_matrix()

# Rotations with exact or tied matrix entries: identity, half turns, quarter turns.
SPECIAL_ROTVECS = [
    [0.0, 0.0, 0.0],
    [np.pi, 0.0, 0.0],
    [0.0, np.pi, 0.0],
    [0.0, 0.0, np.pi],
    np.pi * np.array([1.0, 1.0, 0.0]) / np.sqrt(2),
    np.pi * np.array([1.0, -1.0, 1.0]) / np.sqrt(3),
    2 * np.pi / 3 * np.array([1.0, 1.0, 1.0]) / np.sqrt(3),
    [np.pi / 2, 0.0, 0.0],
    [0.0, -np.pi / 2, 0.0],
    [1e-9, 0.0, 0.0],
]
SPECIAL_MATRICES = Rotation.from_rotvec(SPECIAL_ROTVECS).as_matrix()
READER_MATRICES = np.concatenate([SEEDED_MATRICES, SPECIAL_MATRICES])


def homogeneous(mat, t=(0.0, 0.0, 0.0)):
    out = np.eye(4)
    out[:3, :3] = mat
    out[:3, 3] = t
    return out


def angle_diff(a, b):
    """Elementwise difference of angles (radians), wrapped into [-pi, pi]."""
    return np.abs((np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi)


def scipy_euler(mat, seq, degrees=False):
    """SciPy's angles and whether it warned about gimbal lock."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        angles = Rotation.from_matrix(mat).as_euler(seq, degrees=degrees)
    return angles, any("Gimbal lock" in str(w.message) for w in caught)


def ours_euler(tf, seq, degrees=False):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        angles = tr.as_euler(tf, seq, degrees=degrees)
    return angles, any("Gimbal lock" in str(w.message) for w in caught)


# Hypothesis strategies
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, allow_subnormal=False)
translations = arrays(np.float64, 3, elements=finite)
quaternions = arrays(np.float64, 4, elements=st.floats(-1, 1, allow_subnormal=False)).filter(
    lambda q: np.linalg.norm(q) > 1e-6
)
rotvecs = arrays(np.float64, 3, elements=st.floats(-7, 7, allow_subnormal=False))
euler_angles = arrays(np.float64, 3, elements=st.floats(-7, 7, allow_subnormal=False))
rotation_matrices = quaternions.map(lambda q: Rotation.from_quat(q).as_matrix())
HYP = settings(max_examples=150, deadline=None)


# --------------------------------------------------------------------------- #
# Convention and documentation
# --------------------------------------------------------------------------- #


def test_doctests_pass():
    result = doctest.testmod(tr, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0


def test_transform_maps_child_coordinates_into_parent():
    rz90 = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    tf = tr.from_rotation(rz90, [10.0, 0.0, 0.0])
    # The child's x axis is the parent's y axis; the child origin sits at t.
    assert_close(tf @ [1.0, 0.0, 0.0, 1.0], [10.0, 1.0, 0.0, 1.0])
    assert_close(tf @ [0.0, 0.0, 0.0, 1.0], [10.0, 0.0, 0.0, 1.0])


def test_module_docstring_documents_layout_and_convention():
    doc = tr.__doc__
    assert "p_parent = T @ p_child" in doc
    assert "[ R  | t ]" in doc and "[ 0 0 0 | 1 ]" in doc


@pytest.mark.parametrize("name", tr.__all__)
def test_every_public_function_has_examples(name):
    # cleandoc: Python 3.13 strips docstring indentation at compile time,
    # Cython and older Pythons keep it.
    doc = inspect.cleandoc(getattr(tr, name).__doc__)
    assert "\nParameters\n----------\n" in doc and "\nReturns\n-------\n" in doc
    assert "\nExamples\n--------\n>>> " in doc


# --------------------------------------------------------------------------- #
# Builders
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("t", [[0, 0, 0], [1, 2, 3], [-1.5, 1e-9, 1e9]])
def test_translation_is_pure_translation(t):
    tf = tr.translation(t)
    expected = np.eye(4)
    expected[:3, 3] = t
    assert tf.dtype == np.float64
    assert_array_equal(tf, expected)


@pytest.mark.parametrize("index", range(0, 64, 8))
def test_from_rotation_embeds_matrix_and_translation(index):
    mat, t = SEEDED_MATRICES[index], SEEDED_TRANSLATIONS[index]
    assert_array_equal(tr.from_rotation(mat, t), homogeneous(mat, t))
    assert_array_equal(tr.from_rotation(mat), homogeneous(mat))


def test_from_rotation_keeps_values_without_reorthonormalising():
    mat = SEEDED_MATRICES[0] + 2e-7 * np.array([[1, 0, 0], [0, -1, 0], [0, 0, 0]])
    assert_array_equal(tr.from_rotation(mat)[:3, :3], mat)


@pytest.mark.parametrize("index", range(0, 64, 8))
def test_from_rotation_accepts_rotation_object(index):
    rot = Rotation.from_quat(SEEDED_QUATS[index])
    t = SEEDED_TRANSLATIONS[index]
    assert_array_equal(tr.from_rotation(rot, t), homogeneous(rot.as_matrix(), t))


@pytest.mark.parametrize("scalar_first", [False, True])
def test_from_quaternion_matches_scipy_seeded(scalar_first):
    for q, t in zip(SEEDED_QUATS, SEEDED_TRANSLATIONS, strict=True):
        expected = Rotation.from_quat(q, scalar_first=scalar_first).as_matrix()
        got = tr.from_quaternion(q, t, scalar_first=scalar_first)
        assert_close(got, homogeneous(expected, t), atol=1e-14)


@HYP
@given(q=quaternions, t=translations, scalar_first=st.booleans())
def test_from_quaternion_matches_scipy_random(q, t, scalar_first):
    expected = Rotation.from_quat(q, scalar_first=scalar_first).as_matrix()
    got = tr.from_quaternion(q, t, scalar_first=scalar_first)
    assert_close(got, homogeneous(expected, t), atol=1e-14)


def test_from_quaternion_scalar_first_reorders_components():
    q_last = SEEDED_QUATS[3]
    q_first = np.roll(q_last, 1)
    assert_close(
        tr.from_quaternion(q_first, scalar_first=True), tr.from_quaternion(q_last), atol=1e-15
    )
    assert not np.allclose(tr.from_quaternion(q_first), tr.from_quaternion(q_last))


@pytest.mark.parametrize("scale", [1e-3, 0.5, 7.0, 1e6])
def test_from_quaternion_normalises_non_unit_input(scale):
    q = SEEDED_QUATS[5] / np.linalg.norm(SEEDED_QUATS[5])
    assert_close(tr.from_quaternion(scale * q), tr.from_quaternion(q), atol=1e-14)


def test_from_rotvec_matches_scipy_seeded():
    for v, t in zip(SEEDED_ROTVECS, SEEDED_TRANSLATIONS, strict=True):
        expected = homogeneous(Rotation.from_rotvec(v).as_matrix(), t)
        assert_close(tr.from_rotvec(v, t), expected, atol=1e-14)


@HYP
@given(v=rotvecs, t=translations)
def test_from_rotvec_matches_scipy_random(v, t):
    expected = homogeneous(Rotation.from_rotvec(v).as_matrix(), t)
    assert_close(tr.from_rotvec(v, t), expected, atol=1e-14)


@pytest.mark.parametrize("degrees", [False, True])
@pytest.mark.parametrize("seq", ALL_SEQS)
def test_from_euler_matches_scipy_seeded(seq, degrees):
    angle_sets = SEEDED_EULER_DEG if degrees else SEEDED_EULER_RAD
    for angles, t in zip(angle_sets, SEEDED_TRANSLATIONS, strict=True):
        expected = homogeneous(Rotation.from_euler(seq, angles, degrees=degrees).as_matrix(), t)
        got = tr.from_euler(seq, angles, t, degrees=degrees)
        assert_close(got, expected, atol=1e-14)


@HYP
@given(seq=st.sampled_from(ALL_SEQS), angles=euler_angles, degrees=st.booleans())
def test_from_euler_matches_scipy_random(seq, angles, degrees):
    angles = np.rad2deg(angles) if degrees else angles
    expected = Rotation.from_euler(seq, angles, degrees=degrees).as_matrix()
    assert_close(tr.from_euler(seq, angles, degrees=degrees)[:3, :3], expected, atol=1e-14)


@pytest.mark.parametrize("seq", ["x", "Y", "zx", "XZ", "yz"])
def test_from_euler_shorter_sequences_match_scipy(seq):
    angles = SEEDED_EULER_RAD[0, : len(seq)]
    # A scalar for one axis: SciPy 1.15 makes a stack of one of a (1,) angle.
    expected = Rotation.from_euler(seq, angles[0] if len(seq) == 1 else angles).as_matrix()
    assert_close(tr.from_euler(seq, angles)[:3, :3], expected, atol=1e-14)


def test_from_euler_single_axis_accepts_scalar_angle():
    expected = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    assert_close(tr.from_euler("z", 30, degrees=True)[:3, :3], expected, atol=1e-15)


def test_from_euler_intrinsic_differs_from_extrinsic():
    angles = SEEDED_EULER_RAD[1]
    assert not np.allclose(tr.from_euler("xyz", angles), tr.from_euler("XYZ", angles))
    assert_close(tr.from_euler("xyz", angles), tr.from_euler("ZYX", angles[::-1]), atol=1e-14)


# --------------------------------------------------------------------------- #
# Readers
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("scalar_first", [False, True])
def test_as_quaternion_matches_scipy_seeded(scalar_first):
    for mat in READER_MATRICES:
        expected = Rotation.from_matrix(mat).as_quat(scalar_first=scalar_first)
        got = tr.as_quaternion(homogeneous(mat, [1.0, 2.0, 3.0]), scalar_first=scalar_first)
        assert_close(got, expected, atol=1e-15)


@HYP
@given(mat=rotation_matrices, t=translations, scalar_first=st.booleans())
def test_as_quaternion_matches_scipy_random(mat, t, scalar_first):
    expected = Rotation.from_matrix(mat).as_quat(scalar_first=scalar_first)
    got = tr.as_quaternion(homogeneous(mat, t), scalar_first=scalar_first)
    assert_close(got, expected, atol=1e-15)


def test_as_quaternion_matches_scipy_for_slightly_non_orthogonal_rotation():
    # Within the 1e-6 tolerance but not orthogonal to 1e-12: SciPy projects first.
    mat = SEEDED_MATRICES[2] + 1e-8 * np.arange(9.0).reshape(3, 3)
    assert_close(
        tr.as_quaternion(homogeneous(mat)), Rotation.from_matrix(mat).as_quat(), atol=1e-15
    )


def test_as_rotvec_matches_scipy_seeded():
    for mat in READER_MATRICES:
        expected = Rotation.from_matrix(mat).as_rotvec()
        assert_close(tr.as_rotvec(homogeneous(mat)), expected, atol=1e-14)


@HYP
@given(mat=rotation_matrices, t=translations)
def test_as_rotvec_matches_scipy_random(mat, t):
    expected = Rotation.from_matrix(mat).as_rotvec()
    assert_close(tr.as_rotvec(homogeneous(mat, t)), expected, atol=1e-14)


@pytest.mark.parametrize("degrees", [False, True])
@pytest.mark.parametrize("seq", ALL_SEQS)
def test_as_euler_matches_scipy_seeded(seq, degrees):
    for mat in READER_MATRICES:
        expected, scipy_warned = scipy_euler(mat, seq, degrees=degrees)
        got, warned = ours_euler(homogeneous(mat), seq, degrees=degrees)
        assert warned == scipy_warned
        assert_close(got, expected, atol=1e-12)


@HYP
@given(mat=rotation_matrices, seq=st.sampled_from(ALL_SEQS))
def test_as_euler_matches_scipy_random(mat, seq):
    expected, scipy_warned = scipy_euler(mat, seq)
    got, warned = ours_euler(homogeneous(mat), seq)
    assert warned == scipy_warned
    assert np.all(angle_diff(got, expected) <= 1e-9)


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_as_euler_angle_ranges_match_scipy(seq):
    middle_lo, middle_hi = (0.0, np.pi) if seq in SYMMETRIC_SEQS else (-np.pi / 2, np.pi / 2)
    for mat in SEEDED_MATRICES:
        angles = tr.as_euler(homogeneous(mat), seq)
        assert np.all(np.abs(angles[[0, 2]]) <= np.pi)
        assert middle_lo <= angles[1] <= middle_hi


def _gimbal_cases():
    for seq in ALL_SEQS:
        singular = [0.0, np.pi] if seq in SYMMETRIC_SEQS else [np.pi / 2, -np.pi / 2]
        for middle in singular:
            yield pytest.param(seq, middle, id=f"{seq}-{middle:+.3f}")


@pytest.mark.parametrize(("seq", "middle"), list(_gimbal_cases()))
def test_as_euler_gimbal_lock_warns_and_matches_scipy(seq, middle):
    mat = Rotation.from_euler(seq, [0.4, middle, -0.25]).as_matrix()
    with pytest.warns(UserWarning, match="Gimbal lock detected"):
        expected = Rotation.from_matrix(mat).as_euler(seq)
    with pytest.warns(UserWarning, match="Gimbal lock detected") as record:
        got = tr.as_euler(homogeneous(mat), seq)
    assert record[0].filename == __file__  # points at the caller
    assert_close(got, expected, atol=1e-12)
    assert got[2] == 0.0  # the third angle of the sequence, intrinsic or extrinsic
    # The angles still describe the same rotation.
    assert_close(tr.from_euler(seq, got)[:3, :3], mat, atol=1e-12)


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_as_euler_does_not_warn_away_from_gimbal_lock(seq):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr.as_euler(tr.from_euler(seq, [0.4, 1.0, -0.25]), seq)


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_as_euler_degrees_equal_converted_radians(seq):
    tf = homogeneous(SEEDED_MATRICES[7])
    assert_close(tr.as_euler(tf, seq, degrees=True), np.rad2deg(tr.as_euler(tf, seq)), atol=1e-12)


@pytest.mark.parametrize("index", range(0, 64, 8))
def test_rotation_and_translation_parts_of_spatial_transform(index):
    mat, t = SEEDED_MATRICES[index], SEEDED_TRANSLATIONS[index]
    tf = homogeneous(mat, t)
    assert_array_equal(tr.rotation_part(tf), mat)
    assert_array_equal(tr.translation_part(tf), t)


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, np.pi])
def test_rotation_and_translation_parts_of_planar_transform(theta):
    c, s = np.cos(theta), np.sin(theta)
    tf = np.array([[c, -s, 4.0], [s, c, -5.0], [0.0, 0.0, 1.0]])
    assert tr.rotation_part(tf).shape == (2, 2)
    assert_array_equal(tr.rotation_part(tf), tf[:2, :2])
    assert_array_equal(tr.translation_part(tf), [4.0, -5.0])


def test_readers_accept_rotation_objects():
    for q in SEEDED_QUATS[:16]:
        rot = Rotation.from_quat(q)
        mat = rot.as_matrix()
        assert_close(tr.as_quaternion(rot), Rotation.from_matrix(mat).as_quat(), atol=1e-15)
        # Same rotation as the object's own quaternion, up to sign.
        own = rot.as_quat()
        assert np.isclose(abs(np.dot(tr.as_quaternion(rot), own)), 1.0)
        assert_close(tr.as_rotvec(rot), rot.as_rotvec(), atol=1e-14)
        assert_close(tr.as_euler(rot, "ZYX"), rot.as_euler("ZYX"), atol=1e-12)
        assert_array_equal(tr.rotation_part(rot), mat)
        assert_array_equal(tr.translation_part(rot), np.zeros(3))


# --------------------------------------------------------------------------- #
# Round trips
# --------------------------------------------------------------------------- #


@HYP
@given(q=quaternions, t=translations, scalar_first=st.booleans())
def test_quaternion_round_trip(q, t, scalar_first):
    tf = tr.from_quaternion(q, t, scalar_first=scalar_first)
    q_back = tr.as_quaternion(tf, scalar_first=scalar_first)
    assert np.isclose(abs(np.dot(q_back, q / np.linalg.norm(q))), 1.0, atol=1e-12)
    assert_close(tr.from_quaternion(q_back, t, scalar_first=scalar_first), tf, atol=1e-14)
    assert_array_equal(tr.translation_part(tf), t)


@HYP
@given(v=rotvecs)
def test_rotvec_round_trip(v):
    tf = tr.from_rotvec(v)
    v_back = tr.as_rotvec(tf)
    assert np.linalg.norm(v_back) <= np.pi + 1e-12
    assert_close(tr.from_rotvec(v_back), tf, atol=1e-13)


@pytest.mark.parametrize("degrees", [False, True])
@pytest.mark.parametrize("seq", ALL_SEQS)
def test_euler_round_trip(seq, degrees):
    for mat, t in zip(SEEDED_MATRICES, SEEDED_TRANSLATIONS, strict=True):
        tf = homogeneous(mat, t)
        angles = tr.as_euler(tf, seq, degrees=degrees)
        assert_close(tr.from_euler(seq, angles, t, degrees=degrees), tf, atol=1e-13)


@HYP
@given(mat=rotation_matrices, t=translations)
def test_rotation_part_round_trip(mat, t):
    tf = tr.from_rotation(mat, t)
    assert_array_equal(tr.from_rotation(tr.rotation_part(tf), tr.translation_part(tf)), tf)


# --------------------------------------------------------------------------- #
# Outputs are new float64 arrays; inputs are left untouched
# --------------------------------------------------------------------------- #

_TF = homogeneous(SEEDED_MATRICES[0], SEEDED_TRANSLATIONS[0])
_PLANAR = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, 2.0], [0.0, 0.0, 1.0]])

CALLS = {
    "translation": (tr.translation, lambda: ([1.0, 2.0, 3.0],), {}),
    "from_rotation": (tr.from_rotation, lambda: (SEEDED_MATRICES[1], [1.0, 2.0, 3.0]), {}),
    "from_quaternion": (tr.from_quaternion, lambda: (SEEDED_QUATS[1], [1.0, 2.0, 3.0]), {}),
    "from_quaternion_sf": (
        tr.from_quaternion,
        lambda: (SEEDED_QUATS[1], [1.0, 2.0, 3.0]),
        {"scalar_first": True},
    ),
    "from_rotvec": (tr.from_rotvec, lambda: (SEEDED_ROTVECS[1], [1.0, 2.0, 3.0]), {}),
    "from_euler": (
        tr.from_euler,
        lambda: ("ZYX", SEEDED_EULER_DEG[1], [1.0, 2.0, 3.0]),
        {"degrees": True},
    ),
    "as_quaternion": (tr.as_quaternion, lambda: (_TF,), {}),
    "as_rotvec": (tr.as_rotvec, lambda: (_TF,), {}),
    "as_euler": (tr.as_euler, lambda: (_TF, "xyz"), {}),
    "rotation_part": (tr.rotation_part, lambda: (_TF,), {}),
    "translation_part": (tr.translation_part, lambda: (_TF,), {}),
    "rotation_part_planar": (tr.rotation_part, lambda: (_PLANAR,), {}),
    "translation_part_planar": (tr.translation_part, lambda: (_PLANAR,), {}),
    "about_axis": (tr.about_axis, lambda: ([0.0, 0.0, 1.0], 0.5, [1.0, 2.0, 3.0]), {}),
    "about_axis_stack": (tr.about_axis, lambda: ([0.0, 0.0, 1.0], [0.5, 1.0]), {}),
    "orthonormalize": (tr.orthonormalize, lambda: (_TF,), {}),
    "invert": (tr.invert, lambda: (_TF,), {}),
    "compose": (tr.compose, lambda: (_TF, _TF), {}),
    "compose_one": (tr.compose, lambda: (_TF,), {}),
    "from_rotvec_stack": (
        tr.from_rotvec,
        lambda: (SEEDED_ROTVECS[:4], SEEDED_TRANSLATIONS[:4]),
        {},
    ),
    "as_rotvec_stack": (tr.as_rotvec, lambda: (np.array([_TF, _TF]),), {}),
}


@pytest.mark.parametrize("name", list(CALLS))
def test_inputs_are_not_modified(name):
    func, make_args, kwargs = CALLS[name]
    args = [np.array(a, dtype=np.float64) if not isinstance(a, str) else a for a in make_args()]
    originals = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
    for a in args:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False  # any write attempt would raise
    func(*args, **kwargs)
    for a, original in zip(args, originals, strict=True):
        assert_array_equal(a, original)


@pytest.mark.parametrize("name", list(CALLS))
def test_outputs_are_new_float64_arrays(name):
    func, make_args, kwargs = CALLS[name]
    args = [np.array(a, dtype=np.float64) if not isinstance(a, str) else a for a in make_args()]
    out = func(*args, **kwargs)
    assert isinstance(out, np.ndarray) and out.dtype == np.float64
    assert out.flags.writeable
    for a in args:
        if isinstance(a, np.ndarray):
            assert not np.shares_memory(out, a)


@pytest.mark.parametrize("func", [tr.translation, tr.from_quaternion, tr.from_rotvec])
def test_integer_input_is_accepted(func):
    arg = [0, 0, 0, 1] if func is tr.from_quaternion else [1, 2, 3]
    assert func(np.array(arg, dtype=np.int64)).dtype == np.float64


# --------------------------------------------------------------------------- #
# Bad input
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("scalar_first", [False, True])
def test_zero_quaternion_raises(scalar_first):
    with pytest.raises(ValueError, match="q has zero norm"):
        tr.from_quaternion([0.0, 0.0, 0.0, 0.0], scalar_first=scalar_first)


NONFINITE_CASES = [
    ("t", tr.translation, lambda bad: ([1.0, bad, 3.0],)),
    ("R", tr.from_rotation, lambda bad: ([[1, 0, 0], [0, 1, 0], [0, 0, bad]],)),
    ("t", tr.from_rotation, lambda bad: (np.eye(3), [bad, 0, 0])),
    ("q", tr.from_quaternion, lambda bad: ([0, 0, bad, 1],)),
    ("t", tr.from_quaternion, lambda bad: ([0, 0, 0, 1], [0, 0, bad])),
    ("v", tr.from_rotvec, lambda bad: ([bad, 0, 0],)),
    ("t", tr.from_rotvec, lambda bad: ([0, 0, 0], [0, bad, 0])),
    ("angles", tr.from_euler, lambda bad: ("xyz", [0, bad, 0])),
    ("t", tr.from_euler, lambda bad: ("xyz", [0, 0, 0], [bad, 0, 0])),
    ("tf", tr.as_quaternion, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]),)),
    ("tf", tr.as_rotvec, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]),)),
    ("tf", tr.as_euler, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]), "xyz")),
    ("tf", tr.rotation_part, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]),)),
    ("tf", tr.translation_part, lambda bad: (np.array([[1, 0, bad], [0, 1, 0], [0, 0, 1]]),)),
    ("axis", tr.about_axis, lambda bad: ([0, bad, 1], 0.0)),
    ("angle", tr.about_axis, lambda bad: ([0, 0, 1], bad)),
    ("t", tr.about_axis, lambda bad: ([0, 0, 1], 0.0, [bad, 0, 0])),
    ("tf", tr.orthonormalize, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]),)),
    ("tf", tr.invert, lambda bad: (homogeneous(np.eye(3), [bad, 0, 0]),)),
    (r"tfs\[1\]", tr.compose, lambda bad: (np.eye(4), homogeneous(np.eye(3), [bad, 0, 0]))),
]


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(
    ("argname", "func", "make_args"),
    NONFINITE_CASES,
    ids=[f"{f.__name__}-{a}" for a, f, _ in NONFINITE_CASES],
)
def test_non_finite_input_raises(argname, func, make_args, bad):
    with pytest.raises(ValueError, match=rf"^{argname} contains NaN or inf"):
        func(*make_args(bad))


V3 = r"\(3,\) or \(N, 3\)"
TFS = r"\(4, 4\) or \(N, 4, 4\)"
SHAPE_CASES = [
    (tr.translation, ([1.0, 2.0],), rf"t must have shape {V3}, got shape \(2,\)"),
    (tr.translation, ([[[1.0, 2.0, 3.0]]],), rf"t must have shape {V3}, got shape \(1, 1, 3\)"),
    (tr.from_rotation, (np.eye(4),), r"R must have shape \(3, 3\) or \(N, 3, 3\), got shape \(4"),
    (tr.from_rotation, (np.eye(3), [0, 0]), rf"t must have shape {V3}, got shape \(2,\)"),
    (
        tr.from_rotation,
        (np.zeros((2, 3, 4)),),
        r"R must have shape \(3, 3\) or \(N, 3, 3\), got shape \(2, 3, 4\)",
    ),
    (tr.from_quaternion, ([0, 0, 1],), r"q must have shape \(4,\) or \(N, 4\), got shape \(3,\)"),
    (tr.from_quaternion, (1.0,), r"q must have shape \(4,\) or \(N, 4\), got shape \(\)"),
    (tr.from_rotvec, ([0, 0, 0, 1],), rf"v must have shape {V3}, got shape \(4,\)"),
    (tr.from_rotvec, ([0, 0, 0], np.zeros(4)), rf"t must have shape {V3}, got shape \(4,\)"),
    (tr.from_euler, ("xyz", [0, 0, 0], [0]), rf"t must have shape {V3}, got shape \(1,\)"),
    (tr.as_quaternion, (np.eye(3),), rf"tf must have shape {TFS}, got shape \(3, 3\)"),
    (tr.as_rotvec, (np.eye(5),), rf"tf must have shape {TFS}, got shape \(5, 5\)"),
    (tr.as_euler, (np.zeros(16), "xyz"), rf"tf must have shape {TFS}, got shape \(16,\)"),
    (tr.orthonormalize, (np.zeros((2, 3, 3)),), rf"tf must have shape {TFS}, got shape"),
    (tr.invert, (np.zeros((4, 4, 4, 4)),), rf"tf must have shape {TFS}, got shape"),
    (tr.compose, (np.eye(4), np.eye(3)), rf"tfs\[1\] must have shape {TFS}, got shape"),
    (tr.about_axis, ([[0, 0, 1]], 1.0), r"axis must have shape \(3,\), got shape \(1, 3\)"),
    (tr.about_axis, ([0, 0, 1], np.zeros((2, 2))), r"angle must be a float or have shape \(N,\)"),
    (
        tr.rotation_part,
        (np.eye(2),),
        r"tf must have shape \(4, 4\), \(N, 4, 4\), \(3, 3\) or \(N, 3, 3\), got shape \(2, 2\)",
    ),
    (
        tr.translation_part,
        (np.zeros((4, 3)),),
        r"tf must have shape \(4, 4\), \(N, 4, 4\), \(3, 3\) or \(N, 3, 3\), got shape \(4, 3\)",
    ),
]


@pytest.mark.parametrize(
    ("func", "args", "match"),
    SHAPE_CASES,
    ids=[f"{c[0].__name__}-{i}" for i, c in enumerate(SHAPE_CASES)],
)
def test_wrong_shape_raises(func, args, match):
    with pytest.raises(ValueError, match=match):
        func(*args)


@pytest.mark.parametrize(
    ("seq", "angles"),
    [
        ("xyz", [1.0, 2.0]),
        ("xyz", [1.0, 2.0, 3.0, 4.0]),
        ("ZX", [1.0]),
        ("xyz", 1.0),
        ("xy", np.zeros((2, 3))),
    ],
)
def test_from_euler_wrong_number_of_angles_raises(seq, angles):
    with pytest.raises(ValueError):
        Rotation.from_euler(seq, angles)  # SciPy rejects these too
    k = len(seq)
    with pytest.raises(ValueError, match=rf"angles must have shape \({k},\) or \(N, {k}\) for seq"):
        tr.from_euler(seq, angles)


@pytest.mark.parametrize("angles", [np.zeros((2, 2)), np.zeros((1, 1, 1))])
def test_from_euler_one_axis_wrong_shape_raises(angles):
    match = r"angles must have shape \(\), \(1,\), \(N,\) or \(N, 1\) for seq 'x'"
    with pytest.raises(ValueError, match=match):
        tr.from_euler("x", angles)


BAD_SEQS = [
    ("", "non-empty string of up"),
    ("xyzx", "non-empty string of up"),
    ("xy z", "non-empty string of up"),
    ("abc", r"Expected axes from `seq` to be from \['x', 'y', 'z'\] or \['X', 'Y', 'Z'\]"),
    ("xyZ", r"Expected axes from `seq` to be from"),
    ("Xyz", r"Expected axes from `seq` to be from"),
    ("xy1", r"Expected axes from `seq` to be from"),
    ("xxy", "Expected consecutive axes to be different, got xxy"),
    ("XYY", "Expected consecutive axes to be different, got XYY"),
    ("zz", "Expected consecutive axes to be different, got zz"),
]


@pytest.mark.parametrize(("seq", "match"), BAD_SEQS)
def test_from_euler_bad_sequence_raises_like_scipy(seq, match):
    n = max(min(len(seq), 3), 1)
    with pytest.raises(ValueError):
        Rotation.from_euler(seq, np.zeros(n))
    with pytest.raises(ValueError, match=match):
        tr.from_euler(seq, np.zeros(n))


@pytest.mark.parametrize(
    ("seq", "match"),
    [
        ("", "Expected 3 axes, got ."),
        ("xy", "Expected 3 axes, got xy."),
        ("xyzx", "Expected 3 axes, got xyzx."),
        *[case for case in BAD_SEQS if len(case[0]) == 3],
    ],
)
def test_as_euler_bad_sequence_raises_like_scipy(seq, match):
    with pytest.raises(ValueError):
        Rotation.identity().as_euler(seq)
    with pytest.raises(ValueError, match=match):
        tr.as_euler(np.eye(4), seq)


@pytest.mark.parametrize("seq", [None, 3, b"xyz", ["x", "y", "z"]])
def test_non_string_sequence_raises_type_error(seq):
    with pytest.raises(TypeError, match="seq must be a str"):
        tr.from_euler(seq, [0.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="seq must be a str"):
        tr.as_euler(np.eye(4), seq)


NON_NUMERIC = [
    pytest.param(None, "got None", id="None"),
    pytest.param("abc", "got str", id="str"),
    pytest.param(np.array([1, 2, 3], dtype=object), "got dtype object", id="object"),
    pytest.param(np.array(["1", "2", "3"]), "got dtype <U1", id="str-array"),
    pytest.param([1 + 0j, 0j, 0j], "got dtype complex128", id="complex"),
    pytest.param([True, False, True], "got dtype bool", id="bool"),
]


REQUIRED_ARG_CALLS = [
    pytest.param("t", lambda x: tr.translation(x), id="translation"),
    pytest.param("R", lambda x: tr.from_rotation(x), id="from_rotation"),
    pytest.param("q", lambda x: tr.from_quaternion(x), id="from_quaternion"),
    pytest.param("v", lambda x: tr.from_rotvec(x), id="from_rotvec"),
    pytest.param("angles", lambda x: tr.from_euler("xyz", x), id="from_euler"),
    pytest.param("tf", lambda x: tr.as_quaternion(x), id="as_quaternion"),
    pytest.param("tf", lambda x: tr.as_rotvec(x), id="as_rotvec"),
    pytest.param("tf", lambda x: tr.as_euler(x, "xyz"), id="as_euler"),
    pytest.param("tf", lambda x: tr.rotation_part(x), id="rotation_part"),
    pytest.param("tf", lambda x: tr.translation_part(x), id="translation_part"),
    pytest.param("axis", lambda x: tr.about_axis(x, 0.0), id="about_axis-axis"),
    pytest.param("angle", lambda x: tr.about_axis([0, 0, 1], x), id="about_axis-angle"),
    pytest.param("tf", lambda x: tr.orthonormalize(x), id="orthonormalize"),
    pytest.param("tf", lambda x: tr.invert(x), id="invert"),
    pytest.param(r"tfs\[0\]", lambda x: tr.compose(x, np.eye(4)), id="compose"),
]
OPTIONAL_T_CALLS = [
    pytest.param(lambda t: tr.from_rotation(np.eye(3), t), id="from_rotation"),
    pytest.param(lambda t: tr.from_quaternion([0, 0, 0, 1], t), id="from_quaternion"),
    pytest.param(lambda t: tr.from_rotvec([0, 0, 0], t), id="from_rotvec"),
    pytest.param(lambda t: tr.from_euler("xyz", [0, 0, 0], t), id="from_euler"),
    pytest.param(lambda t: tr.about_axis([0, 0, 1], 0.0, t), id="about_axis"),
]


@pytest.mark.parametrize(("value", "match"), NON_NUMERIC)
@pytest.mark.parametrize(("argname", "call"), REQUIRED_ARG_CALLS)
def test_non_numeric_required_argument_raises_type_error(argname, call, value, match):
    with pytest.raises(TypeError, match=rf"^{argname} must be a (real )?numeric array\b.*{match}"):
        call(value)


@pytest.mark.parametrize(("value", "match"), NON_NUMERIC[1:])
@pytest.mark.parametrize("call", OPTIONAL_T_CALLS)
def test_non_numeric_translation_raises_type_error(call, value, match):
    with pytest.raises(TypeError, match=rf"^t must be a (real )?numeric array\b.*{match}"):
        call(value)


@pytest.mark.parametrize("call", OPTIONAL_T_CALLS)
def test_translation_none_means_zero(call):
    assert_array_equal(call(None)[:3, 3], np.zeros(3))


@pytest.mark.parametrize(("argname", "call"), REQUIRED_ARG_CALLS)
def test_ragged_input_raises_value_error(argname, call):
    with pytest.raises(ValueError, match=rf"^{argname} must be a rectangular numeric array"):
        call([[1.0, 0.0], [0.0]])


NOT_ROTATIONS = [
    pytest.param(np.diag([1.0, 1.0, -1.0]), "determinant is -1: a reflection", id="reflection"),
    pytest.param(2.0 * np.eye(3), r"not orthonormal \(max \|R\^T R - I\| = 3", id="scaled"),
    pytest.param(np.zeros((3, 3)), "not orthonormal", id="zero"),
    pytest.param(np.eye(3) + 1e-4 * np.triu(np.ones((3, 3)), 1), "not orthonormal", id="skew"),
    pytest.param(-np.eye(3), "determinant is -1: a reflection", id="inversion"),
]


@pytest.mark.parametrize(("mat", "match"), NOT_ROTATIONS)
def test_from_rotation_rejects_non_rotation(mat, match):
    with pytest.raises(ValueError, match=rf"^R is not a rotation: {match}"):
        tr.from_rotation(mat)


def test_from_rotation_tolerance_is_1e_6():
    ok = SEEDED_MATRICES[4] + np.diag([3e-7, -3e-7, 0.0])  # |R^T R - I| < 1e-6
    assert_array_equal(tr.from_rotation(ok)[:3, :3], ok)
    bad = SEEDED_MATRICES[4] * (1 + 1e-6)  # |R^T R - I| ~ 2e-6
    with pytest.raises(ValueError, match="^R is not a rotation"):
        tr.from_rotation(bad)


@pytest.mark.parametrize(("mat", "match"), NOT_ROTATIONS)
@pytest.mark.parametrize(
    "reader", [tr.as_quaternion, tr.as_rotvec, lambda tf: tr.as_euler(tf, "xyz")]
)
def test_readers_reject_non_rotation(reader, mat, match):
    with pytest.raises(ValueError, match=rf"^rotation part of tf is not a rotation: {match}"):
        reader(homogeneous(mat))


@pytest.mark.parametrize(
    "reader",
    [
        tr.as_quaternion,
        tr.as_rotvec,
        lambda tf: tr.as_euler(tf, "xyz"),
        tr.rotation_part,
        tr.translation_part,
    ],
)
def test_readers_reject_non_homogeneous_matrix(reader):
    tf = homogeneous(SEEDED_MATRICES[0])
    tf[3, 0] = 0.5
    match = r"^tf is not homogeneous: last row must be \[0.0, 0.0, 0.0, 1.0\], got \[0.5, "
    with pytest.raises(ValueError, match=match):
        reader(tf)


@pytest.mark.parametrize("reader", [tr.rotation_part, tr.translation_part])
def test_planar_readers_reject_non_homogeneous_matrix(reader):
    match = r"^tf is not homogeneous: last row must be \[0.0, 0.0, 1.0\]"
    with pytest.raises(ValueError, match=match):
        reader(SEEDED_MATRICES[0])  # a 3x3 rotation is not a planar transform


def test_every_reader_takes_what_a_rigid3_node_accepts():
    """One rule for "is a rotation" (docs/design.md, "Transform helpers"):
    the nodes' check and the helpers' readers agree at the tolerance."""
    from scipy.spatial.transform import Rotation

    from ninpos import WCS, Coordsys

    edge = np.diag([1.0 + 4.9e-7] * 3 + [1.0])          # |R^T R - I| = 9.8e-7 <= 1e-6
    cs = Coordsys(WCS, edge)
    np.testing.assert_array_equal(cs.tf, edge)
    q = tr.as_quaternion(cs.tf)
    np.testing.assert_allclose(q, [0.0, 0.0, 0.0, 1.0], atol=1e-6)
    tr.as_rotvec(cs.tf)
    tr.as_euler(cs.tf, "xyz")
    tr.rotation_part(cs.tf)
    tr.to_ros(cs.tf)
    np.testing.assert_allclose(Rotation.from_matrix(tr.rotation_part(cs.tf)).as_quat(),
                               q, atol=1e-6)
    beyond = np.diag([1.0 + 6e-7] * 3 + [1.0])          # 1.2e-6 > 1e-6: refused by both
    with pytest.raises(ValueError, match="orthonormal"):
        Coordsys(WCS, beyond)
    with pytest.raises(ValueError, match="orthonormal"):
        tr.as_quaternion(beyond)
