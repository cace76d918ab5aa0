/* ninpos: the 3x4 accumulators of the walks and the composition kernel.
 *
 * Transforms are row-major double[16] homogeneous matrices whose last row is
 * exactly 0 0 0 1 (checked before they reach a node), so only the top 3x4 is
 * computed.  The walks multiply one node's local transform into an
 * accumulator per hop: a chain of dependent 3x4 products, so a walk costs the
 * latency of one product per hop.  Every entry is summed as a tree,
 *     (a_i0 b_0j + a_i1 b_1j) + (a_i2 b_2j + a_i3 [j == 3]),
 * one multiply and two adds deep where a left-to-right sum is three adds
 * deep: one add less on the chain of each hop.
 *
 * pos_acc (any CPU): rows are held as pairs of doubles, (c0, c1) and
 * (c2, c3).  On x86-64 each pair is one SSE2 register (SSE2 is part of the
 * x86-64 baseline: no -march flag and no run-time dispatch), elsewhere the
 * same formula runs on scalars.  Both paths evaluate every entry with the
 * same operations in the same order, so results are bit-identical across
 * architectures (adding -0.0 to columns 0..2 is exact, and the (c0, c1)
 * pair leaves that add out).  Build with -ffp-contract=off: a fused
 * multiply-add would change the bits.
 *
 * pos_acc4 (x86 with GCC or Clang, chosen at run time): one 256-bit register
 * a row, so the 3x4 product is 9 multiplies and 9 adds instead of 18 and 15,
 * and two accumulators (the two sides of a map walk) fit in the 16 registers
 * without spilling.  It evaluates every entry with the operations and order
 * of pos_acc_lmul (no FMA: target("avx") does not enable it), adding -0.0 to
 * columns 0..2, which is exact: results are bit-identical to pos_acc.
 * Functions compiled for AVX (POS_TARGET_AVX) are only called after
 * pos_cpu_simd() reported it, and only from other POS_TARGET_AVX functions:
 * a whole walk, not one hop, is dispatched (see pos_walk.h).
 *
 * pos_cpu_simd() is 0 (portable) or 1 (AVX); it is 0 wherever the dispatch
 * is not compiled (MSVC, other architectures), and POS_HAVE_AVX_DISPATCH says
 * which.  Declared for Cython in ninpos/_kernels.pxd.
 */
#ifndef NINPOS_POS_ACC_H
#define NINPOS_POS_ACC_H

/* -- pos_acc: SSE2 pairs or scalars ----------------------------------------- */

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
    pos_pair r;
    r.lo = lo;
    r.hi = hi;
    return r;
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
    out[12] = 0.0;
    out[13] = 0.0;
    out[14] = 0.0;
    out[15] = 1.0;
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
            POS_PAIR_ADD(POS_PAIR_MUL(x, s->r[1]), POS_PAIR_MUL(y, s->r[3])),
            POS_PAIR_ADD(POS_PAIR_MUL(z, s->r[5]), t));
    }
    *s = r;
}

/* out (top 3x4) = the inverse of [R | t] with R orthonormal, [R^T | -R^T t]
   (the last row of out is not written); out may alias m.  The one rigid
   inverse: tf_invert_rigid (ninpos/_kernels.pxd) and the map walk call it. */
static inline void pos_invert_rigid(double* out, const double* m) {
    double r[12];
    int i;
    for (i = 0; i < 3; i++) {
        r[4 * i] = m[i];
        r[4 * i + 1] = m[4 + i];
        r[4 * i + 2] = m[8 + i];
        r[4 * i + 3] = 0.0 - (m[i] * m[3] + m[4 + i] * m[7] + m[8 + i] * m[11]);
    }
    for (i = 0; i < 12; i++) out[i] = r[i];
}

/* out = a @ b; out may alias a or b (b is read whole, a row by row before
   the row of out it produces is written). */
static inline void pos_compose(double* out, const double* a, const double* b) {
    pos_acc s;
    pos_acc_load(&s, b);
    pos_acc_lmul(&s, a);
    pos_acc_store(out, &s);
}

/* -- pos_acc4: AVX, dispatched at run time ----------------------------------- */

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
            _mm256_add_pd(_mm256_mul_pd(x, s->r[0]), _mm256_mul_pd(y, s->r[1])),
            _mm256_add_pd(_mm256_mul_pd(z, s->r[2]), t));
    }
    *s = r;
}
#else
#define POS_HAVE_AVX_DISPATCH 0
static inline int pos_cpu_simd(void) { return 0; }
#endif

#endif /* NINPOS_POS_ACC_H */
