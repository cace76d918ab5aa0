"""The backends (traits) and their interface (docs/design.md, "The model")."""

import copy
import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ninpos import WCS, Affine3, Coordsys, Offset3, Rigid2, Rigid3, mapCS, traits

from helpers import affine, planar, random_tf, rigid

ALL = [Rigid3, Affine3, Offset3, Rigid2]


def as4(tr, tf):
    """Independent 4x4 embedding of a traits' transform data (NumPy)."""
    tf = np.asarray(tf, dtype=float)
    if tr is Offset3:
        m = np.eye(4)
        m[:3, 3] = tf
        return m
    if tr is Rigid2:
        m = np.eye(4)
        m[:2, :2] = tf[:2, :2]
        m[:2, 3] = tf[:2, 2]
        return m
    return tf


def test_table():
    assert [t.name for t in ALL] == ["Rigid3", "Affine3", "Offset3", "Rigid2"]
    assert [t.quantity_shape for t in ALL] == [(3,), (3,), (3,), (2,)]
    assert [t.tf_shape for t in ALL] == [(4, 4), (4, 4), (3,), (3, 3)]
    assert traits.Rigid3 is Rigid3


@pytest.mark.parametrize("tr", ALL, ids=lambda t: t.name)
def test_identity_and_zero(tr):
    ident = tr.identity()
    assert ident.shape == tr.tf_shape and ident.dtype == np.float64
    expected = np.zeros(3) if tr is Offset3 else np.eye(tr.tf_shape[0])
    np.testing.assert_array_equal(ident, expected)
    z = tr.zero()
    assert z.shape == tr.quantity_shape and z.dtype == np.float64 and not z.any()


@pytest.mark.parametrize("tr", ALL, ids=lambda t: t.name)
def test_invert_compose_apply_against_numpy(tr, rng):
    a, b = random_tf(tr, rng), random_tf(tr, rng)
    q = rng.normal(size=tr.quantity_shape)
    A, B = as4(tr, a), as4(tr, b)
    np.testing.assert_allclose(as4(tr, tr.invert_tf(a)), np.linalg.inv(A), atol=1e-12)
    np.testing.assert_allclose(as4(tr, tr.compose(a, b)), A @ B, atol=1e-12)
    q4 = np.zeros(4)
    q4[: q.size] = q
    q4[3] = 1.0
    np.testing.assert_allclose(tr.apply(a, q), (A @ q4)[: q.size], atol=1e-12)


@pytest.mark.parametrize("tr", ALL, ids=lambda t: t.name)
def test_validate_returns_checked_copy(tr, rng):
    tf = random_tf(tr, rng)
    out = tr.validate(tf)
    assert out is not tf and out.dtype == np.float64
    np.testing.assert_array_equal(out, tf)
    np.testing.assert_array_equal(tr.validate(tf.astype(np.float32)), tf.astype(np.float32))


@pytest.mark.parametrize("tr", ALL, ids=lambda t: t.name)
def test_validate_rejects_wrong_shape_and_nonfinite(tr, rng):
    tf = random_tf(tr, rng)
    with pytest.raises(ValueError, match=f"of {tr.name} must have shape"):
        tr.validate(np.zeros((5, 5)))
    bad = tf.copy()
    bad.flat[0] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        tr.validate(bad)
    bad.flat[0] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        tr.validate(bad)
    with pytest.raises(TypeError, match="real numeric array"):
        tr.validate(tf.astype(complex))


def test_rigid3_rejects_non_rotations(rng):
    tf = rigid(rng)
    scaled = tf.copy()
    scaled[:3, :3] *= 1.001
    with pytest.raises(ValueError, match="not orthonormal"):
        Rigid3.validate(scaled)
    mirrored = tf.copy()
    mirrored[:3, 0] *= -1
    with pytest.raises(ValueError, match="determinant -1"):
        Rigid3.validate(mirrored)
    lastrow = tf.copy()
    lastrow[3, 0] = 1e-300
    with pytest.raises(ValueError, match="last row must be exactly 0 0 0 1"):
        Rigid3.validate(lastrow)


def test_affine3_accepts_scale_shear_rejects_singular(rng):
    tf = affine(rng)
    np.testing.assert_array_equal(Affine3.validate(tf), tf)
    units = np.diag([1000.0, 1000.0, 1000.0, 1.0])  # metres -> millimetres
    np.testing.assert_array_equal(Affine3.validate(units), units)
    singular = tf.copy()
    singular[2, :3] = singular[0, :3] + singular[1, :3]
    with pytest.raises(ValueError, match="singular"):
        Affine3.validate(singular)
    with pytest.raises(ValueError, match="singular"):
        Affine3.validate(np.diag([1.0, 1.0, 0.0, 1.0]))
    # Scale-free: tiny but well-conditioned is fine.
    Affine3.validate(np.diag([1e-8, 1e-8, 1e-8, 1.0]))
    with pytest.raises(ValueError, match="last row"):
        Affine3.validate(np.vstack([tf[:3], [0.0, 0.0, 0.0, 2.0]]))


def test_rigid2_rejects_bad_planar(rng):
    tf = planar(rng)
    with pytest.raises(ValueError, match="last row"):
        Rigid2.validate(np.vstack([tf[:2], [0.0, 1.0, 1.0]]))
    skew = tf.copy()
    skew[0, 1] += 0.01
    with pytest.raises(ValueError, match="not orthonormal"):
        Rigid2.validate(skew)
    mirror = np.diag([1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="determinant -1"):
        Rigid2.validate(mirror)


def test_rigid2_is_rotation_about_z(rng):
    tf = planar(rng)
    angle = np.arctan2(tf[1, 0], tf[0, 0])
    root = Coordsys(WCS, tf, traits=Rigid2)
    q = rng.normal(size=2)
    ref = Rotation.from_euler("z", angle).apply([*q, 0.0])[:2] + tf[:2, 2]
    np.testing.assert_allclose(mapCS(root, WCS)(q), ref, atol=1e-12)


def test_offset3_is_translation_only(rng):
    a = Coordsys(WCS, [1.0, 2.0, 3.0], traits=Offset3)
    b = Coordsys(a, [0.5, 0.0, -1.0])
    np.testing.assert_array_equal(b.tf_to_WCS(), [1.5, 2.0, 2.0])
    np.testing.assert_array_equal(b.tf_from_WCS(), [-1.5, -2.0, -2.0])
    np.testing.assert_array_equal(b.vector([1.0, 1.0, 1.0]).q_in(WCS), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        Offset3.validate(np.eye(4))


def test_traits_are_singletons_and_cannot_be_created():
    for tr in ALL:
        assert pickle.loads(pickle.dumps(tr)) is tr
        assert copy.deepcopy(tr) is tr
        assert repr(tr) == f"ninpos.traits.{tr.name}"
    with pytest.raises(TypeError, match="cannot be created"):
        traits.Traits()


def test_validate_quantity():
    np.testing.assert_array_equal(Rigid2.validate_quantity([1, 2]), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"shape \(2,\), got \(3,\)"):
        Rigid2.validate_quantity([1.0, 2.0, 3.0])
    assert np.isnan(Rigid3.validate_quantity([np.nan, 0.0, 0.0])[0])
