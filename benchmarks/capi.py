"""A downstream Cython consumer, built at benchmark time in a temporary folder.

It walks a ninpos chain to the world without the GIL through the Cython
interface (``cimport ninpos``), and runs a plain C reference loop (the same
3x4 composition, written the obvious way in scalar C, over nodes in one
contiguous array) as the hardware floor.  Both repeat the walk ``reps`` times
inside one call, so the Python call is not what is measured.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tempfile
import textwrap

import numpy as np

import ninpos

PYX = textwrap.dedent('''
    # cython: language_level=3, boundscheck=False, wraparound=False
    from libc.stdlib cimport free, malloc

    from ninpos._coordsys cimport Coordsys
    from ninpos._node cimport node_walk, pos_node

    cdef extern from *:
        """
        typedef struct ref_node { double m[12]; const struct ref_node* parent; } ref_node;

        /* The reference loop: acc = parent @ acc, scalar C, acc in locals. */
        static void ref_walk(const ref_node* n, double* out) {
            double r[12], acc[12];
            int i;
            for (i = 0; i < 12; i++) acc[i] = n->m[i];
            for (n = n->parent; n; n = n->parent) {
                const double* a = n->m;
                for (i = 0; i < 3; i++) {
                    double x = a[4*i], y = a[4*i+1], z = a[4*i+2];
                    r[4*i]   = x*acc[0] + y*acc[4] + z*acc[8];
                    r[4*i+1] = x*acc[1] + y*acc[5] + z*acc[9];
                    r[4*i+2] = x*acc[2] + y*acc[6] + z*acc[10];
                    r[4*i+3] = x*acc[3] + y*acc[7] + z*acc[11] + a[4*i+3];
                }
                for (i = 0; i < 12; i++) acc[i] = r[i];
            }
            for (i = 0; i < 12; i++) out[i] = acc[i];
            out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
        }
        """
        ctypedef struct ref_node:
            double m[12]
            const ref_node* parent
        void ref_walk(const ref_node* n, double* out) noexcept nogil


    def consumer_walk(Coordsys cs, long reps, double[::1] out):
        """Walk ``cs`` to the world ``reps`` times without the GIL."""
        cdef const pos_node* n = &cs.node.c
        cdef long i
        cdef int rc = 0
        with nogil:
            for i in range(reps):
                rc |= node_walk(n, 1 << 30, &out[0])
        return rc


    cdef class RefChain:
        """The chain (root first) as C structs in one array."""
        cdef ref_node* nodes
        cdef Py_ssize_t n

        def __cinit__(self, const double[:, :, ::1] tfs):
            cdef Py_ssize_t i, k
            self.n = tfs.shape[0]
            self.nodes = <ref_node*>malloc(self.n * sizeof(ref_node))
            if self.nodes == NULL:
                raise MemoryError()
            for i in range(self.n):
                for k in range(12):
                    self.nodes[i].m[k] = tfs[i, k // 4, k % 4]
                self.nodes[i].parent = &self.nodes[i - 1] if i > 0 else NULL

        def __dealloc__(self):
            free(self.nodes)

        def walk(self, long reps, double[::1] out):
            """Walk the leaf to the root ``reps`` times (plain C, no GIL)."""
            cdef long i
            with nogil:
                for i in range(reps):
                    ref_walk(&self.nodes[self.n - 1], &out[0])
''')

SETUP = textwrap.dedent('''
    import numpy, ninpos
    from Cython.Build import cythonize
    from setuptools import Extension, setup
    ext = Extension("_ninpos_bench_capi", ["_ninpos_bench_capi.pyx"],
                    include_dirs=[numpy.get_include(), ninpos.get_include()],
                    extra_compile_args=["-O3"])
    setup(ext_modules=cythonize([ext], include_path=[ninpos.get_include()], quiet=True),
          script_args=["build_ext", "--inplace", "-q"])
''')

_module = None
_error = None


def build():
    """The compiled consumer module, or raise ``RuntimeError`` with the reason."""
    global _module, _error
    if _module is not None:
        return _module
    if _error is not None:
        raise RuntimeError(_error)
    tmp = tempfile.mkdtemp(prefix="ninpos_bench_capi_")
    with open(os.path.join(tmp, "_ninpos_bench_capi.pyx"), "w") as f:
        f.write(PYX)
    with open(os.path.join(tmp, "setup.py"), "w") as f:
        f.write(SETUP)
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(ninpos.__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "setup.py"], cwd=tmp, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        _error = ("the Cython consumer of ninpos did not build (needs the .pxd "
                  "interface and a C compiler):\n" + proc.stderr[-2000:])
        raise RuntimeError(_error)
    so = [f for f in os.listdir(tmp) if f.startswith("_ninpos_bench_capi") and
          f.endswith((".so", ".pyd"))][0]
    spec = importlib.util.spec_from_file_location("_ninpos_bench_capi", os.path.join(tmp, so))
    _module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(_module)
    return _module


def capi_walk(depth):
    """a Cython consumer walking frame -> world without the GIL (per walk)."""
    from benchmarks.cases import Case, Chain, Skip

    try:
        mod = build()
    except RuntimeError as exc:
        reason = Skip(str(exc).splitlines()[0])
        return {"ninpos cimport, nogil": reason, "floor: plain C loop": reason}
    ch = Chain(depth)
    reps = max(1, 20_000 // depth)
    out = np.empty(16)
    out_ref = np.empty(16)
    ref = mod.RefChain(np.ascontiguousarray(np.stack(ch.tfs)))
    leaf = ch.leaf

    def consumer():
        if mod.consumer_walk(leaf, reps, out) != 0:
            raise RuntimeError("node_walk failed")
        return out.reshape(4, 4)

    def floor():
        ref.walk(reps, out_ref)
        return out_ref.reshape(4, 4)

    return {"ninpos cimport, nogil": Case(consumer, per_call=reps),
            "floor: plain C loop": Case(floor, per_call=reps)}
