"""A downstream Cython consumer, built at benchmark time in a temporary folder.

The consumer walks a ninpos chain to the world without the GIL through the
public C API (``from ninpos cimport capi``: ``pos_coordsys_node`` and
``pos_walk``), exactly as a user's extension would.  Its floor is the fastest
C walk this machine runs over the same chain held in one contiguous array:
rigid 3x4 rows, one 256-bit register a row, composed with AVX2 and FMA
(compiled with a target attribute and chosen at run time only when the CPU
has both).  On other CPUs the floor is the portable scalar loop (what the
compiler makes of it at -O3), and the implementation's name in the table
says which one ran.  Both repeat the walk ``reps`` times inside one call, so
the Python call is not what is measured.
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

from benchmarks.common import Case, Chain, Skip

CONSUMER = "ninpos cimport capi, nogil"
FLOOR_SIMD = "floor: C, AVX2+FMA rows"
FLOOR_PORTABLE = "floor: C, scalar (no AVX2+FMA here)"

PYX = textwrap.dedent('''
    # cython: language_level=3, boundscheck=False, wraparound=False
    from libc.stdlib cimport free, malloc

    from ninpos cimport capi

    cdef extern from *:
        """
        typedef struct ref_node { double m[12]; const struct ref_node* parent; } ref_node;

        /* Portable: acc = parent @ acc on the 3x4 rows, scalar C, acc in locals. */
        static void ref_walk_scalar(const ref_node* n, double* out) {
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

        #if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
        #include <immintrin.h>
        #define REF_HAVE_SIMD 1
        /* One row of acc per register; row i of parent @ acc is
           a[i0] r0 + a[i1] r1 + a[i2] r2 + (0, 0, 0, a[i3]), summed as two
           independent halves so that a hop costs mul -> fma -> add of latency. */
        #define REF_ROW(i, out_row)                                               \\
            do {                                                                  \\
                __m256d p = _mm256_mul_pd(_mm256_broadcast_sd(a + 4*(i)), r0);    \\
                __m256d q = _mm256_fmadd_pd(_mm256_broadcast_sd(a + 4*(i) + 2), r2, \\
                    _mm256_blend_pd(zero, _mm256_broadcast_sd(a + 4*(i) + 3), 8)); \\
                p = _mm256_fmadd_pd(_mm256_broadcast_sd(a + 4*(i) + 1), r1, p);   \\
                out_row = _mm256_add_pd(p, q);                                    \\
            } while (0)
        __attribute__((target("avx2,fma")))
        static void ref_walk_simd(const ref_node* n, double* out) {
            const __m256d zero = _mm256_setzero_pd();
            __m256d r0 = _mm256_loadu_pd(n->m), r1 = _mm256_loadu_pd(n->m + 4);
            __m256d r2 = _mm256_loadu_pd(n->m + 8), s0, s1, s2;
            for (n = n->parent; n; n = n->parent) {
                const double* a = n->m;
                REF_ROW(0, s0);
                REF_ROW(1, s1);
                REF_ROW(2, s2);
                r0 = s0; r1 = s1; r2 = s2;
            }
            _mm256_storeu_pd(out, r0);
            _mm256_storeu_pd(out + 4, r1);
            _mm256_storeu_pd(out + 8, r2);
            out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
        }
        static int ref_simd_available(void) {
            __builtin_cpu_init();
            return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
        }
        #else
        #define REF_HAVE_SIMD 0
        static void ref_walk_simd(const ref_node* n, double* out) { ref_walk_scalar(n, out); }
        static int ref_simd_available(void) { return 0; }
        #endif
        """
        ctypedef struct ref_node:
            double m[12]
            const ref_node* parent
        void ref_walk_scalar(const ref_node* n, double* out) noexcept nogil
        void ref_walk_simd(const ref_node* n, double* out) noexcept nogil
        int ref_simd_available() noexcept nogil


    def simd_available():
        """True when this CPU runs the AVX2+FMA floor."""
        return bool(ref_simd_available())


    def consumer_walk(cs, long reps, double[::1] out):
        """Walk ``cs`` to the world ``reps`` times without the GIL (public C API)."""
        cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
        cdef long limit = capi.pos_default_hop_limit()
        cdef long i
        cdef int rc = capi.POS_OK
        with nogil:
            for i in range(reps):
                rc |= capi.pos_walk(n, limit, &out[0])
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

        def walk(self, long reps, double[::1] out, bint simd):
            """Walk the leaf to the root ``reps`` times (C, no GIL); ``simd``:
            the AVX2+FMA loop (only where ``simd_available()``)."""
            cdef long i
            cdef const ref_node* leaf = &self.nodes[self.n - 1]
            if simd and not ref_simd_available():
                raise ValueError("this CPU has no AVX2+FMA")
            with nogil:
                if simd:
                    for i in range(reps):
                        ref_walk_simd(leaf, &out[0])
                else:
                    for i in range(reps):
                        ref_walk_scalar(leaf, &out[0])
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
        _error = ("the Cython consumer of ninpos did not build (needs ninpos/capi.pxd "
                  "and a C compiler):\n" + proc.stderr[-2000:])
        raise RuntimeError(_error)
    so = [f for f in os.listdir(tmp) if f.startswith("_ninpos_bench_capi") and
          f.endswith((".so", ".pyd"))][0]
    spec = importlib.util.spec_from_file_location("_ninpos_bench_capi", os.path.join(tmp, so))
    _module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(_module)
    return _module


def floor_name():
    """The name of the floor this machine runs (the AVX2+FMA one or the portable one)."""
    return FLOOR_SIMD if build().simd_available() else FLOOR_PORTABLE


def capi_walk(depth):
    """a Cython consumer walking frame -> world without the GIL (per walk)."""
    try:
        mod = build()
    except RuntimeError as exc:
        reason = Skip(str(exc).splitlines()[0])
        return {CONSUMER: reason, "floor: C": reason}
    ch = Chain(depth)
    reps = max(1, 20_000 // depth)
    out = np.empty(16)
    out_ref = np.empty(16)
    ref = mod.RefChain(np.ascontiguousarray(np.stack(ch.tfs)))
    leaf = ch.leaf
    simd = mod.simd_available()

    def consumer():
        if mod.consumer_walk(leaf, reps, out) != 0:
            raise RuntimeError("pos_walk failed")
        return out.reshape(4, 4)

    def floor():
        ref.walk(reps, out_ref, simd)
        return out_ref.reshape(4, 4)

    return {CONSUMER: Case(consumer, per_call=reps),
            floor_name(): Case(floor, per_call=reps)}
