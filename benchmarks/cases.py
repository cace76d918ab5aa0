"""Benchmark cases: the same seeded data for ninpos and every peer.

Each operation is a function ``op(size)`` returning a dict that maps an
implementation name to a ``Case``: a zero-argument callable (what is timed)
and the number of operations one call performs (``per_call``, for loops that
run inside C).  Calling ``case.fn()`` returns the numeric answer (a 4x4 matrix
or an array), so the smoke test can check that every peer agrees with ninpos
on the shared data.  A peer that is not installed, or a ninpos feature that
this build does not have, is a ``Skip`` carrying the reason.

Every implementation of one table row does the same work: it computes the
same matrix (or array) from the same local transforms, and returns it as a
new array unless the row says ``out=``.  The "C limit" rows
(``benchmarks/limit.py``) are that work in plain C, the floor of this CPU.

Every timed callable is a ``lambda`` (or a small ``def``) around the
expression a user writes, for ninpos as for its peers, never a bound method
handed over as is: each implementation pays the same one Python frame a call.
"""

from __future__ import annotations

import os
import time
import tracemalloc

import numpy as np

import ninpos
from ninpos import WCS, Coordsys, mapCS

from benchmarks import limit
from benchmarks.capi import capi_walk
from benchmarks.common import SEED, Case, Chain, Skip, random_tfs

MODE = os.environ.get("NINPOS_BENCH_MODE", "full")
if MODE == "tiny":  # the smoke test: does everything run, do the answers agree
    DEPTHS, NPOINTS, NFRAMES, CAPI_DEPTHS, NPOSES = (1, 3), (10,), (50,), (3,), (50,)
elif MODE == "quick":
    DEPTHS, NPOINTS, NFRAMES, CAPI_DEPTHS = (1, 100), (1000, 100_000), (100, 1000), (10, 100)
    NPOSES = (10_000,)
else:
    DEPTHS = (1, 10, 100, 1000)
    NPOINTS = (1000, 100_000, 1_000_000)
    NFRAMES = (100, 1000, 100_000)
    CAPI_DEPTHS = (10, 100, 1000)
    NPOSES = (100_000,)

#: Seconds a peer may take to build ``NFRAMES`` frames before it is stopped.
BUILD_BUDGET = 20.0 if MODE == "full" else 2.0
#: pytransform3d's graph holds N x N matrices: beyond this it runs out of memory.
PT3D_MAX_FRAMES = 10_000


def _optional(name):
    try:
        return __import__(name, fromlist=["_"])
    except ImportError:
        return None


pt3d_tm = _optional("pytransform3d.transform_manager")
pt3d_tf = _optional("pytransform3d.transformations")
pin = _optional("pinocchio")
scipy_rot = _optional("scipy.spatial.transform")

NO_PT3D = Skip("pytransform3d not installed (pip install -e '.[bench]')")
NO_PIN = Skip("Pinocchio not installed (pip install pin, in the 'bench' extra)")
#: Pinocchio's Data holds second-order tensors of nv^3 doubles (590 MB at 200
#: joints, 4 GB at 400, ~64 GB at 1000): larger models are not built.
PIN_MAX_JOINTS = 250
PIN_TOO_BIG = Skip(f"Pinocchio's Data allocates nv^3 tensors: more than {PIN_MAX_JOINTS} "
                   "joints do not fit in memory here")
NO_SCIPY = Skip("SciPy not installed (pip install -e '.[bench]')")
Bridge = getattr(ninpos, "Bridge", None)
CoordCloud = getattr(ninpos, "CoordCloud", None)


# -- data -----------------------------------------------------------------------------

def rz(theta):
    c, s = np.cos(theta), np.sin(theta)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def np_chain(tfs):
    acc = tfs[0].copy()
    for m in tfs[1:]:
        acc = acc @ m
    return acc


def np_chain_out(tfs, out, tmp):
    """``np_chain`` into ``out``: products ping-pong between ``out`` and ``tmp``."""
    bufs = (out, tmp) if len(tfs) % 2 else (tmp, out)   # the last product lands in out
    np.copyto(bufs[0], tfs[0])
    for k, m in enumerate(tfs[1:]):
        np.matmul(bufs[k % 2], m, out=bufs[(k + 1) % 2])
    return out


def rigid_inv(t):
    r = t[:3, :3].T
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = -r @ t[:3, 3]
    return out


class TwoBranch:
    """A root frame with two branches of ``depth`` frames each."""

    def __init__(self, depth, seed=SEED):
        self.depth = depth
        tfs = random_tfs(2 * depth + 1, seed)
        self.root_tf, self.a_tfs, self.b_tfs = tfs[0], tfs[1:depth + 1], tfs[depth + 1:]
        self.root = Coordsys(WCS, self.root_tf)
        self.a = self.b = self.root
        for t in self.a_tfs:
            self.a = Coordsys(self.a, t)
        for t in self.b_tfs:
            self.b = Coordsys(self.b, t)


def pt3d_manager(edges, check=True):
    """A TransformManager from ``(child, parent, tf)`` edges."""
    tm = pt3d_tm.TransformManager(check=check)
    for child, parent, t in edges:
        tm.add_transform(child, parent, t)
    return tm


def chain_edges(tfs, prefix="n", root="world"):
    parent = root
    edges = []
    for i, t in enumerate(tfs):
        edges.append((f"{prefix}{i}", parent, t))
        parent = f"{prefix}{i}"
    return edges


def pin_model(branches, root_tf=None):
    """A Pinocchio model of revolute-z joints whose placements are the given
    transforms; at q = 0 its joint frames are the frames of the ninpos tree.

    ``branches`` is a list of transform lists hanging from the root joint (or
    from the universe when ``root_tf`` is None).  Returns the model, its data
    and the id of the last joint of each branch.
    """
    model = pin.Model()
    base = 0
    if root_tf is not None:
        base = model.addJoint(0, pin.JointModelRZ(), pin.SE3(root_tf), "root")
    leaves = []
    for b, tfs in enumerate(branches):
        parent = base
        for i, t in enumerate(tfs):
            parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(t), f"b{b}j{i}")
        leaves.append(parent)
    return model, model.createData(), leaves


# -- operations -----------------------------------------------------------------------

def frame_to_world(depth):
    """frame -> world, a new 4x4 each call."""
    ch = Chain(depth)
    frame = ch.leaf
    cases = {"ninpos": Case(lambda: frame.tf_to_WCS())}
    tfs = ch.tfs
    cases["numpy"] = Case(lambda: np_chain(tfs))
    if pt3d_tm is None:
        cases["pytransform3d"] = cases["pytransform3d check=False"] = NO_PT3D
    else:
        edges = chain_edges(tfs)
        leaf = edges[-1][0]
        tm = pt3d_manager(edges)
        tm_nc = pt3d_manager(edges, check=False)
        cases["pytransform3d"] = Case(lambda: tm.get_transform(leaf, "world"))
        cases["pytransform3d check=False"] = Case(lambda: tm_nc.get_transform(leaf, "world"))
    if pin is None:
        cases["pinocchio FK"] = NO_PIN
    elif len(tfs) > PIN_MAX_JOINTS:
        cases["pinocchio FK"] = PIN_TOO_BIG
    else:
        model, data, (leaf_id,) = pin_model([tfs])
        q = pin.neutral(model)
        fk = pin.forwardKinematics

        def pin_fk():
            fk(model, data, q)
            return data.oMi[leaf_id].homogeneous

        cases["pinocchio FK"] = Case(pin_fk)
    cases[limit.LIMIT] = limit.walk_case(tfs)
    return cases


def frame_to_world_out(depth):
    """frame -> world into a preallocated ``out=``."""
    ch = Chain(depth)
    frame = ch.leaf
    out, np_out, np_tmp = np.empty((4, 4)), np.empty((4, 4)), np.empty((4, 4))
    tfs = ch.tfs
    return {"ninpos out=": Case(lambda: frame.tf_to_WCS(out=out)),
            "numpy out=": Case(lambda: np_chain_out(tfs, np_out, np_tmp)),
            limit.LIMIT: limit.walk_case(tfs)}


def frame_to_world_locked(depth):
    """frame -> world on a locked node, and under a locked parent (a new 4x4).

    A locked node's pose is its cache; under a locked parent it is the
    parent's cache @ the local: NumPy does the same from stored poses.
    """
    ch = Chain(depth)
    ch.leaf.lock()
    ch2 = Chain(depth)
    if depth > 1:
        ch2.frames[-2].lock()
    leaf, leaf2 = ch.leaf, ch2.leaf
    cases = {"ninpos locked": Case(lambda: leaf.tf_to_WCS())}
    cases["ninpos locked parent"] = (Case(lambda: leaf2.tf_to_WCS()) if depth > 1
                                     else Skip("depth 1 has no ancestor to lock"))
    # NumPy doing the same work: a copy of the stored pose, and one product
    # of the parent's stored pose with the local.
    world = np_chain(ch.tfs)
    cases["numpy stored pose .copy()"] = Case(lambda: world.copy())
    if depth > 1:
        parent_world, local = np_chain(ch2.tfs[:-1]), ch2.tfs[-1]
        cases["numpy stored parent @ local"] = Case(lambda: parent_world @ local)
    return cases


def leaf_to_leaf(depth):
    """leaf -> leaf in a two-branch tree (``mapCS``), depth per branch."""
    tb = TwoBranch(depth)
    a, b = tb.a, tb.b
    # The matrix read, as every peer returns it (the snapshot ``mapCS(a, b)``
    # alone makes no 4x4: less work than the peers' rows).
    cases = {"ninpos": Case(lambda: mapCS(a, b).tf)}
    cases["ninpos np.asarray"] = Case(lambda: np.asarray(mapCS(a, b)))

    def numpy_run():
        return rigid_inv(np_chain(tb.b_tfs)) @ np_chain(tb.a_tfs)

    cases["numpy"] = Case(numpy_run)
    if pt3d_tm is None:
        cases["pytransform3d"] = NO_PT3D
    else:
        edges = ([("root", "world", tb.root_tf)] + chain_edges(tb.a_tfs, "a", "root")
                 + chain_edges(tb.b_tfs, "b", "root"))
        tm = pt3d_manager(edges, check=False)
        la, lb = f"a{depth - 1}", f"b{depth - 1}"
        cases["pytransform3d"] = Case(lambda: tm.get_transform(la, lb))
    if pin is None:
        cases["pinocchio FK + actInv"] = NO_PIN
    elif len(tb.a_tfs) + len(tb.b_tfs) + 1 > PIN_MAX_JOINTS:
        cases["pinocchio FK + actInv"] = PIN_TOO_BIG
    else:
        model, data, (ia, ib) = pin_model([tb.a_tfs, tb.b_tfs], tb.root_tf)
        q = pin.neutral(model)

        def pin_run():
            pin.forwardKinematics(model, data, q)
            return data.oMi[ib].actInv(data.oMi[ia]).homogeneous

        cases["pinocchio FK + actInv"] = Case(pin_run)
    cases[limit.LIMIT] = limit.map_case(tb.root_tf, tb.a_tfs, tb.b_tfs)
    return cases


def move_then_query(depth):
    """move one frame (``cs.tf = T``, the frame next to the root), then re-query
    the leaf; alternates between two poses so that every call really moves."""
    theta = (0.3, -0.2)
    ch = Chain(depth)
    poses = [ch.tfs[0] @ rz(th) for th in theta]
    first, leaf = ch.frames[0], ch.leaf
    cases = {}

    def ninpos_run(state=[0]):  # noqa: B006 - a call counter
        state[0] ^= 1
        first.tf = poses[state[0]]
        return leaf.tf_to_WCS()

    cases["ninpos"] = Case(ninpos_run)
    tfs = list(ch.tfs)

    def numpy_run(state=[0]):  # noqa: B006
        state[0] ^= 1
        tfs[0] = poses[state[0]]
        return np_chain(tfs)

    cases["numpy"] = Case(numpy_run)
    if pt3d_tm is None:
        cases["pytransform3d"] = NO_PT3D
    else:
        edges = chain_edges(ch.tfs)
        tm = pt3d_manager(edges, check=False)
        leaf_name = edges[-1][0]

        def pt_run(state=[0]):  # noqa: B006
            state[0] ^= 1
            tm.add_transform("n0", "world", poses[state[0]])
            return tm.get_transform(leaf_name, "world")

        cases["pytransform3d"] = Case(pt_run)
    if pin is None:
        cases["pinocchio FK"] = NO_PIN
    elif len(ch.tfs) > PIN_MAX_JOINTS:
        cases["pinocchio FK"] = PIN_TOO_BIG
    else:
        model, data, (leaf_id,) = pin_model([ch.tfs])
        qs = []
        for th in theta:
            q = pin.neutral(model)
            q[0] = th                      # joint 1 (next to the universe) turns
            qs.append(q)

        def pin_run(state=[0]):  # noqa: B006
            state[0] ^= 1
            pin.forwardKinematics(model, data, qs[state[0]])
            return data.oMi[leaf_id].homogeneous

        cases["pinocchio FK"] = Case(pin_run)
    cases[limit.LIMIT] = limit.move_walk_case(ch.tfs, poses)
    return cases


def bridge_use(depth):
    """bridge use, without and with a move on its path."""
    if Bridge is None:
        reason = Skip("ninpos.Bridge not in this build (branch clouds)")
        return {"ninpos bridge": reason, "ninpos bridge + move": reason}
    tb = TwoBranch(depth)
    br = Bridge(tb.a, tb.b)
    a_first = tb.a.parent if depth > 1 else tb.a
    poses = [a_first.tf @ rz(th) for th in (0.3, -0.2)]

    def moved(state=[0]):  # noqa: B006
        state[0] ^= 1
        a_first.tf = poses[state[0]]
        return br.tf

    return {"ninpos bridge": Case(lambda: br.tf), "ninpos bridge + move": Case(moved),
            "ninpos mapCS": Case(lambda: mapCS(tb.a, tb.b).tf)}


def _points(n, dtype):
    rng = np.random.default_rng(SEED)
    return rng.uniform(-10.0, 10.0, (n, 3)).astype(dtype)


def _map_points(n, dtype):
    tb = TwoBranch(2)
    t = mapCS(tb.a, tb.b)
    m = t.tf
    r, tr = m[:3, :3].astype(dtype), m[:3, 3].astype(dtype)
    p = _points(n, dtype)
    out = np.empty_like(p)
    cases = {}
    try:
        t(p[:2])
        array_ok = True
    except (TypeError, ValueError):
        array_ok = False
    if array_ok:
        cases["ninpos CoordTf"] = Case(lambda: t(p))

        def into():
            t(p, out=out)
            return out

        cases["ninpos CoordTf out="] = Case(into)
    else:
        cases["ninpos CoordTf"] = cases["ninpos CoordTf out="] = Skip(
            "CoordTf on (N, 3) arrays not in this build (branch clouds)")
    if CoordCloud is not None:
        cloud = CoordCloud(tb.a, p)
        cases["ninpos CoordCloud.array_in"] = Case(lambda: cloud.array_in(tb.b))
    else:
        cases["ninpos CoordCloud.array_in"] = Skip("ninpos.CoordCloud not in this build "
                                                   "(branch clouds)")
    rt = np.ascontiguousarray(r.T)
    cases["numpy P @ R.T + t"] = Case(lambda: p @ rt + tr)

    def np_out():
        np.matmul(p, rt, out=out)
        np.add(out, tr, out=out)
        return out

    cases["numpy out="] = Case(np_out)
    if scipy_rot is None:
        cases["scipy Rotation.apply"] = NO_SCIPY
    else:
        rot = scipy_rot.Rotation.from_matrix(m[:3, :3])
        tr64 = m[:3, 3]
        cases["scipy Rotation.apply"] = Case(lambda: rot.apply(p) + tr64)
    if pt3d_tf is None:
        cases["pytransform3d transform"] = NO_PT3D
    else:
        # pytransform3d takes homogeneous (N, 4) points: made once, not timed.
        ph = np.hstack([p, np.ones((n, 1), dtype)])

        def pt_run():
            return pt3d_tf.transform(m, ph, strict_check=False)[:, :3]

        cases["pytransform3d transform"] = Case(pt_run)

    cases[limit.LIMIT] = limit.points_case(m, p)
    cases[limit.COPY] = limit.copy_case(p)     # no answer: the bandwidth floor
    return cases


def map_points_f64(n):
    """map N float64 points from one leaf to another."""
    return _map_points(n, np.float64)


def map_points_f32(n):
    """map N float32 points from one leaf to another."""
    return _map_points(n, np.float32)


def _tree_parents(n):
    """Parent index of each of ``n`` frames (-1: the world), a seeded random tree."""
    rng = np.random.default_rng(SEED)
    parents = (rng.random(n) * np.arange(n)).astype(np.int64) - 1
    parents[0] = -1
    return parents.tolist()


def _measure_bytes(build, n):
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        keep = build()
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    del keep
    return (after - before) / n


def build_tree(n):
    """build a tree of N frames (random parents, seeded); bytes per frame."""
    tfs = random_tfs(min(n, 1000))
    tfs = [tfs[i % len(tfs)] for i in range(n)]
    parents = _tree_parents(n)

    def ninpos_build():
        frames = []
        append = frames.append
        for i in range(n):
            p = parents[i]
            append(Coordsys(frames[p] if p >= 0 else WCS, tfs[i]))
        return frames

    def numpy_build():
        tree = {}
        for i in range(n):
            tree[i] = (parents[i], tfs[i].copy())
        return tree

    cases = {}

    def answer_of(build, world_of_last):
        return lambda: world_of_last(build())

    def ninpos_last(frames):
        return frames[-1].tf_to_WCS()

    def numpy_last(tree):
        i, acc = n - 1, np.eye(4)
        while i >= 0:
            p, t = tree[i]
            acc = t @ acc
            i = p
        return acc

    cases["ninpos"] = Case(ninpos_build, rounds=5, answer=answer_of(ninpos_build, ninpos_last),
                           extra={"bytes_per_frame": _measure_bytes(ninpos_build, n)})
    cases["numpy dict tree"] = Case(numpy_build, rounds=5,
                                    answer=answer_of(numpy_build, numpy_last),
                                    extra={"bytes_per_frame": _measure_bytes(numpy_build, n)})
    if pt3d_tm is None:
        cases["pytransform3d"] = NO_PT3D
        return cases

    def pt_build(count=n):
        tm = pt3d_tm.TransformManager(check=False)
        for i in range(count):
            p = parents[i]
            tm.add_transform(f"f{i}", f"f{p}" if p >= 0 else "world", tfs[i])
        return tm

    # Grow the peer by 10x steps while its next build, predicted from the
    # last one as cubic (every add_transform recomputes N x N shortest paths:
    # N=100 took 0.03 s, N=1000 26 s here), stays within the budget (it is
    # built about 5 times: timed, and for its bytes).
    size, elapsed = min(n, 100), 0.0
    while True:
        t0 = time.perf_counter()
        pt_build(size)
        elapsed = time.perf_counter() - t0
        if size >= n or size >= PT3D_MAX_FRAMES or elapsed * 1000 * 5 > BUILD_BUDGET:
            break
        size *= 10
    if size < n and size >= PT3D_MAX_FRAMES:
        cases["pytransform3d"] = Skip(
            f"pytransform3d stops before N={n}: it keeps dense N x N shortest-path "
            f"matrices (N={size} took {elapsed:.2f} s; N=1e5 needs over 100 GB, "
            f"the run was killed out of memory)")
        return cases
    if size < n:
        cases["pytransform3d"] = Skip(
            f"pytransform3d stops before N={n}: N={size} took {elapsed:.2f} s, so "
            f"N={10 * size} would take about {elapsed * 1000:.0f} s a build (cubic), "
            f"and its 5 builds here more than the {BUILD_BUDGET:.0f} s budget")
        return cases

    def pt_last(tm):
        return tm.get_transform(f"f{n - 1}", "world")

    cases["pytransform3d"] = Case(pt_build, rounds=3, answer=answer_of(pt_build, pt_last),
                                  extra={"bytes_per_frame": _measure_bytes(pt_build, n)})
    return cases


def tree_poses(n):
    """every world pose of a tree of N frames (random parents, seeded), per frame."""
    tfs = random_tfs(min(n, 1000))
    tfs = [tfs[i % len(tfs)] for i in range(n)]
    parents = _tree_parents(n)
    fr = ninpos.Frames()
    names = [f"f{i}" for i in range(n)]
    for i in range(n):
        fr.add(names[i], names[parents[i]] if parents[i] >= 0 else "world", tfs[i])
    fr.poses()                                   # the pass order is built once
    out = np.empty((n + 1, 4, 4))

    def into():
        fr.poses(out=out)

    cases = {"ninpos Frames.poses()": Case(lambda: fr.poses(), per_call=n,
                                           answer=lambda: fr.poses()[1:]),
             "ninpos poses(out=)": Case(into, per_call=n, answer=lambda: (into(), out[1:])[1])}
    np_out = np.empty((n, 4, 4))

    def numpy_loop():
        for i in range(n):
            p = parents[i]
            if p < 0:
                np_out[i] = tfs[i]
            else:
                np.matmul(np_out[p], tfs[i], out=np_out[i])
        return np_out

    cases["numpy loop of @, out="] = Case(numpy_loop, per_call=n)
    cases[limit.LIMIT] = limit.refresh_case(tfs, parents)
    return cases


#: operation name -> (case function, size label, sizes)
OPERATIONS = {
    "frame_to_world": (frame_to_world, "depth", DEPTHS),
    "frame_to_world_out": (frame_to_world_out, "depth", DEPTHS),
    "frame_to_world_locked": (frame_to_world_locked, "depth", DEPTHS),
    "leaf_to_leaf": (leaf_to_leaf, "depth", DEPTHS),
    "move_then_query": (move_then_query, "depth", DEPTHS),
    "bridge": (bridge_use, "depth", DEPTHS),
    "map_points_f64": (map_points_f64, "N", NPOINTS),
    "map_points_f32": (map_points_f32, "N", NPOINTS),
    "build_tree": (build_tree, "N", NFRAMES),
    "tree_poses": (tree_poses, "N", NPOSES),
    "capi_walk": (capi_walk, "depth", CAPI_DEPTHS),
}
