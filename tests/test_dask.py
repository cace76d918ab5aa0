"""Chunked clouds on dask: lazy maps block by block, snapshots, pickles, clusters
and zarr stores (docs/design.md, "Chunked clouds and interop")."""

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

WHY = "needs the dask extra (pip install 'ninpos[test-peers]' has it)"
dask = pytest.importorskip("dask", reason=WHY)
da = pytest.importorskip("dask.array", reason=WHY)
distributed = pytest.importorskip("distributed", reason=WHY)
zarr = pytest.importorskip("zarr", reason=WHY)
cloudpickle = pytest.importorskip("cloudpickle", reason=WHY)

import ninpos  # noqa: E402
from ninpos import WCS, Bridge, CoordCloud, Coordsys, CoordTf, Rigid2, mapCS, transforms  # noqa: E402

from helpers import planar, rigid  # noqa: E402

# dask, distributed and zarr are in the ``test`` extra; without them these
# tests skip, naming the extra.

ROOT = str(Path(ninpos.__file__).resolve().parent.parent)   # where ninpos is imported from
REPO = Path(__file__).resolve().parent.parent                # examples/ and benchmarks/


@pytest.fixture
def frames():
    rng = np.random.default_rng(11)
    base = Coordsys(WCS, rigid(rng), name="base")
    lidar = Coordsys(base, rigid(rng), name="lidar")
    cam = Coordsys(base, rigid(rng), name="cam")
    return base, lidar, cam


def _points(n, dtype, seed=0, d=3):
    return np.random.default_rng(seed).normal(size=(n, d)).astype(dtype) * 10


def test_import_ninpos_does_not_import_dask():
    code = ("import sys, ninpos, ninpos.transforms, ninpos._dask\n"
            "bad = [m for m in ('dask', 'distributed', 'zarr', 'scipy') if m in sys.modules]\n"
            "assert not bad, bad\n")
    env = dict(os.environ, PYTHONPATH=ROOT)
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("chunk", [1, 7, 333, 1000])
def test_coordtf_and_bridge_map_blocks_as_numpy(frames, dtype, chunk):
    _, lidar, cam = frames
    a = _points(1001 if chunk > 1 else 23, dtype)
    x = da.from_array(a, chunks=(chunk, 3))
    for m in (mapCS(lidar, cam), Bridge(lidar, cam)):
        for vector in (False, True):
            y = m(x, vector=vector)
            assert isinstance(y, da.Array)
            assert y.dtype == dtype and y.chunks == x.chunks
            got = y.compute(scheduler="threads", num_workers=2)
            assert got.dtype == dtype
            # Same kernel, same bits as one in-memory call.
            np.testing.assert_array_equal(got, m(a, vector=vector))
    # Independent check of the numbers: the 4x4 applied by NumPy.
    t = mapCS(lidar, cam).tf
    ref = a.astype(np.float64) @ t[:3, :3].T + t[:3, 3]
    tol = 1e-4 if dtype == np.float32 else 1e-12
    np.testing.assert_allclose(mapCS(lidar, cam)(x).compute(), ref, rtol=tol, atol=tol * 30)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_coordcloud_to_and_array_in(frames, dtype):
    _, lidar, cam = frames
    a = _points(517, dtype, seed=1)
    x = da.from_array(a, chunks=(50, 3))
    for vector in (False, True):
        c = CoordCloud(lidar, x, vector=vector)
        assert c.array is x and len(c) == 517 and c.dtype == dtype
        out = c.to(cam)
        assert isinstance(out, CoordCloud) and out.cs == cam and out.is_vector == vector
        assert isinstance(out.array, da.Array) and out.array.chunks == x.chunks
        ref = CoordCloud(lidar, a, vector=vector).array_in(cam)
        np.testing.assert_array_equal(out.array.compute(), ref)
        arr = c.array_in(cam)
        assert isinstance(arr, da.Array) and arr.dtype == dtype
        np.testing.assert_array_equal(arr.compute(), ref)
        np.testing.assert_array_equal(c.array_in(WCS).compute(),
                                      CoordCloud(lidar, a, vector=vector).array_in(WCS))
        np.testing.assert_array_equal(np.asarray(c), a)        # computed
        np.testing.assert_array_equal(c[3].q, a[3].astype(np.float64))


def test_rigid2_and_integer_clouds():
    rng = np.random.default_rng(2)
    p = Coordsys(WCS, planar(rng), traits=Rigid2)
    q = Coordsys(p, planar(rng))
    a = _points(99, np.float64, d=2)
    x = da.from_array(a, chunks=(10, 2))
    np.testing.assert_array_equal(mapCS(p, q)(x).compute(), mapCS(p, q)(a))
    # Integers become float64, as in memory.
    ints = np.arange(30).reshape(10, 3)
    t = mapCS(WCS, Coordsys(WCS, rigid(rng)))
    y = t(da.from_array(ints, chunks=(4, 3)))
    assert y.dtype == np.float64 and y.chunks == ((4, 4, 2), (3,))
    np.testing.assert_array_equal(y.compute(), t(ints.astype(np.float64)))


def test_bad_dask_input_raises_and_changes_nothing(frames):
    _, lidar, cam = frames
    t = mapCS(lidar, cam)
    tf_before = t.tf
    a = _points(20, np.float64)
    split = da.from_array(a, chunks=(5, 2))                   # splits the last axis
    with pytest.raises(ValueError, match="last axis"):
        t(split)
    with pytest.raises(ValueError, match="last axis"):
        CoordCloud(lidar, split)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        t(da.zeros((10, 4), chunks=(5, 4)))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        t(da.zeros((10,), chunks=5))
    with pytest.raises(TypeError, match="float32 or float64"):
        t(da.zeros((10, 3), chunks=(5, 3), dtype=np.float16))
    with pytest.raises(TypeError, match="float32 or float64"):
        t(da.zeros((10, 3), chunks=(5, 3), dtype=complex))
    x = da.from_array(a, chunks=(5, 3))
    c = CoordCloud(lidar, x)
    out = np.zeros_like(a)
    for call in (lambda: t(x, out=out), lambda: c.to(cam, out=out),
                 lambda: c.array_in(cam, out=out), lambda: Bridge(lidar, cam)(x, out=out)):
        with pytest.raises(ValueError, match="out= cannot be used with a dask array"):
            call()
    assert not out.any() and c.array is x and c.cs == lidar
    np.testing.assert_array_equal(t.tf, tf_before)
    with pytest.raises(ValueError, match="not in the source"):
        t(CoordCloud(cam, x))
    with pytest.raises(TypeError, match="vector="):
        t(c, vector=True)
    # The fix the message suggests works.
    np.testing.assert_array_equal(t(split.rechunk({1: -1})).compute(), t(a))


def test_snapshot_a_move_after_the_graph_changes_nothing(frames):
    base, lidar, cam = frames
    a = _points(300, np.float32, seed=3)
    x = da.from_array(a, chunks=(64, 3))
    br = Bridge(lidar, cam)
    before = mapCS(lidar, cam)(a)
    y_bridge = br(x)
    y_cloud = CoordCloud(lidar, x).to(WCS)
    y_world = mapCS(lidar, WCS)(a)
    lidar.tf = transforms.translation([100.0, 0.0, 0.0])
    base.tf = transforms.translation([0.0, 50.0, 0.0])
    assert not np.allclose(br(a), before)                     # the bridge follows...
    np.testing.assert_array_equal(y_bridge.compute(), before)  # ...the graph does not
    np.testing.assert_array_equal(y_cloud.array.compute(), y_world)
    # A graph built after the move sees it, under another key.
    y_new = br(x)
    assert y_new.name != y_bridge.name
    np.testing.assert_array_equal(y_new.compute(), br(a))


def test_keys_name_the_transform_and_the_kind(frames):
    _, lidar, cam = frames
    x = da.from_array(_points(40, np.float64), chunks=(8, 3))
    t, u = mapCS(lidar, cam), mapCS(cam, lidar)
    assert t(x).name == t(x).name == Bridge(lidar, cam)(x).name     # same work, same keys
    names = {t(x).name, u(x).name, t(x, vector=True).name}
    assert len(names) == 3
    both = da.stack([t(x), u(x), t(x, vector=True)]).compute()
    a = x.compute()
    np.testing.assert_array_equal(both[0], t(a))
    np.testing.assert_array_equal(both[1], u(a))
    np.testing.assert_array_equal(both[2], t(a, vector=True))


def test_pickles_stay_small():
    leaf = WCS
    rng = np.random.default_rng(4)
    for i in range(10_000):
        leaf = Coordsys(leaf, rigid(rng) if i % 1000 == 0 else transforms.translation(
            [1e-3, 0.0, 0.0]), name=f"n{i}")
    t = mapCS(leaf, WCS, hop_limit=20_000)
    br = Bridge(leaf, WCS, hop_limit=20_000)
    for obj in (t, br, t.inverse()):
        assert len(pickle.dumps(obj)) < 1024
        assert len(cloudpickle.dumps(obj)) < 1024
        back = pickle.loads(pickle.dumps(obj))
        assert isinstance(back, CoordTf)
        np.testing.assert_array_equal(back.tf, np.asarray(obj))
    # The graph ships the snapshot, not the tree: under 1 KB for each of its
    # 10 tasks, over the graph of the input.
    x = da.zeros((1000, 3), chunks=(100, 3))
    added = (len(cloudpickle.dumps(dict(t(x).__dask_graph__())))
             - len(cloudpickle.dumps(dict(x.__dask_graph__()))))
    assert added < 10 * 1024


@pytest.mark.parametrize("tr", [ninpos.Rigid3, ninpos.Affine3, ninpos.Offset3, Rigid2])
def test_unpickled_ends_are_detached_stand_ins(tr):
    rng = np.random.default_rng(9)
    good = {Rigid2: planar(rng), ninpos.Offset3: np.array([1.0, 2.0, 3.0])}
    a = Coordsys(WCS, good.get(tr, rigid(rng)), traits=tr, name="a")
    b = Coordsys(a, good.get(tr, rigid(rng)), name="b")
    c = Coordsys(a, good.get(tr, rigid(rng)))
    t = mapCS(b, c)
    for back in (pickle.loads(pickle.dumps(t)), pickle.loads(pickle.dumps(mapCS(b, WCS)))):
        assert back.traits is tr and back.src.traits is tr
        assert back.src.parent == WCS and back.src.name == "b"
        np.testing.assert_allclose(back.src.tf, b.tf_to_WCS(), atol=1e-12)
    back = pickle.loads(pickle.dumps(t))
    np.testing.assert_array_equal(back.tf, t.tf)
    assert back.dst.name is None and not (back.dst == c)
    np.testing.assert_allclose(back.dst.tf, c.tf_to_WCS(), atol=1e-12)
    assert pickle.loads(pickle.dumps(mapCS(b, WCS))).dst == WCS
    # The ends belong to each transform: unpickled together they do not compose.
    t_ab, t_bc = pickle.loads(pickle.dumps((mapCS(a, b), mapCS(b, c))))
    with pytest.raises(ValueError, match="cannot compose"):
        t_bc @ t_ab


def test_corrupt_pickled_coordtf_raises():
    from ninpos._transform import _restore_coordtf

    for kind in (-1, 4, 99):
        with pytest.raises(ValueError, match="corrupt pickled ninpos CoordTf"):
            _restore_coordtf(kind, np.eye(4), None, None, None, None)
    with pytest.raises(ValueError):
        _restore_coordtf(0, np.eye(3), None, None, None, None)


def test_threaded_scheduler_on_a_bigger_cloud(frames):
    _, lidar, cam = frames
    a = _points(200_003, np.float32, seed=5)
    x = da.from_array(a, chunks=(12_345, 3))
    t = mapCS(lidar, cam)
    with dask.config.set(scheduler="threads", num_workers=2):
        got = t(x).compute()
    np.testing.assert_array_equal(got, t(a))


def test_zarr_round_trip(frames, tmp_path):
    _, lidar, cam = frames
    a = _points(10_007, np.float32, seed=6)
    src = str(tmp_path / "lidar.zarr")
    dst = str(tmp_path / "cam.zarr")
    da.from_array(a, chunks=(999, 3)).to_zarr(src)
    x = da.from_zarr(src)
    CoordCloud(lidar, x).array_in(cam).to_zarr(dst)
    back = zarr.open_array(dst, mode="r")
    assert back.dtype == np.float32 and back.shape == a.shape
    assert back.chunks == (999, 3)
    np.testing.assert_array_equal(back[...], mapCS(lidar, cam)(a))


@pytest.fixture(scope="module")
def client():
    # Worker processes import ninpos from the same place as these tests.
    path = os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH")) if p)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, env={"PYTHONPATH": path})
    try:
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
    finally:
        cluster.close()


def test_local_cluster_two_processes(client, frames):
    _, lidar, cam = frames
    a = _points(5_001, np.float64, seed=7)
    x = da.from_array(a, chunks=(700, 3))
    t = mapCS(lidar, cam)
    futures = client.compute([t(x), Bridge(lidar, cam)(x, vector=True),
                              CoordCloud(lidar, x).array_in(WCS)])
    got = client.gather(futures)
    np.testing.assert_array_equal(got[0], t(a))
    np.testing.assert_array_equal(got[1], t(a, vector=True))
    np.testing.assert_array_equal(got[2], mapCS(lidar, WCS)(a))
    # The blocks ran in the worker processes.
    pids = client.run(os.getpid)
    assert len(pids) == 2 and os.getpid() not in pids.values()


def _run(args, cwd):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (ROOT, os.environ.get("PYTHONPATH")) if p))
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("quiet", [False, True], ids=["progress", "no-progress"])
def test_example_runs_small(tmp_path, quiet):
    # The gallery example, on a 2-process cluster, with its own spot check;
    # the stores it leaves hold the mapped cloud.  The gallery's page runs it
    # with --no-progress: no progress bar in its output.
    r = _run([str(REPO / "examples" / "chunked_cloud.py"), "--points", "20000",
              "--chunk", "3001", "--store", str(tmp_path)] + ["--no-progress"] * quiet, REPO)
    assert r.returncode == 0, r.stderr
    assert "identical to the in-memory map" in r.stdout
    assert ("Completed" in r.stdout) is not quiet
    src, dst = zarr.open_array(str(tmp_path / "lidar.zarr"), mode="r"), zarr.open_array(
        str(tmp_path / "map.zarr"), mode="r")
    assert src.shape == dst.shape == (20000, 3) and dst.dtype == np.float32
    assert not np.array_equal(src[...], dst[...])


def test_benchmark_runs_small():
    r = _run(["-m", "benchmarks.dask_clouds", "--points", "20000", "--chunk", "3001",
              "--repeat", "1", "--no-cluster"], REPO)
    assert r.returncode == 0, r.stderr
    assert "threads=2 vs threads=1 speed-up" in r.stdout and "in-memory" in r.stdout
