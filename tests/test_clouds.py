"""Point clouds: CoordCloud, CoordTf on (N, d) arrays, the nogil cloud kernel."""

import copy
import pickle
import threading
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ninpos import (
    WCS,
    Affine3,
    CoordCloud,
    Coordsys,
    CoordValue,
    Offset3,
    Rigid2,
    Rigid3,
    mapCS,
)

from frame_model import embed
from helpers import random_tf

TRAITS = [Rigid3, Affine3, Offset3, Rigid2]
LAYOUTS = ["C", "F", "step", "negative", "negative_cols", "wide_slice"]


def random_tf_hom(traits, rng):
    """A random valid transform of ``traits`` (its tf_data_type) and its
    homogeneous 4x4 (the independent NumPy model)."""
    tf = random_tf(traits, rng, scale=3.0)
    return tf, embed(traits.name, tf)


def model(hom, pts, vector):
    """Plain NumPy: each row through the homogeneous matrix."""
    pts = np.asarray(pts, dtype=np.float64)
    d = pts.shape[-1]
    out = pts @ hom[:d, :d].T
    if not vector:
        out = out + hom[:d, 3]
    return out


def layout(base, kind):
    """``base`` (N, d) laid out in memory as ``kind``; same values."""
    n, d = base.shape
    if kind == "C":
        return np.ascontiguousarray(base)
    if kind == "F":
        return np.asfortranarray(base)
    if kind == "step":
        big = np.zeros((2 * n, d), base.dtype)
        big[::2] = base
        return big[::2]
    if kind == "negative":
        return np.ascontiguousarray(base[::-1])[::-1]
    if kind == "negative_cols":
        return np.ascontiguousarray(base[:, ::-1])[:, ::-1]
    big = np.zeros((n, d + 3), base.dtype)
    big[:, 1:d + 1] = base
    return big[:, 1:d + 1]


def tree(traits, rng):
    tf1, h1 = random_tf_hom(traits, rng)
    tf2, h2 = random_tf_hom(traits, rng)
    a = Coordsys(WCS, tf1, traits=traits)
    b = Coordsys(a, tf2)
    return b, h1 @ h2


# -- cloud mapping against per-point mapping ------------------------------------------


@settings(max_examples=60, deadline=None)
@given(traits=st.sampled_from(TRAITS), vector=st.booleans(),
       dtype=st.sampled_from([np.float32, np.float64]), kind=st.sampled_from(LAYOUTS),
       n=st.integers(0, 40), seed=st.integers(0, 2**31))
def test_cloud_equals_per_point(traits, vector, dtype, kind, n, seed):
    rng = np.random.default_rng(seed)
    cs, hom = tree(traits, rng)
    d = traits.quantity_shape[0]
    base = (rng.normal(size=(n, d)) * 10).astype(dtype)
    arr = layout(base, kind)
    before = arr.copy()
    t = mapCS(cs, WCS)
    got = t(arr, vector=vector)
    assert got.dtype == dtype and got.shape == (n, d)
    np.testing.assert_array_equal(arr, before)          # input untouched
    per_point = np.array([t(p, vector=vector) for p in base.astype(np.float64)])
    expect = model(hom, base, vector)
    tol = 1e-5 if dtype == np.float32 else 1e-12
    scale = 1 + np.abs(base).max(initial=0) + np.abs(hom).max()
    if n:
        np.testing.assert_allclose(got, per_point, rtol=0, atol=tol * scale * 10)
        np.testing.assert_allclose(got, expect, rtol=0, atol=tol * scale * 10)
    # The same through a CoordCloud, and with out= in another layout.
    c = cs.cloud(arr, vector=vector)
    np.testing.assert_array_equal(c.array_in(WCS), got)
    out = layout(np.zeros((n, d), dtype), "F" if kind == "C" else "C")
    assert t(arr, vector=vector, out=out) is out
    np.testing.assert_array_equal(out, got)


@pytest.mark.parametrize("traits", TRAITS)
@pytest.mark.parametrize("vector", [False, True])
def test_float32_within_float32_tolerance_of_float64(traits, vector):
    rng = np.random.default_rng(3)
    cs, _ = tree(traits, rng)
    d = traits.quantity_shape[0]
    p64 = rng.normal(size=(1000, d)) * 100
    p32 = p64.astype(np.float32)
    t = mapCS(cs, WCS)
    r32 = t(p32, vector=vector)
    r64 = t(p32.astype(np.float64), vector=vector)
    assert r32.dtype == np.float32
    scale = np.abs(r64).max(axis=1, keepdims=True) + 10
    assert np.all(np.abs(r32 - r64) <= 8 * np.finfo(np.float32).eps * scale * 4)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("kind", LAYOUTS)
@pytest.mark.parametrize("traits", TRAITS)
def test_in_place_equals_out_of_place(dtype, kind, traits):
    rng = np.random.default_rng(7)
    cs, _ = tree(traits, rng)
    d = traits.quantity_shape[0]
    arr = layout(rng.normal(size=(37, d)).astype(dtype), kind)
    t = mapCS(cs, WCS)
    expect = t(arr)
    assert t(arr, out=arr) is arr
    np.testing.assert_array_equal(arr, expect)


def test_rigid2_cloud_uses_planar_part():
    th = 0.3
    tf = np.array([[np.cos(th), -np.sin(th), 1.0], [np.sin(th), np.cos(th), -2.0], [0, 0, 1]])
    cs = Coordsys(WCS, tf, traits=Rigid2)
    pts = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 3.0]])
    got = cs.cloud(pts).array_in(WCS)
    np.testing.assert_allclose(got, pts @ tf[:2, :2].T + tf[:2, 2], atol=1e-14)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        cs.cloud(np.zeros((3, 3)))


def test_empty_cloud_and_nan():
    cs, hom = tree(Rigid3, np.random.default_rng(1))
    empty = np.empty((0, 3))
    c = cs.cloud(empty)
    assert len(c) == 0 and c.to(WCS).array.shape == (0, 3)
    assert mapCS(cs, WCS)(empty, out=np.empty((0, 3))).shape == (0, 3)
    pts = np.array([[np.nan, 0.0, 0.0], [1.0, 2.0, 3.0]])
    got = cs.cloud(pts).array_in(WCS)
    assert np.isnan(got[0]).any()
    np.testing.assert_allclose(got[1], model(hom, pts[1:], False)[0], atol=1e-12)


# -- bad input --------------------------------------------------------------------------


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, 3), np.float16), "real numeric array, got dtype float16"),
    (np.zeros((4, 3), np.complex128), "real numeric array, got dtype complex128"),
    (np.zeros((4, 3), object), "real numeric array, got dtype object"),
    (np.zeros((4, 3), bool), "real numeric array, got dtype bool"),
    (np.zeros((4, 3), np.longdouble), "real numeric array, got dtype float128"),
    (np.zeros((4, 3), ">f8" if np.little_endian else "<f8"), "non-native byte order"),
])
def test_cloud_rejects_dtypes(bad, match):
    cs, _ = tree(Rigid3, np.random.default_rng(0))
    with pytest.raises(TypeError, match=match):
        cs.cloud(bad)
    with pytest.raises(TypeError, match=match):
        mapCS(cs, WCS)(bad)


def test_cloud_rejects_shapes():
    cs, _ = tree(Rigid3, np.random.default_rng(0))
    for bad in (np.zeros((4, 4)), np.zeros((4, 2)), np.zeros(5), np.zeros((2, 2, 3))):
        with pytest.raises(ValueError, match="shape"):
            cs.cloud(bad)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        mapCS(cs, WCS)(np.zeros((4, 4)))


def test_integer_input_converted_to_float64():
    cs, hom = tree(Rigid3, np.random.default_rng(0))
    ints = np.arange(12, dtype=np.int32).reshape(4, 3)
    c = cs.cloud(ints)
    assert c.array.dtype == np.float64 and not np.shares_memory(c.array, ints)
    got = mapCS(cs, WCS)(ints)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, model(hom, ints, False), atol=1e-12)
    np.testing.assert_allclose(mapCS(cs, WCS)([[0, 0, 0], [1, 2, 3]]),
                               model(hom, [[0, 0, 0], [1, 2, 3]], False), atol=1e-12)


def test_out_errors_leave_out_unchanged():
    cs, _ = tree(Rigid3, np.random.default_rng(0))
    t = mapCS(cs, WCS)
    pts = np.ones((5, 3))
    ro = np.full((5, 3), 7.0)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        t(pts, out=ro)
    wrong_dtype = np.full((5, 3), 7.0, np.float32)
    with pytest.raises(ValueError, match="dtype"):
        t(pts, out=wrong_dtype)
    wrong_shape = np.full((4, 3), 7.0)
    with pytest.raises(ValueError, match="shape"):
        t(pts, out=wrong_shape)
    with pytest.raises(TypeError, match="numpy.ndarray"):
        t(pts, out=[[0.0] * 3] * 5)
    for o in (ro, wrong_dtype, wrong_shape):
        assert np.all(o == 7.0)
    big = np.arange(18.0).reshape(6, 3)
    keep = big.copy()
    with pytest.raises(ValueError, match="overlaps"):
        t(big[:5], out=big[1:])
    np.testing.assert_array_equal(big, keep)
    with pytest.raises(TypeError, match="single quantity"):
        t(np.zeros(3), out=np.zeros(3))
    c = cs.cloud(pts)
    with pytest.raises(ValueError, match="read-only"):
        c.to(WCS, out=ro)
    np.testing.assert_array_equal(c.array, np.ones((5, 3)))


def test_out_disjoint_columns_of_one_buffer_allowed():
    cs, hom = tree(Rigid3, np.random.default_rng(2))
    buf = np.zeros((10, 6))
    buf[:, :3] = np.random.default_rng(0).normal(size=(10, 3))
    mapCS(cs, WCS)(buf[:, :3], out=buf[:, 3:])
    np.testing.assert_allclose(buf[:, 3:], model(hom, buf[:, :3], False), atol=1e-12)


# -- CoordCloud -------------------------------------------------------------------------


def test_coordcloud_basics():
    rng = np.random.default_rng(5)
    cs, hom = tree(Rigid3, rng)
    arr = rng.normal(size=(6, 3)).astype(np.float32)
    c = CoordCloud(cs, arr)
    assert c.array is arr and np.asarray(c) is arr      # kept without a copy
    assert c.cs == cs and c.cs is not cs and not c.is_vector
    assert len(c) == 6 and c.dtype == np.float32
    item = c[2]
    assert isinstance(item, CoordValue) and item.cs == cs
    assert item.q.dtype == np.float64
    np.testing.assert_array_equal(item.q, arr[2].astype(np.float64))
    np.testing.assert_array_equal(c[-1].q, arr[-1])
    with pytest.raises(IndexError):
        c[6]
    with pytest.raises(TypeError, match="integers or slices"):
        c["a"]
    sub = c[1:5:2]
    assert isinstance(sub, CoordCloud) and len(sub) == 2 and sub.cs == cs
    assert np.shares_memory(sub.array, arr)
    w = c.to(WCS)
    assert isinstance(w, CoordCloud) and w.cs == WCS and w.dtype == np.float32
    np.testing.assert_allclose(w.array, model(hom, arr, False), atol=1e-4)
    np.testing.assert_array_equal(c.array_in(WCS), w.array)
    assert np.asarray(c, dtype=np.float64).dtype == np.float64
    assert "6 points float32" in repr(c)
    v = Coordsys.cloud(cs, arr, vector=True)
    assert v.is_vector and "vectors" in repr(v)
    np.testing.assert_allclose(v.array_in(WCS), model(hom, arr, True), atol=1e-4)
    assert v[0].is_vector


def test_coordcloud_moves_with_cs():
    cs = Coordsys(WCS, np.eye(4))
    c = cs.cloud(np.ones((3, 3)))
    tf = np.eye(4)
    tf[:3, 3] = [1.0, 2.0, 3.0]
    cs.linked_copy().tf = tf
    np.testing.assert_array_equal(c.array_in(WCS), np.ones((3, 3)) + [1.0, 2.0, 3.0])


def test_coordcloud_to_other_cs_and_out():
    rng = np.random.default_rng(9)
    a, ha = tree(Rigid3, rng)
    b = Coordsys(a.parent, random_tf_hom(Rigid3, rng)[0])
    pts = rng.normal(size=(20, 3))
    c = a.cloud(pts)
    out = np.empty((20, 3))
    r = c.to(b, out=out)
    assert r.array is out and r.cs == b
    expect = model(np.linalg.inv(b.tf_to_WCS()) @ a.tf_to_WCS(), pts, False)
    np.testing.assert_allclose(out, expect, atol=1e-12)
    assert c.array_in(b, out=out) is out
    c.to(b, out=pts)                      # in place through the cloud
    np.testing.assert_allclose(pts, expect, atol=1e-12)


def test_mapping_a_cloud_from_another_cs_is_refused():
    a, _ = tree(Rigid3, np.random.default_rng(0))
    other = Coordsys(WCS, np.eye(4))
    arr = np.ones((3, 3))
    c = other.cloud(arr)
    with pytest.raises(ValueError, match="not in the source"):
        mapCS(a, WCS)(c)
    with pytest.raises(TypeError, match="carries its own kind"):
        mapCS(other, WCS)(c, vector=True)
    np.testing.assert_array_equal(c.array, np.ones((3, 3)))
    with pytest.raises(TypeError, match="Coordsys or WCS"):
        CoordCloud("world", arr)


def test_coordcloud_pickle_and_deepcopy_keep_links():
    cs, _ = tree(Rigid3, np.random.default_rng(4))
    c = cs.cloud(np.arange(9.0).reshape(3, 3))
    for cs2, c2 in (pickle.loads(pickle.dumps((cs, c))), copy.deepcopy((cs, c))):
        assert c2.cs == cs2 and not (cs2 == cs)
        np.testing.assert_array_equal(c2.array, c.array)
        tf = np.eye(4)
        tf[:3, 3] = [10.0, 0.0, 0.0]
        cs2.parent.tf = tf            # moves the copy's tree only
        np.testing.assert_allclose(c2.array_in(WCS), mapCS(cs2, WCS)(c.array), atol=1e-12)
        assert not np.allclose(c2.array_in(WCS), c.array_in(WCS))


# -- the kernel's promises --------------------------------------------------------------


@pytest.mark.slow
def test_gil_released_while_mapping():
    """A second Python thread keeps running *during* one large mapping call.

    Slow (six-million-point calls, several seconds on a loaded machine):
    ``python -m pytest -m slow`` runs it.

    The spinner stamps the time as fast as it can; only stamps well inside a
    call (from its start plus 10% to 90% of its duration measured alone) are
    counted, and compared with the same count during a C call known to hold
    the GIL (``sum(range(n))``) of about the same duration.
    """
    cs, _ = tree(Rigid3, np.random.default_rng(0))
    t = mapCS(cs, WCS)
    pts = np.random.default_rng(1).normal(size=(6_000_000, 3)).astype(np.float32)
    out = np.empty_like(pts)

    def mapping():
        t(pts, out=out)

    def duration(f):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            f()
            best = min(best, time.perf_counter() - t0)
        return best

    d = duration(mapping)
    k = 1_000_000
    k = int(1.5 * k * d / duration(lambda: sum(range(k)))) + 1    # outlasts the window

    def holding():
        sum(range(k))

    def stamps_inside(f, calls=10):
        stamps = []
        stop = threading.Event()

        def spin():
            clock = time.perf_counter
            while not stop.is_set():
                stamps.append(clock())

        th = threading.Thread(target=spin)
        th.start()
        windows = []
        try:
            time.sleep(0.02)
            for _ in range(calls):
                t0 = time.perf_counter()
                f()
                windows.append((t0 + 0.1 * d, t0 + 0.9 * d))
                time.sleep(0.002)
        finally:
            stop.set()
            th.join()
        return sum(1 for s in stamps for lo, hi in windows if lo <= s <= hi)

    # A loaded 2-core machine may not schedule the spinner at all for a
    # while: up to three tries; a kernel holding the GIL fails all of them.
    seen = []
    for _ in range(3):
        held = stamps_inside(holding)
        released = stamps_inside(mapping)
        seen.append((released, held))
        if released >= 50 and released > 5 * held + 10:
            break
    else:
        pytest.fail(f"no progress of another thread during mapping: {seen}")


def test_no_temporary_of_size_n():
    cs, _ = tree(Rigid3, np.random.default_rng(0))
    t = mapCS(cs, WCS)
    pts = np.random.default_rng(1).normal(size=(200_000, 3))
    out = np.empty_like(pts)
    t(pts, out=out)
    c = cs.cloud(pts)
    tracemalloc.start()
    try:
        t(pts, out=out)
        t(pts, out=pts)
        c.to(WCS, out=out)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < pts.nbytes / 100, peak


# -- cross-check against pytransform3d --------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_cloud_mapping_against_pytransform3d(seed):
    tm_mod = pytest.importorskip("pytransform3d.transform_manager",
                                 reason="needs pytransform3d (pip install 'ninpos[test-peers]')")
    from pytransform3d.transformations import transform, vectors_to_points

    TransformManager = tm_mod.TransformManager

    rng = np.random.default_rng(seed)
    tm = TransformManager()
    nodes = {"world": WCS}
    names = ["world"]
    for i in range(8):
        parent = names[rng.integers(len(names))]
        tf, _ = random_tf_hom(Rigid3, rng)
        name = f"f{i}"
        nodes[name] = Coordsys(nodes[parent], tf)
        tm.add_transform(name, parent, tf)        # pose of child in parent: child -> parent
        names.append(name)
    pts = rng.normal(size=(50, 3))
    for _ in range(10):
        a, b = rng.choice(names, 2)
        A2B = tm.get_transform(a, b)
        expect = transform(A2B, vectors_to_points(pts))[:, :3]
        got = nodes[a].cloud(pts).array_in(nodes[b]) if a != "world" else \
            mapCS(WCS, nodes[b])(pts)
        np.testing.assert_allclose(got, expect, atol=1e-10)
        got32 = mapCS(nodes[a], nodes[b])(pts.astype(np.float32))
        np.testing.assert_allclose(got32, expect, atol=1e-4 * (1 + np.abs(expect).max()))


def test_numpy_arithmetic_does_not_mix_into_clouds():
    """As for values: raw arrays of an unknown frame do not combine with a cloud;
    ``np.asarray(c)`` and ``c.array`` give the raw numbers."""
    pts = np.arange(6.0).reshape(2, 3)
    c = Coordsys(WCS, np.eye(4)).cloud(pts)
    for op in (lambda: c + pts, lambda: pts + c, lambda: pts - c, lambda: 2.0 * c):
        with pytest.raises(TypeError):
            op()
    np.testing.assert_array_equal(np.asarray(c), pts)
    np.testing.assert_array_equal(c.array, pts)
