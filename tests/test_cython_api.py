"""The C API (``ninpos/capi.pxd``) used the way a downstream extension does.

The ``consumer`` fixture (``tests/conftest.py``) is
``tests/consumer/ninpos_consumer.pyx``, built once per session by
``tests/consumer/build.py`` with ``sys.executable`` and
``include_path=[ninpos.get_include()]`` (so it works against an in-place
build, an editable install and an installed wheel alike); the tests compare
what it computes inside ``with nogil:`` with the Python API and with plain
NumPy / SciPy.
"""

from pathlib import Path

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Affine3, Coordsys, HopLimitExceededError, Rigid2, mapCS

from helpers import rigid


def _chain(depth, rng, parent=WCS):
    """A chain of ``depth`` random rigid nodes under ``parent``: (leaf, locals)."""
    locs = []
    cs = parent
    for _ in range(depth):
        m = rigid(rng)
        cs = Coordsys(cs, m)
        locs.append(m)
    return cs, locs


def _numpy_world(locs):
    w = np.eye(4)
    for m in locs:   # root first
        w = w @ m
    return w


# -- handles and constants ---------------------------------------------------------------

def test_status_codes_match_documented_values(consumer):
    codes = consumer.status_codes()
    assert codes == dict(POS_OK=0, POS_ERR_HOP_LIMIT=1, POS_ERR_SINGULAR=2, POS_ERR_NONFINITE=3,
                         POS_ERR_LAST_ROW=4, POS_ERR_NOT_ORTHONORMAL=5, POS_ERR_REFLECTION=6,
                         POS_ERR_NOT_PLANAR=7, POS_ERR_NOMEM=8, POS_ERR_KIND=32,
                         POS_ERR_ARG=33, POS_RIGID3=0, POS_AFFINE3=1, POS_OFFSET3=2,
                         POS_RIGID2=3)
    assert consumer.default_hop_limit() == ninpos.pos_offset_default_hop_limit
    assert consumer.CAPI_VERSION >= 2          # 2: pos_model_jacobian


def test_node_of_wcs_is_null_and_bad_object_raises(consumer):
    assert consumer.is_null(WCS)
    assert consumer.is_null(Coordsys())
    assert not consumer.is_null(Coordsys(WCS, np.eye(4)))
    with pytest.raises(TypeError, match="expected a ninpos Coordsys or WCS, got list"):
        consumer.is_null([1, 2])
    with pytest.raises(TypeError, match="got NoneType"):
        consumer.walk(None)


# -- walks -------------------------------------------------------------------------------

@pytest.mark.parametrize("depth", [0, 1, 5, 40])
def test_walk_matches_tf_to_wcs_and_numpy(consumer, depth):
    rng = np.random.default_rng(depth)
    leaf, locs = _chain(depth, rng)
    rc, m = consumer.walk(leaf)
    assert rc == 0
    np.testing.assert_allclose(m, _numpy_world(locs), atol=1e-12)
    if depth:
        np.testing.assert_array_equal(m, leaf.tf_to_WCS())
    assert consumer.walk_checked(leaf, 1024) == m


def test_walk_hop_limit_status_and_checked_raise(consumer):
    leaf, _ = _chain(5, np.random.default_rng(1))
    assert consumer.walk(leaf, 5)[0] == 0
    assert consumer.walk(leaf, 4) == (1, None)
    assert consumer.walk(leaf, -1 - 1)[0] == 33       # negative limit: POS_ERR_ARG
    with pytest.raises(HopLimitExceededError, match="hop_limit=4"):
        consumer.walk_checked(leaf, 4)
    with pytest.raises(ValueError, match="hop_limit=-3"):
        consumer.walk_checked(leaf, -3)
    # Locked: the walk stops at the lock, 0 hops.
    leaf.lock()
    assert consumer.walk(leaf, 0)[0] == 0
    leaf.unlock()


def test_walk_stops_at_locked_ancestor(consumer):
    rng = np.random.default_rng(2)
    mid, _ = _chain(3, rng)
    leaf, _ = _chain(2, rng, mid)
    mid.lock()
    before = np.asarray(consumer.walk(leaf)[1])
    mid.parent.tf = rigid(rng)           # moves above the lock are not seen
    np.testing.assert_array_equal(consumer.walk(leaf)[1], before)
    np.testing.assert_array_equal(consumer.walk(leaf)[1], leaf.tf_to_WCS())
    assert consumer.walk(leaf, 2)[0] == 0  # 2 hops to the locked node
    mid.unlock()


def test_map_matches_mapcs_and_numpy(consumer):
    rng = np.random.default_rng(3)
    root, rl = _chain(3, rng)
    a, al = _chain(4, rng, root)
    b, bl = _chain(2, rng, root)
    rc, m = consumer.map_cs(a, b)
    assert rc == 0
    ref = np.linalg.inv(_numpy_world(rl + bl)) @ _numpy_world(rl + al)
    np.testing.assert_allclose(m, ref, atol=1e-12)
    np.testing.assert_allclose(m, mapCS(a, b).tf, atol=1e-15)
    np.testing.assert_allclose(consumer.map_cs(a, WCS)[1], a.tf_to_WCS(), atol=1e-15)
    np.testing.assert_allclose(consumer.map_cs(WCS, a)[1], a.tf_from_WCS(), atol=1e-12)
    assert consumer.map_cs(WCS, WCS)[1] == np.eye(4).tolist()
    # Each side counts its own hops to the common ancestor.
    assert consumer.map_cs(a, b, 4)[0] == 0
    assert consumer.map_cs(a, b, 3)[0] == 1
    with pytest.raises(HopLimitExceededError, match="hop_limit=3"):
        consumer.map_checked(a, b, 3)


def test_map_across_traits_is_kind_error(consumer):
    a = Coordsys(WCS, np.eye(4))
    b = Coordsys(WCS, np.eye(3), traits=Rigid2)
    assert consumer.map_cs(a, b) == (32, None)
    with pytest.raises(TypeError, match="mismatched traits"):
        consumer.map_checked(a, b, 10)


def test_affine_map_inverts_generally(consumer):
    s = np.diag([2.0, 3.0, 0.5, 1.0])
    s[:3, 3] = [1.0, -2.0, 0.25]
    a = Coordsys(WCS, np.eye(4), traits=Affine3)
    b = Coordsys(WCS, s, traits=Affine3)
    np.testing.assert_allclose(consumer.map_cs(a, b)[1], np.linalg.inv(s), atol=1e-14)


def test_prange_walks_match_serial(consumer):
    rng = np.random.default_rng(4)
    root, _ = _chain(10, rng)
    handles = [_chain(int(d), rng, root)[0] for d in rng.integers(0, 30, size=64)]
    handles.append(WCS)
    rcs, out = consumer.walk_prange(handles)
    assert rcs.tolist() == [0] * len(handles)
    for cs, m in zip(handles, out, strict=True):
        np.testing.assert_array_equal(m, Coordsys(cs).tf_to_WCS() if cs != WCS else np.eye(4))
    rcs, _ = consumer.walk_prange(handles, 10)
    assert set(rcs.tolist()) == {0, 1}


def test_walk_many_returns_the_walk(consumer):
    leaf, locs = _chain(20, np.random.default_rng(5))
    np.testing.assert_allclose(consumer.walk_many(leaf, 3), _numpy_world(locs), atol=1e-12)
    np.testing.assert_allclose(consumer.plain_chain_many(np.array(locs[::-1]).reshape(20, 16), 3),
                               _numpy_world(locs), atol=1e-12)


# -- points ------------------------------------------------------------------------------

@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("vector", [False, True])
def test_map_points_matches_numpy(consumer, dtype, vector):
    rng = np.random.default_rng(6)
    a, _ = _chain(3, rng)
    b, _ = _chain(2, rng)
    pts = rng.normal(size=(257, 3)).astype(dtype)
    pts[5] = np.nan
    m = mapCS(a, b).tf
    ref = pts.astype(np.float64) @ m[:3, :3].T + (0.0 if vector else m[:3, 3])
    out = consumer.map_points(a, b, pts.copy(), vector)
    assert out.dtype == dtype
    tol = 1e-12 if dtype == np.float64 else 1e-5
    np.testing.assert_allclose(out, ref.astype(dtype), rtol=tol, atol=tol)
    assert np.isnan(out[5]).all()
    assert consumer.map_points(a, b, np.empty((0, 3), dtype)).shape == (0, 3)
    # The same kernel as a C-contiguous CoordCloud: the same bits.
    cloud = a.cloud(pts, vector=vector)
    np.testing.assert_array_equal(out, cloud.array_in(b))


def test_map_points_negative_count_is_arg_error(consumer):
    p = np.zeros((2, 3))
    out = np.full((2, 3), 7.0)
    assert consumer.map_points_status(p, out, np.eye(4), -1) == 33
    np.testing.assert_array_equal(out, 7.0)


# -- kernels -----------------------------------------------------------------------------

def test_compose_invert_check_against_numpy(consumer):
    rng = np.random.default_rng(7)
    a, b = rigid(rng), rigid(rng)
    np.testing.assert_allclose(consumer.compose(a, b), a @ b, atol=1e-14)
    rc, inv = consumer.invert(a, 0)
    assert rc == 0
    np.testing.assert_allclose(inv, np.linalg.inv(a), atol=1e-12)
    sing = np.eye(4)
    sing[2, 2] = 0.0
    assert consumer.invert(sing, 1) == (2, None)
    assert consumer.invert(a, 9)[0] == 32
    assert consumer.check(a, 0) == 0
    scaled = a.copy()
    scaled[:3, :3] *= 2.0
    assert consumer.check(scaled, 0) == 5
    assert consumer.check(scaled, 1) == 0
    assert consumer.check(np.diag([1.0, 1.0, -1.0, 1.0]), 0) == 6
    bad = a.copy()
    bad[3, 0] = 1e-3
    assert consumer.check(bad, 0) == 4
    bad = a.copy()
    bad[0, 3] = np.inf
    assert consumer.check(bad, 1) == 3


# -- node state --------------------------------------------------------------------------

def test_set_local_validates_moves_and_bumps_version(consumer):
    rng = np.random.default_rng(8)
    parent, _ = _chain(2, rng)
    cs = Coordsys(parent, rigid(rng))
    old = cs.tf
    v0 = consumer.state(cs)["version"]
    scaled = old.copy()
    scaled[:3, :3] *= 2.0
    assert consumer.set_local(cs, scaled) == 5      # not a rotation: rejected
    np.testing.assert_array_equal(cs.tf, old)
    assert consumer.state(cs)["version"] == v0
    new = rigid(rng)
    assert consumer.set_local(cs, new) == 0
    np.testing.assert_array_equal(cs.tf, new)
    np.testing.assert_allclose(cs.tf_to_WCS(), parent.tf_to_WCS() @ new, atol=1e-12)
    st = consumer.state(cs)
    assert st["version"] > v0 and st["version"] == st["epoch"]
    assert consumer.get_local(cs) == (0, new.tolist())
    assert consumer.get_local(WCS) == (33, None)
    assert consumer.set_local(WCS, new) == 33


def test_lock_unlock_through_capi(consumer):
    rng = np.random.default_rng(9)
    cs, _ = _chain(4, rng)
    assert consumer.lock(cs, 3) == 1 and not cs.locked     # needs 4 hops
    assert consumer.lock(cs, 4) == 0 and cs.locked
    cached = cs.tf_to_WCS()
    cs.tf = rigid(rng)
    np.testing.assert_array_equal(cs.tf_to_WCS(), cached)
    assert consumer.state(cs)["locked"] == 1
    v = consumer.state(cs)["version"]
    assert consumer.unlock(cs) == 0 and not cs.locked
    assert consumer.state(cs)["version"] > v
    assert consumer.lock(WCS, 4) == 33 and consumer.unlock(WCS) == 33


def test_depth_kind_parent(consumer):
    rng = np.random.default_rng(10)
    mid, _ = _chain(3, rng)
    leaf = Coordsys(mid, np.eye(4))
    st = consumer.state(leaf)
    assert (st["depth"], st["kind"], st["coordsys_kind"]) == (4, 0, 0) == (leaf.depth, 0, 0)
    assert consumer.parent_is(leaf, mid) and not st["parent_is_null"]
    r2 = Coordsys(WCS, np.eye(3), traits=Rigid2)
    assert consumer.state(r2)["kind"] == 3 and consumer.state(r2)["parent_is_null"]
    w = consumer.state(Coordsys(traits=Rigid2))
    assert (w["depth"], w["kind"], w["coordsys_kind"], w["version"]) == (0, -1, 3, 0)


@pytest.mark.parametrize(("status", "exc", "match"), [
    (1, HopLimitExceededError, "consumer exceeded hop_limit=7"),
    (2, ValueError, "singular"),
    (5, ValueError, "consumer rotation part is not orthonormal"),
    (8, MemoryError, "consumer"),
    (32, TypeError, "mismatched traits"),
    (33, ValueError, "bad argument"),
])
def test_raise_status(consumer, status, exc, match):
    with pytest.raises(exc, match=match):
        consumer.raise_status(status)
    assert consumer.raise_status(0) is None


def test_frames_and_model_through_capi(consumer):
    """Registries and robot models (docs/design.md, "Named frames and robot
    models"): one-pass poses and joint values from a double*, without the GIL."""
    rng = np.random.default_rng(21)
    fr = ninpos.Frames()
    names = ["world"]
    for i in range(50):
        fr.add(f"f{i}", names[rng.integers(len(names))], rigid(rng))
        names.append(f"f{i}")
    fr["f3"].lock()
    rc, poses = consumer.frames_poses(fr)
    assert rc == 0
    np.testing.assert_array_equal(poses, fr.poses())
    assert consumer.frames_poses(fr, 3)[0] == consumer.status_codes()["POS_ERR_ARG"]
    assert consumer.model_nq(fr) == -1
    with pytest.raises(TypeError):
        consumer.frames_poses(Coordsys(WCS, np.eye(4)))

    model = ninpos.load_urdf(Path(ninpos.__file__).parent / "data" / "arm.urdf")
    Q = np.stack([model.random_q(rng) for _ in range(5)])
    status, out = consumer.model_control_loop(model, Q)
    assert (status == 0).all()
    np.testing.assert_array_equal(model.q, Q[-1])
    np.testing.assert_allclose(out, model.poses(Q), atol=1e-12)
    assert consumer.model_nq(model) == model.nq
    codes = consumer.status_codes()
    bad = Q[:2].copy()
    bad[1, 2] = np.nan
    status, _ = consumer.model_control_loop(model, bad)
    assert status[1, 0] == codes["POS_ERR_NONFINITE"]
    np.testing.assert_array_equal(model.q, bad[0])        # unchanged by the refused row
    status, _ = consumer.model_control_loop(model, np.zeros((1, model.nq + 1)))
    assert status[0, 0] == codes["POS_ERR_ARG"]
    status, _ = consumer.model_control_loop(fr, np.zeros((1, 2)))
    assert status[0, 0] == codes["POS_ERR_ARG"]


def test_model_jacobian_through_capi(consumer):
    """pos_model_jacobian: frames by position in iteration order, the three
    frames, the present q, and statuses for what it refuses (out untouched)."""
    model = ninpos.load_urdf(Path(ninpos.__file__).parent / "data" / "arm.urdf")
    assert consumer.jacobian_frames() == (0, 1, 2)
    rng = np.random.default_rng(8)
    Q = np.stack([model.random_q(rng) for _ in range(4)])
    k = model.names.index("tool")
    for code, frame in enumerate(("world", "local", "aligned")):
        status, out = consumer.model_jacobians(model, k, Q, code)
        assert not status.any()
        np.testing.assert_array_equal(out, model.jacobian("tool", Q, frame=frame))
    model.set_q(Q[1])
    status, out = consumer.model_jacobians(model, k, None, 2)
    assert not status.any()
    np.testing.assert_array_equal(out[0], model.jacobian("tool", frame="aligned"))
    ARG, NONFINITE = 33, 3
    for args, code in [((len(model), Q, 0), ARG), ((-1, Q, 0), ARG), ((k, Q, 3), ARG),
                       ((k, Q[:, :-1], 0), ARG),
                       ((k, np.full((1, model.nq), np.nan), 0), NONFINITE)]:
        status, out = consumer.model_jacobians(model, *args)
        assert (status == code).all(), args
        np.testing.assert_array_equal(out, -7.0)
    fr = ninpos.Frames()
    status, _ = consumer.model_jacobians(fr, 0, np.zeros((1, 1)), 0)
    assert (status == ARG).all()


def test_model_jacobian_of_a_floating_base_through_capi(consumer):
    """With free joints (nv < nq) ``out`` receives a row-major (6, nv); a
    zero quaternion is POS_ERR_NONFINITE, ``out`` untouched."""
    model = ninpos.load_urdf(Path(ninpos.__file__).parent / "data" / "arm.urdf",
                             floating_base=True)
    nq, nv = model.nq, model.nv
    assert nv == nq - 1
    Q = np.stack([model.random_q(s) for s in range(3)])
    k = model.names.index("tool")
    for code, frame in enumerate(("world", "local", "aligned")):
        status, out = consumer.model_jacobians(model, k, Q, code)
        assert not status.any()
        flat = out.reshape(3, 6 * nq)
        np.testing.assert_array_equal(flat[:, :6 * nv].reshape(3, 6, nv),
                                      model.jacobian("tool", Q, frame=frame))
        np.testing.assert_array_equal(flat[:, 6 * nv:], -7.0)
    bad = Q[:1].copy()
    bad[0, 3:7] = 0.0
    status, out = consumer.model_jacobians(model, k, bad, 0)
    assert (status == 3).all()                  # POS_ERR_NONFINITE
    np.testing.assert_array_equal(out, -7.0)


# -- stamped walks (docs/design.md, "Named frames and robot models") ---------------------

def _stamped_chain(rng, depth=4, kind=None):
    """A chain with random samples at stamps 0..4 on every second node."""
    from helpers import random_tf
    tr = ninpos.Rigid3 if kind is None else kind
    nodes, cs = [], Coordsys(traits=tr)
    for d in range(depth):
        cs = Coordsys(cs, random_tf(tr, rng))
        if d % 2 == 0:
            for t in (0.0, 2.0, 1.0, 4.0):
                cs.set_tf(random_tf(tr, rng), stamp=t)
        nodes.append(cs)
    return nodes


def test_extrapolation_code_and_raise(consumer):
    assert consumer.extrapolation_code() == 10
    with pytest.raises(ninpos.ExtrapolationError, match="consumer"):
        consumer.raise_status(10)


def test_map_at_matches_stamped_mapcs(consumer):
    rng = np.random.default_rng(11)
    nodes = _stamped_chain(rng)
    other = Coordsys(nodes[1], rigid(rng))
    other.set_tf(rigid(rng), stamp=0.5)
    other.set_tf(rigid(rng), stamp=3.5)
    nodes[2].lock()                                 # locks play no part in a stamped walk
    for t in (0.5, 1.0, 1.7, 3.5):
        for a, b in [(nodes[-1], WCS), (nodes[-1], other), (WCS, other), (other, nodes[0])]:
            rc, m = consumer.map_at(a, b, t)
            assert rc == 0
            np.testing.assert_array_equal(m, mapCS(a, b, stamp=t).tf)
        np.testing.assert_array_equal(consumer.map_at_checked(other, nodes[-1], t),
                                      mapCS(other, nodes[-1], stamp=t).tf)
    rc, m = consumer.map_at(nodes[-1], other, 4.0)  # other holds [0.5, 3.5]
    assert rc == 10 and np.all(np.asarray(m) == 7.0)
    with pytest.raises(ninpos.ExtrapolationError):
        consumer.map_at_checked(nodes[-1], other, 4.0)
    for t in (np.nan, np.inf):
        rc, m = consumer.map_at(nodes[-1], WCS, t)
        assert rc == 33 and np.all(np.asarray(m) == 7.0)
    assert consumer.map_at(nodes[-1], WCS, 1.0, 1)[0] == 1          # hop limit
    assert consumer.map_at(nodes[-1], Coordsys(Coordsys(traits=Affine3), np.eye(4)),
                           1.0)[0] == 32


@pytest.mark.parametrize("kind", [ninpos.Rigid3, ninpos.Affine3, ninpos.Offset3, Rigid2])
def test_tf_series_matches_python_and_map_at(consumer, kind):
    rng = np.random.default_rng(12)
    nodes = _stamped_chain(rng, kind=kind)
    stamps = np.sort(rng.uniform(0.0, 4.0, 50))
    out = np.full((50, 4, 4), 7.0)
    assert consumer.tf_series(nodes[-1], nodes[0], stamps, out) == 0
    ref = ninpos.tf_series(nodes[-1], nodes[0], stamps)
    for k, t in enumerate(stamps):
        rc, m = consumer.map_at(nodes[-1], nodes[0], t)
        assert rc == 0
        np.testing.assert_allclose(out[k], m, rtol=0, atol=1e-12)
    if kind.tf_shape == (4, 4):
        np.testing.assert_array_equal(out, ref)
    elif kind.tf_shape == (3,):
        np.testing.assert_array_equal(out[:, :3, 3], ref)
    else:
        np.testing.assert_array_equal(out[:, [0, 1, 3]][:, :, [0, 1, 3]], ref)


def test_tf_series_errors_leave_out_untouched(consumer):
    rng = np.random.default_rng(13)
    nodes = _stamped_chain(rng)
    out = np.full((3, 4, 4), 7.0)
    assert consumer.tf_series(nodes[-1], WCS, np.array([1.0, 9.0, 2.0]), out) == 10
    assert consumer.tf_series(nodes[-1], WCS, np.array([1.0, np.nan, 2.0]), out) == 33
    assert consumer.tf_series(nodes[-1], Coordsys(Coordsys(traits=Rigid2), np.eye(3)),
                              np.ones(3), out) == 32
    assert (out == 7.0).all()
    assert consumer.tf_series_raw(nodes[-1], WCS, -1) == 33
    assert consumer.tf_series_raw(nodes[-1], WCS, 2) == 33
    assert consumer.tf_series_raw(nodes[-1], WCS, 0) == 0
    # An interpolated Affine3 destination that cannot be inverted: singular.
    flip = Coordsys(Coordsys(traits=Affine3), np.eye(4))
    flip.set_tf(np.eye(4), stamp=0.0)
    flip.set_tf(np.diag([-1.0, 1.0, 1.0, 1.0]), stamp=1.0)
    assert consumer.tf_series(WCS, flip, np.array([0.0, 0.5, 1.0]), out) == 2
    assert (out == 7.0).all()
    assert consumer.tf_series(WCS, WCS, np.array([1.0]), out) == 0
    np.testing.assert_array_equal(out[0], np.eye(4))


def test_tf_series_while_python_records_samples(consumer):
    # pos_tf_series copies under the GIL: a writer appending samples (and
    # pruning the old ones) meanwhile never makes it read freed memory.
    import threading
    rng = np.random.default_rng(14)
    leaf = Coordsys(WCS, rigid(rng))
    leaf.cache_time = 1.0
    for t in np.arange(0.0, 1.0, 0.01):
        leaf.set_tf(rigid(rng), stamp=t)
    tfs = [rigid(rng) for _ in range(64)]
    stop = threading.Event()
    start = threading.Barrier(2)

    def writer():
        start.wait()
        t = 1.0
        while not stop.is_set():
            leaf.set_tf(tfs[int(t * 100) % 64], stamp=t)
            t += 0.01
    th = threading.Thread(target=writer)
    th.start()
    start.wait()
    out = np.empty((200, 4, 4))
    try:
        for _ in range(200):
            stamps = np.linspace(*leaf.history()[0][[0, -1]], 200)
            rc = consumer.tf_series(leaf, WCS, stamps, out)
            assert rc in (0, 10)           # 10: the range was pruned meanwhile
            if rc == 0:
                assert np.isfinite(out).all()
                np.testing.assert_allclose(out[:, :3, :3] @ out[:, :3, :3].transpose(0, 2, 1),
                                           np.broadcast_to(np.eye(3), (200, 3, 3)), atol=1e-9)
    finally:
        stop.set()
        th.join()
