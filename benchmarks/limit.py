"""The "C limit" rows: ``benchmarks/limit.c`` compiled at run time, timed
through ctypes by the same timer as every other row.

``load()`` compiles ``limit.c`` once per process into a temporary folder
(``gcc -O3 -march=native -fopenmp -shared -fPIC``; ``$CC`` names another
compiler) and loads it.  Each ``*_case`` function returns a ``Case`` that
repeats the C work ``reps`` times in one call (``per_call = reps``, so the
ctypes call, about a microsecond, is spread over at least ~50 us of C work)
and whose ``answer`` is what the C code computed, for the smoke test to
compare with ninpos.  Without a compiler, each is a ``Skip`` with the reason.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile

import numpy as np

from benchmarks.common import Case, Skip

LIMIT = "C limit"
COPY = "C limit: memcpy"
SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "limit.c")
FLAGS = ["-O3", "-march=native", "-fopenmp", "-shared", "-fPIC"]

_lib = None
_error = None

_P, _L = ctypes.c_void_p, ctypes.c_long
_SIGNATURES = {
    "lim_simd": ([], ctypes.c_int),
    "lim_nodes_new": ([_P, _P, _L], _P),
    "lim_free": ([_P], None),
    "lim_walk": ([_P, _L, _L, _P], None),
    "lim_move_walk": ([_P, _L, _P, _L, _L, _P], None),
    "lim_map": ([_P, _L, _L, _L, _P], None),
    "lim_refresh": ([_P, _P, _L, _L, _P], None),
    "lim_points_f64": ([_P, _P, _P, _L, _L], None),
    "lim_points_f32": ([_P, _P, _P, _L, _L], None),
    "lim_copy": ([_P, _P, _L, _L], None),
}


def load():
    """The compiled library; ``RuntimeError`` with the reason when it cannot be built."""
    global _lib, _error
    if _lib is not None:
        return _lib
    if _error is not None:
        raise RuntimeError(_error)
    cc = os.environ.get("CC", "gcc").split()
    if shutil.which(cc[0]) is None:
        _error = f"no C compiler: {cc[0]!r} not found (set CC to build {os.path.basename(SOURCE)})"
        raise RuntimeError(_error)
    tmp = tempfile.mkdtemp(prefix="ninpos_limit_")
    so = os.path.join(tmp, "liblimit.so")
    proc = subprocess.run([*cc, *FLAGS, SOURCE, "-o", so, "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        _error = f"{' '.join(cc + FLAGS)} failed on limit.c: {proc.stderr.strip()[-500:]}"
        raise RuntimeError(_error)
    lib = ctypes.CDLL(so)
    for name, (args, res) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    _lib = lib
    return lib


def variant():
    """How the walks run here: ``"AVX2+FMA rows"`` or ``"scalar"``."""
    return "AVX2+FMA rows" if load().lim_simd() else "scalar"


def _skip():
    try:
        load()
    except RuntimeError as exc:
        return Skip(str(exc).splitlines()[0])
    return None


class Nodes:
    """Frames as C structs: 4x4 locals and parent indices (-1: the world)."""

    def __init__(self, tfs, parents):
        self.lib = load()
        self.tfs = np.ascontiguousarray(np.stack(tfs), dtype=np.float64)
        self.parents = np.ascontiguousarray(parents, dtype=np.int64)
        self.ptr = self.lib.lim_nodes_new(self.tfs.ctypes.data, self.parents.ctypes.data,
                                          len(self.parents))
        if not self.ptr:
            raise MemoryError("lim_nodes_new")

    def __del__(self):
        if getattr(self, "ptr", None):
            self.lib.lim_free(self.ptr)
            self.ptr = None


def _reps(work, target=20_000):
    """Repeats so one call does about ``target`` units of work (>= 1)."""
    return max(1, target // max(1, work))


def walk_case(tfs):
    """``tf_to_WCS`` of the leaf of a chain (``tfs`` root first)."""
    skip = _skip()
    if skip:
        return skip
    nodes = Nodes(tfs, np.arange(len(tfs)) - 1)
    reps, out = _reps(len(tfs)), np.empty((4, 4))
    leaf, walk, ptr, optr = len(tfs) - 1, nodes.lib.lim_walk, nodes.ptr, out.ctypes.data

    def fn(nodes=nodes):
        walk(ptr, leaf, reps, optr)

    return Case(fn, per_call=reps, answer=lambda: (fn(), out.copy())[1],
                extra={"hops": len(tfs) - 1})


def move_walk_case(tfs, poses):
    """Set the first frame's local to one of ``poses`` in turn, then walk the leaf."""
    skip = _skip()
    if skip:
        return skip
    nodes = Nodes(tfs, np.arange(len(tfs)) - 1)
    two = np.ascontiguousarray(np.stack(poses), dtype=np.float64)
    reps, out = 2 * max(1, _reps(len(tfs)) // 2), np.empty((4, 4))
    leaf, fn_c, ptr = len(tfs) - 1, nodes.lib.lim_move_walk, nodes.ptr

    def fn(nodes=nodes, two=two):
        fn_c(ptr, 0, two.ctypes.data, leaf, reps, out.ctypes.data)

    def answer():       # the state after one more move to poses[1]
        fn_c(ptr, 0, two.ctypes.data, leaf, 2, out.ctypes.data)
        return out.copy()

    return Case(fn, per_call=reps, answer=answer)


def map_case(root_tf, a_tfs, b_tfs):
    """``mapCS(a, b).tf`` for the leaves of two branches of equal depth under a root."""
    skip = _skip()
    if skip:
        return skip
    if len(a_tfs) != len(b_tfs):
        raise ValueError("the C limit maps between two leaves at the same depth")
    d = len(a_tfs)
    parents = [-1] + [0] + list(range(1, d)) + [0] + list(range(d + 1, 2 * d))
    nodes = Nodes([root_tf, *a_tfs, *b_tfs], parents)
    reps, out = _reps(2 * d), np.empty((4, 4))
    fn_c, ptr, optr = nodes.lib.lim_map, nodes.ptr, out.ctypes.data

    def fn(nodes=nodes):
        fn_c(ptr, d, 2 * d, reps, optr)

    return Case(fn, per_call=reps, answer=lambda: (fn(), out.copy())[1],
                extra={"hops": 2 * (d - 1)})


def refresh_case(tfs, parents):
    """Every world pose of a tree (``parents[i] < i``, -1: the world), per node."""
    skip = _skip()
    if skip:
        return skip
    nodes = Nodes(tfs, parents)
    n = len(parents)
    out = np.empty((n, 4, 4))
    fn_c, ptr, pptr, optr = nodes.lib.lim_refresh, nodes.ptr, nodes.parents.ctypes.data, \
        out.ctypes.data

    def fn(nodes=nodes):
        fn_c(ptr, pptr, n, 1, optr)

    return Case(fn, per_call=n, answer=lambda: (fn(), out.copy())[1])


def points_case(m, p):
    """Map the ``(N, 3)`` points ``p`` (float32 or float64) by the 4x4 ``m``."""
    skip = _skip()
    if skip:
        return skip
    lib = load()
    a12 = np.ascontiguousarray(m[:3, :4], dtype=np.float64)
    p = np.ascontiguousarray(p)
    out = np.empty_like(p)
    fn_c = {np.dtype(np.float64): lib.lim_points_f64, np.dtype(np.float32): lib.lim_points_f32}[
        p.dtype]
    n, reps = len(p), _reps(len(p), 1_000_000)
    aptr, iptr, optr = a12.ctypes.data, p.ctypes.data, out.ctypes.data

    def fn(keep=(a12, p, out)):
        fn_c(aptr, iptr, optr, n, reps)

    return Case(fn, per_call=reps, answer=lambda: (fn(), out.copy())[1])


def copy_case(p):
    """memcpy of the bytes of ``p`` into another array of the same size."""
    skip = _skip()
    if skip:
        return skip
    lib = load()
    p = np.ascontiguousarray(p)
    out = np.empty_like(p)
    reps = _reps(len(p), 1_000_000)
    iptr, optr, nbytes = p.ctypes.data, out.ctypes.data, p.nbytes

    def fn(keep=(p, out)):
        lib.lim_copy(iptr, optr, nbytes, reps)

    return Case(fn, per_call=reps)
