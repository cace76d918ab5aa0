# cython: language_level=3
"""Kernels on homogeneous transforms stored as row-major ``double[16]``.

Layout (row-major, ``m[4*i + j]`` is row i, column j)::

    [ R00 R01 R02 | t0 ]      p_dst = R @ p_src + t
    [ R10 R11 R12 | t1 ]
    [ R20 R21 R22 | t2 ]
    [  0   0   0  |  1 ]

Every transform that reaches a node has been validated to have the last row
exactly ``0 0 0 1`` (planar and translation-only transforms are embedded in
this form too), so the kernels never read or compute that row: composition
costs 36 multiplies instead of 64.

All functions here are ``inline`` and pure arithmetic, ``noexcept nogil``;
those that can fail return a status code (``POS_OK`` = 0) and never touch
Python.  The Python boundary turns the codes into exceptions.
"""

from libc.math cimport fabs, isfinite, sqrt
from libc.string cimport memcpy

# Status codes shared by every kernel (C enums, so consumers can switch on them).
cdef enum:
    POS_OK = 0
    POS_ERR_HOP_LIMIT = 1      # a walk needed more hops than allowed
    POS_ERR_SINGULAR = 2       # an affine transform could not be inverted
    POS_ERR_NONFINITE = 3      # NaN or inf in a transform
    POS_ERR_LAST_ROW = 4       # last row is not exactly 0 0 0 1
    POS_ERR_NOT_ORTHONORMAL = 5
    POS_ERR_REFLECTION = 6     # orthonormal but det -1
    POS_ERR_NOT_PLANAR = 7     # planar (Rigid2) embedding violated
    POS_ERR_NOMEM = 8          # out of memory

# Kinds of transform (the traits ids stored in each node).
cdef enum:
    POS_RIGID3 = 0
    POS_AFFINE3 = 1
    POS_OFFSET3 = 2
    POS_RIGID2 = 3

cdef extern from *:
    """
    /* Tolerance of the rigid check: |R^T R - I| <= 1e-6 entry-wise. */
    #define POS_ORTHO_TOL 1e-6
    /* An affine map is singular when |det| <= POS_SINGULAR_RTOL * (product of
       the row norms of its linear part): Hadamard's bound makes it scale-free. */
    #define POS_SINGULAR_RTOL 1e-12
    """
    const double POS_ORTHO_TOL
    const double POS_SINGULAR_RTOL


# The composition kernel is written in C (verbatim below, so that a consumer
# that cimports this file needs no extra include path).  The walks multiply
# one node's local transform into an accumulator per hop: a chain of
# dependent 3x4 products, so its cost is the latency of one product.  Rows are
# held as pairs of doubles, ``(c0, c1)`` and ``(c2, c3)``: on x86-64 each pair
# is one SSE2 register (SSE2 is part of the x86-64 baseline: no -march flag and
# no runtime dispatch), elsewhere the same formula runs on scalars.  Both
# paths evaluate every entry with the same operations in the same order,
# ``((a_i0 b_0j + a_i1 b_1j) + a_i2 b_2j) + a_i3 [j == 3]``, so results are
# bit-identical across architectures (adding -0.0 to columns 0..2 is exact).
cdef extern from *:
    """
    #if defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2)
    #include <emmintrin.h>
    #define POS_HAVE_SSE2 1
    typedef __m128d pos_pair;
    #define POS_PAIR_LOAD(p) _mm_loadu_pd(p)
    #define POS_PAIR_STORE(p, v) _mm_storeu_pd((p), (v))
    #define POS_PAIR_SPLAT(x) _mm_set1_pd(x)
    #define POS_PAIR_ADD(x, y) _mm_add_pd((x), (y))
    #define POS_PAIR_MUL(x, y) _mm_mul_pd((x), (y))
    #define POS_PAIR_SET(lo, hi) _mm_set_pd((hi), (lo))
    #else
    #define POS_HAVE_SSE2 0
    typedef struct { double lo, hi; } pos_pair;
    static inline pos_pair pos_pair_make(double lo, double hi) {
        pos_pair r; r.lo = lo; r.hi = hi; return r;
    }
    #define POS_PAIR_LOAD(p) pos_pair_make((p)[0], (p)[1])
    #define POS_PAIR_STORE(p, v) ((p)[0] = (v).lo, (p)[1] = (v).hi)
    #define POS_PAIR_SPLAT(x) pos_pair_make((x), (x))
    #define POS_PAIR_ADD(x, y) pos_pair_make((x).lo + (y).lo, (x).hi + (y).hi)
    #define POS_PAIR_MUL(x, y) pos_pair_make((x).lo * (y).lo, (x).hi * (y).hi)
    #define POS_PAIR_SET(lo, hi) pos_pair_make((lo), (hi))
    #endif

    /* A 3x4 accumulator in registers: row i is (r[2i], r[2i+1]). */
    typedef struct { pos_pair r[6]; } pos_acc;

    static inline void pos_acc_load(pos_acc* s, const double* m) {
        int k;
        for (k = 0; k < 6; k++) s->r[k] = POS_PAIR_LOAD(m + 2 * k);
    }

    static inline void pos_acc_store(double* out, const pos_acc* s) {
        int k;
        for (k = 0; k < 6; k++) POS_PAIR_STORE(out + 2 * k, s->r[k]);
        out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
    }

    /* s = a @ s.  Every row of a is read before s changes, and a is only read:
       a may point into the memory s was loaded from. */
    static inline void pos_acc_lmul(pos_acc* s, const double* a) {
        pos_acc r;
        int i;
        for (i = 0; i < 3; i++) {
            const pos_pair x = POS_PAIR_SPLAT(a[4 * i]);
            const pos_pair y = POS_PAIR_SPLAT(a[4 * i + 1]);
            const pos_pair z = POS_PAIR_SPLAT(a[4 * i + 2]);
            const pos_pair t = POS_PAIR_SET(-0.0, a[4 * i + 3]);
            r.r[2 * i] = POS_PAIR_ADD(POS_PAIR_ADD(POS_PAIR_MUL(x, s->r[0]),
                                                   POS_PAIR_MUL(y, s->r[2])),
                                      POS_PAIR_MUL(z, s->r[4]));
            r.r[2 * i + 1] = POS_PAIR_ADD(
                POS_PAIR_ADD(POS_PAIR_ADD(POS_PAIR_MUL(x, s->r[1]), POS_PAIR_MUL(y, s->r[3])),
                             POS_PAIR_MUL(z, s->r[5])),
                t);
        }
        *s = r;
    }

    /* out = a @ b; out may alias a or b (b is read whole, a row by row before
       the row of out it produces is written). */
    static inline void pos_compose(double* out, const double* a, const double* b) {
        pos_acc s;
        pos_acc_load(&s, b);
        pos_acc_lmul(&s, a);
        pos_acc_store(out, &s);
    }
    """
    const bint POS_HAVE_SSE2
    ctypedef struct pos_acc:
        pass
    void pos_acc_load(pos_acc* s, const double* m) noexcept nogil
    void pos_acc_store(double* out, const pos_acc* s) noexcept nogil
    void pos_acc_lmul(pos_acc* s, const double* a) noexcept nogil
    void pos_compose(double* out, const double* a, const double* b) noexcept nogil


# A second accumulator for CPUs with AVX, chosen at run time (x86 with GCC or
# Clang only): one 256-bit register a row, so the 3x4 product is 9 multiplies
# and 9 adds instead of 18 and 15, and two accumulators (node_map's two
# sides) fit in the 16 registers without spilling.  It evaluates every entry
# with the operations and order of ``pos_acc_lmul`` (no FMA: ``target("avx")``
# does not enable it, so nothing can be contracted), adding ``-0.0`` to
# column 2 as the SSE2 path does and to columns 0 and 1 as well, which is
# exact: results are bit-identical to the portable path.  Functions compiled
# for AVX are only called after ``pos_cpu_simd()`` reported it, and only from
# other ``POS_TARGET_AVX`` functions (a whole walk, not one hop, is
# dispatched: see ``_node.pxd``).  ``pos_cpu_simd()`` is 0 (portable) or 1
# (AVX); it is 0 wherever the dispatch is not compiled (MSVC, other
# architectures), and ``POS_HAVE_AVX_DISPATCH`` says which.
cdef extern from *:
    """
    #if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
    #include <immintrin.h>
    #define POS_HAVE_AVX_DISPATCH 1
    #define POS_TARGET_AVX __attribute__((target("avx")))

    static inline int pos_cpu_simd(void) {
        __builtin_cpu_init();   /* also checks that the OS saves the ymm state */
        return __builtin_cpu_supports("avx") ? 1 : 0;
    }

    /* A 3x4 accumulator: row i is r[i] = (c0, c1, c2, c3). */
    typedef struct { __m256d r[3]; } pos_acc4;

    static inline POS_TARGET_AVX void pos_acc4_load(pos_acc4* s, const double* m) {
        s->r[0] = _mm256_loadu_pd(m);
        s->r[1] = _mm256_loadu_pd(m + 4);
        s->r[2] = _mm256_loadu_pd(m + 8);
    }

    static inline POS_TARGET_AVX void pos_acc4_store(double* out, const pos_acc4* s) {
        _mm256_storeu_pd(out, s->r[0]);
        _mm256_storeu_pd(out + 4, s->r[1]);
        _mm256_storeu_pd(out + 8, s->r[2]);
        _mm256_storeu_pd(out + 12, _mm256_set_pd(1.0, 0.0, 0.0, 0.0));
    }

    /* s = a @ s, as pos_acc_lmul (a may point into what s was loaded from). */
    static inline POS_TARGET_AVX void pos_acc4_lmul(pos_acc4* s, const double* a) {
        pos_acc4 r;
        int i;
        for (i = 0; i < 3; i++) {
            const __m256d x = _mm256_broadcast_sd(a + 4 * i);
            const __m256d y = _mm256_broadcast_sd(a + 4 * i + 1);
            const __m256d z = _mm256_broadcast_sd(a + 4 * i + 2);
            /* (-0.0, -0.0, -0.0, a_i3): one blend off the chain of hops */
            const __m256d t = _mm256_blend_pd(_mm256_set1_pd(-0.0),
                                              _mm256_broadcast_sd(a + 4 * i + 3), 8);
            r.r[i] = _mm256_add_pd(
                _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, s->r[0]), _mm256_mul_pd(y, s->r[1])),
                              _mm256_mul_pd(z, s->r[2])),
                t);
        }
        *s = r;
    }
    #else
    #define POS_HAVE_AVX_DISPATCH 0
    static inline int pos_cpu_simd(void) { return 0; }
    #endif
    """
    const bint POS_HAVE_AVX_DISPATCH
    int pos_cpu_simd() noexcept nogil


cdef inline void tf_identity(double* m) noexcept nogil:
    cdef int i
    for i in range(16):
        m[i] = 0.0
    m[0] = 1.0
    m[5] = 1.0
    m[10] = 1.0
    m[15] = 1.0


cdef inline void tf_copy(double* dst, const double* src) noexcept nogil:
    memcpy(dst, src, 16 * sizeof(double))


cdef inline void tf_compose(double* out, const double* a, const double* b) noexcept nogil:
    """``out = a @ b`` (``a`` after ``b``); ``out`` may alias ``a`` or ``b``."""
    pos_compose(out, a, b)


cdef inline void tf_invert_rigid(double* out, const double* m) noexcept nogil:
    """Inverse of ``[R | t]`` with R orthonormal: ``[R^T | -R^T t]``; may alias."""
    cdef double r[12]
    cdef int i
    for i in range(3):
        r[4 * i] = m[i]
        r[4 * i + 1] = m[4 + i]
        r[4 * i + 2] = m[8 + i]
        r[4 * i + 3] = 0.0 - (m[i] * m[3] + m[4 + i] * m[7] + m[8 + i] * m[11])
    memcpy(out, r, 12 * sizeof(double))
    out[12] = 0.0
    out[13] = 0.0
    out[14] = 0.0
    out[15] = 1.0


cdef inline double tf_det3(const double* m) noexcept nogil:
    """Determinant of the linear (upper-left 3x3) part."""
    return (m[0] * (m[5] * m[10] - m[6] * m[9])
            - m[1] * (m[4] * m[10] - m[6] * m[8])
            + m[2] * (m[4] * m[9] - m[5] * m[8]))


cdef inline double tf_row_norm_product(const double* m) noexcept nogil:
    cdef double p = 1.0
    cdef int i
    for i in range(3):
        p *= sqrt(m[4 * i] * m[4 * i] + m[4 * i + 1] * m[4 * i + 1]
                  + m[4 * i + 2] * m[4 * i + 2])
    return p


cdef inline int tf_invert_affine(double* out, const double* m) noexcept nogil:
    """General inverse of ``[A | t]``: ``[A^-1 | -A^-1 t]``; may alias.

    Returns ``POS_ERR_SINGULAR`` (and leaves ``out`` untouched) when A is
    singular to working precision, never a silent NaN.
    """
    cdef double det = tf_det3(m)
    if not isfinite(det) or fabs(det) <= POS_SINGULAR_RTOL * tf_row_norm_product(m):
        return POS_ERR_SINGULAR
    cdef double r[12]
    cdef double inv = 1.0 / det
    # adjugate / det
    r[0] = (m[5] * m[10] - m[6] * m[9]) * inv
    r[1] = (m[2] * m[9] - m[1] * m[10]) * inv
    r[2] = (m[1] * m[6] - m[2] * m[5]) * inv
    r[4] = (m[6] * m[8] - m[4] * m[10]) * inv
    r[5] = (m[0] * m[10] - m[2] * m[8]) * inv
    r[6] = (m[2] * m[4] - m[0] * m[6]) * inv
    r[8] = (m[4] * m[9] - m[5] * m[8]) * inv
    r[9] = (m[1] * m[8] - m[0] * m[9]) * inv
    r[10] = (m[0] * m[5] - m[1] * m[4]) * inv
    cdef int i
    for i in range(3):
        r[4 * i + 3] = 0.0 - (r[4 * i] * m[3] + r[4 * i + 1] * m[7] + r[4 * i + 2] * m[11])
    for i in range(12):
        if not isfinite(r[i]):
            return POS_ERR_SINGULAR
    memcpy(out, r, 12 * sizeof(double))
    out[12] = 0.0
    out[13] = 0.0
    out[14] = 0.0
    out[15] = 1.0
    return POS_OK


cdef inline int tf_invert(double* out, const double* m, int kind) noexcept nogil:
    """Inverse for a transform of the given kind (rigid kinds transpose)."""
    if kind == POS_AFFINE3:
        return tf_invert_affine(out, m)
    tf_invert_rigid(out, m)
    return POS_OK


cdef inline void tf_apply_point(double* out, const double* m, const double* p) noexcept nogil:
    """``out = R p + t``; ``out`` may alias ``p``."""
    cdef double x = p[0], y = p[1], z = p[2]
    out[0] = m[0] * x + m[1] * y + m[2] * z + m[3]
    out[1] = m[4] * x + m[5] * y + m[6] * z + m[7]
    out[2] = m[8] * x + m[9] * y + m[10] * z + m[11]


cdef inline void tf_apply_vector(double* out, const double* m, const double* v) noexcept nogil:
    """``out = R v`` (free vectors are rotated, never translated); may alias."""
    cdef double x = v[0], y = v[1], z = v[2]
    out[0] = m[0] * x + m[1] * y + m[2] * z
    out[1] = m[4] * x + m[5] * y + m[6] * z
    out[2] = m[8] * x + m[9] * y + m[10] * z


cdef inline int tf_check(const double* m, int kind) noexcept nogil:
    """Status of ``m`` as a transform of ``kind`` (``POS_OK`` if acceptable)."""
    cdef int i, j, k
    cdef double s
    for i in range(16):
        if not isfinite(m[i]):
            return POS_ERR_NONFINITE
    if m[12] != 0.0 or m[13] != 0.0 or m[14] != 0.0 or m[15] != 1.0:
        return POS_ERR_LAST_ROW
    if kind == POS_AFFINE3:
        s = tf_det3(m)
        if fabs(s) <= POS_SINGULAR_RTOL * tf_row_norm_product(m):
            return POS_ERR_SINGULAR
        return POS_OK
    if kind == POS_RIGID2:
        if (m[2] != 0.0 or m[6] != 0.0 or m[8] != 0.0 or m[9] != 0.0
                or m[10] != 1.0 or m[11] != 0.0):
            return POS_ERR_NOT_PLANAR
    # R^T R = I within the tolerance: columns orthonormal.
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for k in range(3):
                s += m[4 * k + i] * m[4 * k + j]
            if fabs(s - (1.0 if i == j else 0.0)) > POS_ORTHO_TOL:
                return POS_ERR_NOT_ORTHONORMAL
    if tf_det3(m) < 0.0:
        return POS_ERR_REFLECTION
    return POS_OK


cdef inline double tf_ortho_deviation(const double* m) noexcept nogil:
    """``max |R^T R - I|`` over the entries, R the rotation part (what
    ``tf_check`` compares with ``POS_ORTHO_TOL``)."""
    cdef int i, j, k
    cdef double s, worst = 0.0
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for k in range(3):
                s += m[4 * k + i] * m[4 * k + j]
            s = fabs(s - (1.0 if i == j else 0.0))
            if s > worst:
                worst = s
    return worst
