"""``CoordValue`` and its frame-safe algebra (docs/design.md, "The model")."""

import copy
import pickle

import numpy as np
import pytest

from ninpos import WCS, Coordsys, CoordValue, Rigid2, mapCS

from helpers import planar, rigid, world_of


@pytest.fixture
def frames(rng):
    base = Coordsys(WCS, rigid(rng), name="base")
    a = Coordsys(base, rigid(rng), name="a")
    b = Coordsys(base, rigid(rng), name="b")
    return base, a, b


def in_world(cs, q, vector=False):
    m = world_of(cs)
    return m[:3, :3] @ q + (0 if vector else m[:3, 3])


def test_construction(frames):
    base, a, b = frames
    p = CoordValue(a, [1, 2, 3])
    assert p.cs == a and p.cs is not a and not p.is_vector
    assert p.q.dtype == np.float64
    np.testing.assert_array_equal(p.q, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(CoordValue(a).q, [0.0, 0.0, 0.0])
    v = CoordValue(a, [0, 0, 1], vector=True)
    assert v.is_vector
    assert a.point([1, 2, 3]) == p
    assert a.vector([0, 0, 1]) == v
    assert CoordValue(WCS, [1, 2, 3]).cs.is_wcs


def test_q_is_a_copy(frames):
    p = frames[1].point([1.0, 2.0, 3.0])
    p.q[0] = 100.0
    np.testing.assert_array_equal(p.q, [1.0, 2.0, 3.0])


def test_value_moves_with_its_cs(frames, rng):
    base, a, b = frames
    p = a.point([1.0, 0.0, 0.0])
    a.tf = rigid(rng)
    np.testing.assert_allclose(p.q_in(WCS), in_world(a, [1.0, 0.0, 0.0]), atol=1e-12)
    np.testing.assert_array_equal(p.q, [1.0, 0.0, 0.0])


def test_to_and_q_in(frames, rng):
    base, a, b = frames
    q = rng.normal(size=3)
    p = a.point(q)
    pb = p.to(b)
    assert pb.cs == b
    np.testing.assert_allclose(in_world(b, pb.q), in_world(a, q), atol=1e-12)
    np.testing.assert_allclose(p.q_in(WCS), in_world(a, q), atol=1e-12)
    np.testing.assert_allclose(p.to(WCS).q, p.q_in(WCS))
    v = a.vector(q)
    np.testing.assert_allclose(v.q_in(WCS), in_world(a, q, vector=True), atol=1e-12)


def test_algebra(frames, rng):
    base, a, b = frames
    pa, pb = a.point(rng.normal(size=3)), b.point(rng.normal(size=3))
    d = pa - pb
    assert d.is_vector and d.cs == a
    np.testing.assert_allclose(
        in_world(a, d.q, vector=True), pa.q_in(WCS) - pb.q_in(WCS), atol=1e-12
    )
    back = pb + d  # point + vector (mapped into pb's cs) is a point
    assert not back.is_vector and back.cs == b
    np.testing.assert_allclose(back.q_in(WCS), pa.q_in(WCS), atol=1e-12)
    assert not (d + pb).is_vector
    np.testing.assert_allclose((d + pb).q_in(WCS), pa.q_in(WCS), atol=1e-12)
    w = b.vector(rng.normal(size=3))
    s = d + w
    assert s.is_vector and s.cs == a
    np.testing.assert_allclose(
        in_world(a, s.q, vector=True),
        in_world(a, d.q, vector=True) + in_world(b, w.q, vector=True),
        atol=1e-12,
    )
    assert (pa - w).cs == a and not (pa - w).is_vector
    np.testing.assert_allclose((-d).q, -d.q)
    np.testing.assert_allclose((d * 2.5).q, 2.5 * d.q)
    np.testing.assert_allclose((2.5 * d).q, 2.5 * d.q)
    np.testing.assert_allclose((d / 2).q, d.q / 2)


def test_algebra_errors(frames, rng):
    base, a, b = frames
    p, v = a.point([1.0, 2.0, 3.0]), a.vector([1.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="point \\+ point"):
        p + b.point()
    with pytest.raises(TypeError, match="vector - point"):
        v - p
    with pytest.raises(TypeError, match="-point"):
        _ = -p
    with pytest.raises(TypeError, match="point \\* scalar"):
        p * 2.0
    with pytest.raises(TypeError):
        v * "x"
    with pytest.raises(TypeError):
        v * True
    with pytest.raises(TypeError):
        p + np.zeros(3)
    planar_v = Coordsys(WCS, planar(rng), traits=Rigid2).vector([1.0, 0.0])
    with pytest.raises(TypeError, match="traits"):
        v + planar_v
    with pytest.raises(TypeError, match="traits"):
        p - planar_v


def test_bad_construction(frames):
    a = frames[1]
    with pytest.raises(TypeError, match="cs must be a Coordsys or WCS"):
        CoordValue("a", [1, 2, 3])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        CoordValue(a, [1, 2])
    with pytest.raises(TypeError, match="real numeric array"):
        CoordValue(a, ["x", "y", "z"])
    with pytest.raises(TypeError, match="real numeric array"):
        CoordValue(a, [1j, 0, 0])
    assert np.isnan(CoordValue(a, [np.nan, 0.0, 0.0]).q[0])  # sensors produce NaN


def test_planar_values(rng):
    root = Coordsys(WCS, planar(rng), traits=Rigid2)
    p = root.point([1.0, 2.0])
    assert p.q.shape == (2,)
    m = root.tf
    np.testing.assert_allclose(p.q_in(WCS), m[:2, :2] @ [1.0, 2.0] + m[:2, 2], atol=1e-12)
    np.testing.assert_allclose(root.vector([1.0, 0.0]).q_in(WCS), m[:2, 0], atol=1e-12)


def test_pickle_and_deepcopy_keep_links(frames, rng):
    base, a, b = frames
    p = a.point([1.0, 2.0, 3.0])
    p2, a2 = pickle.loads(pickle.dumps((p, a)))
    assert p2.cs == a2 and p2 == CoordValue(a2, [1.0, 2.0, 3.0])
    a2.tf = rigid(rng)
    np.testing.assert_allclose(p2.q_in(WCS), in_world(a2, p2.q), atol=1e-12)
    p3 = copy.deepcopy(p)
    assert p3.cs != a
    np.testing.assert_allclose(p3.q_in(WCS), p.q_in(WCS), atol=1e-12)
    assert "point" in repr(p) and "'a'" in repr(p)


def test_value_and_mapcs_agree(frames, rng):
    base, a, b = frames
    q = rng.normal(size=3)
    np.testing.assert_array_equal(a.point(q).q_in(b), mapCS(a, b)(q))
