"""Time: node histories, interpolation, stamped walks, tf_series, stamped values.

The contract is in the docstrings of ``Coordsys.set_tf``, ``Coordsys.tf_at``,
``mapCS`` and ``tf_series``; interpolation is checked against SciPy's
``Slerp`` and plain linear interpolation, ``"latest"`` and time travel
against tf2's definitions (the newest common time of the path; the product
of two lookups through a fixed frame).
"""

import copy
import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import ninpos
from ninpos import WCS, Coordsys, ExtrapolationError, mapCS, tf_series, traits

from helpers import affine, planar, rigid


def trans(x, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def ref_interp(kind, stamps, tfs, t):
    """Reference interpolation of a history at t (NumPy / SciPy)."""
    stamps = np.asarray(stamps)
    k = np.searchsorted(stamps, t, side="right") - 1
    if stamps[k] == t:
        return tfs[k].copy()
    u = (t - stamps[k]) / (stamps[k + 1] - stamps[k])
    a, b = tfs[k], tfs[k + 1]
    if kind == "Rigid3":
        out = np.eye(4)
        s = Slerp([0.0, 1.0], Rotation.from_matrix([a[:3, :3], b[:3, :3]]))
        out[:3, :3] = s([u]).as_matrix()[0]
        out[:3, 3] = (1 - u) * a[:3, 3] + u * b[:3, 3]
        return out
    if kind == "Rigid2":
        a0 = np.arctan2(a[1, 0], a[0, 0])
        d = np.arctan2(b[1, 0], b[0, 0]) - a0
        d = (d + np.pi) % (2 * np.pi) - np.pi
        ang = a0 + u * d
        out = np.eye(3)
        out[:2, :2] = [[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]]
        out[:2, 2] = (1 - u) * a[:2, 2] + u * b[:2, 2]
        return out
    return (1 - u) * a + u * b      # Offset3 (vectors), Affine3 (every entry)


def random_of(kind, rng):
    if kind == "Rigid3":
        return rigid(rng)
    if kind == "Affine3":
        return affine(rng)
    if kind == "Rigid2":
        return planar(rng)
    return rng.normal(size=3)


# -- the history ------------------------------------------------------------------------


def test_set_tf_records_sorted_and_present_follows_newest():
    cs = Coordsys(WCS, np.eye(4), name="a")
    assert cs.set_tf(trans(2.0), stamp=2.0) is True
    assert cs.set_tf(trans(1.0), stamp=1.0) is True       # out of order
    np.testing.assert_array_equal(cs.tf, trans(2.0))   # older: present unchanged
    cs.set_tf(trans(3.0), stamp=3.0)
    np.testing.assert_array_equal(cs.tf, trans(3.0))
    cs.set_tf(trans(1.5), stamp=1.5)
    stamps, tfs = cs.history()
    np.testing.assert_array_equal(stamps, [1.0, 1.5, 2.0, 3.0])
    np.testing.assert_array_equal(tfs[:, 0, 3], [1.0, 1.5, 2.0, 3.0])
    assert tfs.shape == (4, 4, 4)
    # copies: changing them changes nothing
    stamps[0] = 99.0
    tfs[0, 0, 3] = 99.0
    np.testing.assert_array_equal(cs.history()[0], [1.0, 1.5, 2.0, 3.0])


def test_sample_at_existing_stamp_replaces_it():
    cs = Coordsys(WCS, np.eye(4))
    cs.set_tf(trans(1.0), stamp=1.0)
    cs.set_tf(trans(2.0), stamp=2.0)
    cs.set_tf(trans(5.0), stamp=1.0)
    stamps, tfs = cs.history()
    np.testing.assert_array_equal(stamps, [1.0, 2.0])
    np.testing.assert_array_equal(tfs[0], trans(5.0))
    cs.set_tf(trans(7.0), stamp=2.0)      # replacing the newest moves the present too
    np.testing.assert_array_equal(cs.tf, trans(7.0))
    assert len(cs.history()[0]) == 2


def test_cache_pruning_boundary():
    cs = Coordsys(WCS, np.eye(4))
    assert cs.cache_time == 10.0
    cs.set_tf(trans(0.0), stamp=0.5)
    cs.set_tf(trans(1.0), stamp=1.0)
    cs.set_tf(trans(2.0), stamp=10.5)     # 0.5 is exactly cache_time older: kept
    np.testing.assert_array_equal(cs.history()[0], [0.5, 1.0, 10.5])
    cs.set_tf(trans(3.0), stamp=10.75)    # now 0.5 is older than newest - cache_time
    np.testing.assert_array_equal(cs.history()[0], [1.0, 10.5, 10.75])
    # older than newest - cache_time on arrival: not recorded, nothing changes
    before = cs.history()
    assert cs.set_tf(trans(9.0), stamp=0.5) is False
    np.testing.assert_array_equal(cs.history()[0], before[0])
    np.testing.assert_array_equal(cs.tf, trans(3.0))
    # exactly cache_time older on arrival: recorded
    assert cs.set_tf(trans(9.0), stamp=0.75) is True


def test_cache_time_zero_and_inf():
    cs = Coordsys(WCS, np.eye(4))
    cs.cache_time = 0.0
    for t in (1.0, 2.0, 3.0):
        cs.set_tf(trans(t), stamp=t)
    np.testing.assert_array_equal(cs.history()[0], [3.0])
    assert cs.set_tf(trans(2.5), stamp=2.5) is False
    cs.cache_time = float("inf")
    for t in range(100):
        cs.set_tf(trans(t), stamp=float(t) + 10.0)
    assert len(cs.history()[0]) == 101
    cs.set_tf(trans(0.0), stamp=-1e9)
    assert cs.history()[0][0] == -1e9


def test_cache_time_set_prunes_and_bad_values():
    cs = Coordsys(WCS, np.eye(4))
    for t in range(10):
        cs.set_tf(trans(t), stamp=float(t))
    cs.cache_time = 2.0
    np.testing.assert_array_equal(cs.history()[0], [7.0, 8.0, 9.0])
    for bad in (float("nan"), -1.0):
        with pytest.raises(ValueError, match="cache_time"):
            cs.cache_time = bad
        assert cs.cache_time == 2.0
    with pytest.raises(TypeError):
        cs.cache_time = "1"
    with pytest.raises(ValueError):
        WCS.cache_time = 1.0


def test_many_appends_with_pruning_keep_the_window():
    cs = Coordsys(WCS, np.eye(4))
    cs.cache_time = 1.0
    for k in range(5000):
        cs.set_tf(trans(k), stamp=k * 0.01)
    stamps, tfs = cs.history()
    np.testing.assert_allclose(stamps, np.arange(4899, 5000) * 0.01)
    np.testing.assert_array_equal(tfs[:, 0, 3], np.arange(4899, 5000))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_bad_stamps_raise_and_change_nothing(bad):
    cs = Coordsys(WCS, trans(1.0))
    cs.set_tf(trans(2.0), stamp=2.0)
    with pytest.raises(ValueError, match="finite"):
        cs.set_tf(trans(3.0), stamp=bad)
    with pytest.raises(ValueError, match="finite"):
        cs.tf_at(bad)
    with pytest.raises(ValueError, match="finite"):
        mapCS(cs, WCS, stamp=bad)
    np.testing.assert_array_equal(cs.history()[0], [2.0])
    np.testing.assert_array_equal(cs.tf, trans(2.0))


def test_bad_tf_or_stamp_type_changes_nothing():
    cs = Coordsys(WCS, trans(1.0))
    bad = trans(1.0)
    bad[0, 0] = 2.0
    with pytest.raises(ValueError):
        cs.set_tf(bad, stamp=1.0)
    with pytest.raises(TypeError):
        cs.set_tf(trans(1.0), stamp="1.0")
    with pytest.raises(TypeError):
        cs.set_tf(trans(1.0), stamp=True)
    assert len(cs.history()[0]) == 0
    with pytest.raises(ValueError, match="WCS"):
        WCS.set_tf(np.eye(4), stamp=1.0)
    with pytest.raises(ValueError, match="latest"):
        mapCS(cs, WCS, stamp="now")


def test_clear_history_keeps_tf_and_cache_time():
    cs = Coordsys(WCS, np.eye(4))
    cs.cache_time = 3.0
    cs.set_tf(trans(1.0), stamp=1.0)
    cs.clear_history()
    assert len(cs.history()[0]) == 0
    np.testing.assert_array_equal(cs.tf, trans(1.0))
    assert cs.cache_time == 3.0
    np.testing.assert_array_equal(cs.tf_at(-5.0), trans(1.0))   # static again


@pytest.mark.parametrize("tr", [traits.Rigid3, traits.Affine3, traits.Offset3, traits.Rigid2])
def test_history_shape_per_traits(tr):
    rng = np.random.default_rng(1)
    cs = Coordsys(WCS, random_of(tr.name, rng), traits=tr)
    tfs = [random_of(tr.name, rng) for _ in range(3)]
    for k, tf in enumerate(tfs):
        cs.set_tf(tf, stamp=float(k))
    stamps, got = cs.history()
    assert got.shape == (3,) + tr.tf_shape
    np.testing.assert_array_equal(got, np.array(tfs))


def test_pickle_deepcopy_and_copy_keep_histories():
    root = Coordsys(WCS, np.eye(4), name="root")
    leaf = Coordsys(root, np.eye(4), name="leaf")
    root.cache_time = float("inf")
    leaf.cache_time = 4.0
    for t in range(5):
        root.set_tf(trans(t), stamp=float(t))
        leaf.set_tf(trans(0.0, t), stamp=float(t) + 0.5)
    for clone in (pickle.loads(pickle.dumps(leaf)), copy.deepcopy(leaf)):
        assert clone.cache_time == 4.0 and clone.parent.cache_time == float("inf")
        for a, b in ((clone, leaf), (clone.parent, root)):
            np.testing.assert_array_equal(a.history()[0], b.history()[0])
            np.testing.assert_array_equal(a.history()[1], b.history()[1])
        np.testing.assert_array_equal(mapCS(clone, WCS, stamp=2.25).tf,
                                      mapCS(leaf, WCS, stamp=2.25).tf)
        clone.set_tf(trans(9.0), stamp=9.0)       # independent of the original
        assert leaf.history()[0][-1] == 4.5
    np.testing.assert_array_equal(copy.copy(leaf).history()[0], leaf.history()[0])


def test_corrupt_pickled_history_refused():
    from ninpos._node import _restore_node
    local = np.eye(4).tobytes()
    stamps = np.array([2.0, 1.0]).tobytes()
    tfs = np.array([np.eye(4), np.eye(4)]).tobytes()
    with pytest.raises(ValueError, match="ascending"):
        _restore_node(0, local, None, None, (10.0, stamps, tfs))
    with pytest.raises(ValueError, match="history"):
        _restore_node(0, local, None, None, (-1.0, stamps, tfs))
    bad = np.array([np.eye(4) * 2, np.eye(4)]).tobytes()
    with pytest.raises(ValueError, match="transform"):
        _restore_node(0, local, None, None, (10.0, np.array([1.0, 2.0]).tobytes(), bad))


def test_long_chain_with_histories_frees_iteratively():
    parent = WCS
    for k in range(100_000):
        parent = Coordsys(parent, np.eye(4))
        if k % 1000 == 0:
            parent.set_tf(trans(1.0), stamp=1.0)
    del parent      # must not overflow the C stack


# -- tf_at and interpolation ------------------------------------------------------------


@pytest.mark.parametrize("tr", [traits.Rigid3, traits.Affine3, traits.Offset3, traits.Rigid2])
def test_tf_at_matches_reference_interpolation(tr):
    rng = np.random.default_rng(7)
    cs = Coordsys(WCS, random_of(tr.name, rng), traits=tr, name="x")
    stamps = np.sort(rng.uniform(0.0, 5.0, size=8))
    tfs = np.array([random_of(tr.name, rng) for _ in stamps])
    for t, tf in zip(stamps, tfs, strict=True):
        cs.set_tf(tf, stamp=t)
    for t in np.concatenate([stamps, rng.uniform(stamps[0], stamps[-1], size=50)]):
        np.testing.assert_allclose(cs.tf_at(t), ref_interp(tr.name, stamps, tfs, t),
                                   rtol=0, atol=1e-12)
    for k, t in enumerate(stamps):             # at a sample: that sample exactly
        np.testing.assert_array_equal(cs.tf_at(t), tfs[k])


def test_slerp_takes_the_shorter_path():
    # Two rotations about z, 170 and -170 degrees: the short way passes 180.
    a = np.eye(4)
    b = np.eye(4)
    a[:3, :3] = Rotation.from_euler("z", 170, degrees=True).as_matrix()
    b[:3, :3] = Rotation.from_euler("z", -170, degrees=True).as_matrix()
    cs = Coordsys(WCS, np.eye(4))
    cs.set_tf(a, stamp=0.0)
    cs.set_tf(b, stamp=1.0)
    mid = Rotation.from_matrix(cs.tf_at(0.5)[:3, :3])
    assert abs(abs(mid.as_euler("xyz", degrees=True)[2]) - 180.0) < 1e-9
    # whatever sign the quaternions come in, the path is the short one
    q = Rotation.from_matrix(b[:3, :3]).as_quat()
    np.testing.assert_allclose(Rotation.from_quat(-q).as_matrix(), b[:3, :3])
    np.testing.assert_allclose(cs.tf_at(0.25)[:3, :3],
                               Rotation.from_euler("z", 175, degrees=True).as_matrix(),
                               atol=1e-12)


def test_rigid2_takes_the_shorter_angle():
    def rot2(deg):
        a = np.radians(deg)
        return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0],
                         [0.0, 0.0, 1.0]])
    cs = Coordsys(WCS, np.eye(3), traits=traits.Rigid2)
    cs.set_tf(rot2(170.0), stamp=0.0)
    cs.set_tf(rot2(-170.0), stamp=1.0)
    np.testing.assert_allclose(cs.tf_at(0.5), rot2(180.0), atol=1e-12)
    np.testing.assert_allclose(cs.tf_at(0.25), rot2(175.0), atol=1e-12)


def test_tf_at_extrapolation_names_frame_stamp_and_range():
    cs = Coordsys(WCS, np.eye(4), name="arm")
    cs.set_tf(trans(1.0), stamp=1.0)
    np.testing.assert_array_equal(cs.tf_at(1.0), trans(1.0))   # a single sample
    with pytest.raises(ExtrapolationError) as info:
        cs.tf_at(1.5)
    assert isinstance(info.value, LookupError)
    msg = str(info.value)
    assert "'arm'" in msg and "1.5" in msg and "1.0" in msg
    assert (info.value.frame, info.value.stamp) == ("arm", 1.5)
    assert (info.value.oldest, info.value.newest) == (1.0, 1.0)
    cs.set_tf(trans(3.0), stamp=3.0)
    for t in (0.999, 3.001):
        with pytest.raises(ExtrapolationError, match="from 1.0 to 3.0"):
            cs.tf_at(t)
    e = pickle.loads(pickle.dumps(info.value))
    assert type(e) is ExtrapolationError and e.frame == "arm" and str(e) == msg


def test_static_node_and_wcs_answer_any_time():
    cs = Coordsys(WCS, trans(4.0))
    np.testing.assert_array_equal(cs.tf_at(-1e9), trans(4.0))
    np.testing.assert_array_equal(WCS.tf_at(3.0), np.eye(4))
    assert WCS.history()[0].shape == (0,)


# -- stamped walks ----------------------------------------------------------------------


def make_tree(rng, samples=20, locked=True):
    """world - a - b - c, and a - d - e; every node with samples at random
    stamps in [0, 10]; some nodes locked (locks must be ignored)."""
    a = Coordsys(WCS, rigid(rng), name="a")
    b = Coordsys(a, rigid(rng), name="b")
    c = Coordsys(b, rigid(rng), name="c")
    d = Coordsys(a, rigid(rng), name="d")
    e = Coordsys(d, rigid(rng), name="e")
    static = Coordsys(e, rigid(rng), name="static")
    for cs in (a, b, c, d, e):
        for t in np.concatenate([[0.0, 10.0], rng.uniform(0, 10, size=samples - 2)]):
            cs.set_tf(rigid(rng), stamp=t)
    if locked:
        b.lock()
        e.lock()
        b.tf = rigid(rng)     # the lock now caches a stale present
        a.tf = rigid(rng)
    return a, b, c, d, e, static


def product_of_tf_at(cs, t):
    m = np.eye(4)
    while not cs.is_wcs:
        m = cs.tf_at(t) @ m
        cs = cs.parent
    return m


def test_stamped_walks_are_products_of_tf_at_locks_ignored():
    rng = np.random.default_rng(3)
    a, b, c, d, e, static = make_tree(rng)
    assert b.locked and e.locked
    for t in rng.uniform(0, 10, size=20):
        for src, dst in ((c, static), (static, c), (c, WCS), (WCS, e), (c, b), (b, c),
                         (c, c), (static, d)):
            want = np.linalg.inv(product_of_tf_at(dst, t)) @ product_of_tf_at(src, t)
            got = mapCS(src, dst, stamp=t)
            assert got.stamp == t and got.src_stamp == t
            np.testing.assert_allclose(got.tf, want, atol=1e-9)
        np.testing.assert_allclose(c.tf_to_WCS(stamp=t), product_of_tf_at(c, t), atol=1e-9)
    # present-time walks still use the locks
    assert mapCS(c, WCS).stamp is None
    np.testing.assert_array_equal(mapCS(c, WCS).tf, c.tf_to_WCS())


def test_stamped_walk_extrapolation_and_out_untouched():
    rng = np.random.default_rng(4)
    a, b, c, d, e, static = make_tree(rng, locked=False)
    out = np.full((4, 4), 7.0)
    c.set_tf(rigid(rng), stamp=11.0)
    b.set_tf(rigid(rng), stamp=11.0)       # only 'a' on the way lacks 10.5
    with pytest.raises(ExtrapolationError, match="'a'") as info:
        c.tf_to_WCS(out=out, stamp=10.5)
    assert info.value.frame == "a" and info.value.newest == 10.0
    np.testing.assert_array_equal(out, 7.0)
    with pytest.raises(ExtrapolationError, match="'c'"):
        mapCS(c, b, stamp=-1.0)
    mapCS(c, b, stamp=5.0, hop_limit=1)
    with pytest.raises(ninpos.HopLimitExceededError):
        mapCS(c, WCS, stamp=5.0, hop_limit=2)


def test_latest_is_newest_common_time():
    a = Coordsys(WCS, np.eye(4), name="a")
    b = Coordsys(a, np.eye(4), name="b")
    s = Coordsys(b, trans(0.5), name="static")
    for t in (1.0, 2.0, 3.0, 4.0):
        a.set_tf(trans(t), stamp=t)
    for t in (0.0, 1.5, 2.5):
        b.set_tf(trans(0.0, t), stamp=t)
    got = mapCS(s, WCS, stamp="latest")
    assert got.stamp == 2.5            # min of the newest stamps (tf2's time 0)
    np.testing.assert_allclose(got.tf, mapCS(s, WCS, stamp=2.5).tf)
    assert mapCS(b, a, stamp="latest").stamp == 2.5
    assert mapCS(a, WCS, stamp="latest").stamp == 4.0
    # a path of static nodes alone gives the present, with stamp None
    other = Coordsys(WCS, trans(3.0))
    t = mapCS(other, WCS, stamp="latest")
    assert t.stamp is None
    np.testing.assert_array_equal(t.tf, trans(3.0))
    # no shared time
    b.clear_history()
    b.set_tf(trans(0.0), stamp=9.0)
    with pytest.raises(ExtrapolationError, match="share no time"):
        mapCS(s, WCS, stamp="latest")


def test_time_travel_is_two_lookups_through_the_fixed_frame():
    rng = np.random.default_rng(5)
    a, b, c, d, e, static = make_tree(rng)
    t_a, t_b = 2.0, 7.5
    got = mapCS(c, e, stamp=t_b, src_stamp=t_a, fixed=WCS)
    # tf2: target_in_fixed(t_b)^-1 @ source_in_fixed(t_a)
    want = np.linalg.inv(product_of_tf_at(e, t_b)) @ product_of_tf_at(c, t_a)
    np.testing.assert_allclose(got.tf, want, atol=1e-9)
    assert (got.stamp, got.src_stamp) == (t_b, t_a)
    via_a = mapCS(c, e, stamp=t_b, src_stamp=t_a, fixed=a)
    want = (mapCS(a, e, stamp=t_b) @ mapCS(c, a, stamp=t_a)).tf
    np.testing.assert_allclose(via_a.tf, want, atol=1e-12)
    inv = got.inverse()
    assert (inv.stamp, inv.src_stamp) == (t_a, t_b)
    with pytest.raises(TypeError, match="together"):
        mapCS(c, e, stamp=1.0, src_stamp=2.0)
    with pytest.raises(TypeError, match="together"):
        mapCS(c, e, src_stamp=2.0, fixed=a)
    t = pickle.loads(pickle.dumps(got))
    assert (t.stamp, t.src_stamp) == (t_b, t_a)


def test_stamped_walk_other_traits():
    rng = np.random.default_rng(6)
    for tr in (traits.Rigid2, traits.Offset3, traits.Affine3):
        a = Coordsys(WCS, random_of(tr.name, rng), traits=tr)
        b = Coordsys(a, random_of(tr.name, rng), traits=tr)
        for t in (0.0, 1.0, 2.0):
            a.set_tf(random_of(tr.name, rng), stamp=t)
            b.set_tf(random_of(tr.name, rng), stamp=t + 0.5)
        got = mapCS(b, WCS, stamp=1.25).tf
        want = tr.compose(a.tf_at(1.25), b.tf_at(1.25))
        np.testing.assert_allclose(got, want, atol=1e-9)
        np.testing.assert_allclose(tf_series(b, WCS, [1.25, 0.75])[0], want, atol=1e-12)


# -- tf_series ---------------------------------------------------------------------------


def test_tf_series_equals_a_loop_of_stamped_mapcs():
    rng = np.random.default_rng(8)
    a, b, c, d, e, static = make_tree(rng)
    for stamps in (np.sort(rng.uniform(0, 10, 200)), rng.uniform(0, 10, 200),
                   np.array([5.0]), np.linspace(0, 10, 101)):
        got = tf_series(c, static, stamps)
        assert got.shape == (len(stamps), 4, 4)
        for k, t in enumerate(stamps):
            np.testing.assert_array_equal(got[k], mapCS(c, static, stamp=t).tf)
    out = np.empty((3, 4, 4))
    assert tf_series(c, WCS, [1.0, 2.0, 3.0], out=out) is out
    assert tf_series(c, WCS, np.array([], dtype=float)).shape == (0, 4, 4)


def test_tf_series_bad_stamps_and_out():
    a = Coordsys(WCS, np.eye(4))
    a.set_tf(trans(0.0), stamp=0.0)
    a.set_tf(trans(1.0), stamp=1.0)
    for bad in ([[0.5]], [0.5, float("nan")], [float("inf")], 0.5):
        with pytest.raises(ValueError, match="stamps"):
            tf_series(a, WCS, bad)
    for bad in (["a"], [0.5j]):     # dtypes transforms refuse: TypeError, as there
        with pytest.raises(TypeError, match="stamps must be a real numeric array"):
            tf_series(a, WCS, bad)
    for out in (np.empty((2, 4, 4), dtype=np.float32), np.empty((3, 4, 4)),
                np.empty((4, 4, 2)).transpose(2, 0, 1)):
        with pytest.raises(ValueError, match="out"):
            tf_series(a, WCS, [0.5, 0.6], out=out)


def test_tf_series_extrapolation_leaves_out_untouched():
    a = Coordsys(WCS, np.eye(4), name="a")
    a.set_tf(trans(0.0), stamp=0.0)
    a.set_tf(trans(1.0), stamp=1.0)
    out = np.full((3, 4, 4), 7.0)
    with pytest.raises(ExtrapolationError, match="'a'") as info:
        tf_series(a, WCS, [0.5, 2.0, 0.2], out=out)
    assert info.value.stamp == 2.0
    np.testing.assert_array_equal(out, 7.0)


def test_tf_series_other_traits_shapes():
    rng = np.random.default_rng(9)
    for tr in (traits.Rigid2, traits.Offset3, traits.Affine3):
        a = Coordsys(WCS, random_of(tr.name, rng), traits=tr)
        for t in range(4):
            a.set_tf(random_of(tr.name, rng), stamp=float(t))
        stamps = [0.5, 2.75, 3.0]
        got = tf_series(a, WCS, stamps)
        assert got.shape == (3,) + tr.tf_shape
        for k, t in enumerate(stamps):
            np.testing.assert_array_equal(got[k], a.tf_at(t))
        out = np.zeros((3,) + tr.tf_shape)
        tf_series(a, WCS, stamps, out=out)
        np.testing.assert_array_equal(out, got)


# -- stamped values ----------------------------------------------------------------------


def test_stamped_values_map_at_their_stamp_and_keep_it():
    a = Coordsys(WCS, np.eye(4), name="a")
    for t in (0.0, 1.0, 2.0):
        a.set_tf(trans(t), stamp=t)
    p = a.point([0.0, 1.0, 0.0], stamp=1.5)
    assert p.stamp == 1.5
    w = p.to(WCS)
    assert w.stamp == 1.5
    np.testing.assert_allclose(w.q, [1.5, 1.0, 0.0])
    np.testing.assert_allclose(p.q_in(WCS), [1.5, 1.0, 0.0])
    np.testing.assert_allclose(a.point([0.0, 0.0, 0.0]).q_in(WCS), [2.0, 0.0, 0.0])
    c = a.cloud(np.zeros((2, 3)), stamp=0.5)
    wc = c.to(WCS)
    assert wc.stamp == 0.5 and c[0].stamp == 0.5 and c[0:1].stamp == 0.5
    np.testing.assert_allclose(wc.array, [[0.5, 0, 0], [0.5, 0, 0]])
    np.testing.assert_allclose(c.array_in(WCS), wc.array)
    with pytest.raises(ExtrapolationError):
        a.point(stamp=5.0).to(WCS)
    with pytest.raises(ValueError, match="finite"):
        a.point(stamp=float("nan"))
    q = pickle.loads(pickle.dumps(p))
    assert q.stamp == 1.5
    assert pickle.loads(pickle.dumps(c)).stamp == 0.5
    assert "1.5" in repr(p)


def test_stamped_values_refuse_to_mix_and_to_mismatched_transforms():
    a = Coordsys(WCS, np.eye(4), name="a")
    for t in (0.0, 1.0, 2.0):
        a.set_tf(trans(t), stamp=t)
    p = a.point([1.0, 0.0, 0.0], stamp=1.0)
    q = WCS.point([0.0, 0.0, 0.0], stamp=2.0)
    with pytest.raises(ValueError, match="stamped"):
        p - q
    with pytest.raises(ValueError, match="stamped"):
        p + WCS.vector([1.0, 0.0, 0.0], stamp=2.0)
    # the same stamp: mapped at it
    d = p - WCS.point([0.0, 0.0, 0.0], stamp=1.0)
    assert d.stamp == 1.0
    np.testing.assert_allclose(d.q, [2.0, 0.0, 0.0])
    # unstamped operand: the stamped one's time
    d = WCS.point([0.0, 0.0, 0.0]) - p
    assert d.stamp == 1.0
    np.testing.assert_allclose(d.q, [-2.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="stamp"):
        mapCS(a, WCS, stamp=2.0)(p)
    with pytest.raises(ValueError, match="stamp"):
        mapCS(a, WCS, stamp=2.0)(a.cloud(np.zeros((1, 3)), stamp=1.0))
    # a present-time transform maps a stamped value only on a static path
    # (which keeps the stamp); ``a`` holds samples
    with pytest.raises(ValueError, match=r"value\.to\(dst\)"):
        mapCS(a, WCS)(p)
    s = Coordsys(WCS, trans(3.0))
    assert mapCS(s, WCS)(s.point(stamp=1.0)).stamp == 1.0
    assert mapCS(a, WCS, stamp=1.0)(a.point()).stamp == 1.0
    assert p != a.point([1.0, 0.0, 0.0])


def test_rotations_agree_with_pytransform3d_temporal_manager():
    # pytransform3d interpolates by ScLERP: its rotation is the slerp (the
    # same thing), its translation follows the screw (not the same between
    # samples, the same at them).
    why = "needs pytransform3d (pip install 'ninpos[test-peers]')"
    tm_mod = pytest.importorskip("pytransform3d.transform_manager", reason=why)
    trajectories = pytest.importorskip("pytransform3d.trajectories", reason=why)
    rng = np.random.default_rng(11)
    stamps = np.linspace(0.0, 1.0, 6)
    tfs = [np.array([rigid(rng) for _ in stamps]) for _ in range(2)]
    tm = tm_mod.TemporalTransformManager()
    a = Coordsys(WCS, np.eye(4))
    b = Coordsys(a, np.eye(4))
    for cs, m in zip((a, b), tfs, strict=True):
        for t, tf in zip(stamps, m, strict=True):
            cs.set_tf(tf, stamp=t)
    tm.add_transform("a", "world", tm_mod.NumpyTimeseriesTransform(
        stamps, trajectories.pqs_from_transforms(tfs[0])))
    tm.add_transform("b", "a", tm_mod.NumpyTimeseriesTransform(
        stamps, trajectories.pqs_from_transforms(tfs[1])))
    for t in np.concatenate([stamps, rng.uniform(0.0, 1.0, 10)]):
        want = tm.get_transform_at_time("b", "world", t)
        got = mapCS(b, WCS, stamp=t).tf
        np.testing.assert_allclose(got[:3, :3], want[:3, :3], atol=1e-9)
        if t in stamps:
            np.testing.assert_allclose(got, want, atol=1e-9)
