/* ninpos: the AVX kernels of contiguous (N, 3) clouds (see ninpos/_cloud.pyx).
 *
 * Blocks of 4 float64 or 8 float32 points (three 256-bit loads) are
 * de-interleaved into x, y, z registers with blends, one lane swap and
 * in-lane shuffles, mapped with broadcast coefficients, re-interleaved and
 * stored, from the first point whose output is 32-byte aligned (the points
 * before it, and the tail, run the scalar formula).  Each output is
 * ((r_i0 x + r_i1 y) + r_i2 z) + t_i, the portable loop's operations in its
 * order and in the cloud's dtype, with no FMA (AVX does not enable it): the
 * same bits as the portable path.  A block is read whole before it is
 * written, so in place (o == s) is fine.  c holds the coefficients in the
 * dtype, row-major 3x4 (t zero for vectors).  Called only when
 * pos_cpu_simd() reported AVX.
 */
#ifndef NINPOS_POS_CLOUD_H
#define NINPOS_POS_CLOUD_H

#include <Python.h>   /* Py_ssize_t (already included by every Cython module) */

#include "pos_acc.h"  /* POS_HAVE_AVX_DISPATCH, POS_TARGET_AVX, <immintrin.h> */
#include <stdint.h>

/* Point i of s mapped into o by the formula of every path (in the cloud's
   dtype, operations in this order): the AVX kernels' head and tail. */
static inline void pos_cloud3_d_point(const double* s, double* o, Py_ssize_t i, const double* c) {
    const double px = s[3 * i], py = s[3 * i + 1], pz = s[3 * i + 2];
    o[3 * i] = c[0] * px + c[1] * py + c[2] * pz + c[3];
    o[3 * i + 1] = c[4] * px + c[5] * py + c[6] * pz + c[7];
    o[3 * i + 2] = c[8] * px + c[9] * py + c[10] * pz + c[11];
}

static inline void pos_cloud3_f_point(const float* s, float* o, Py_ssize_t i, const float* c) {
    const float px = s[3 * i], py = s[3 * i + 1], pz = s[3 * i + 2];
    o[3 * i] = c[0] * px + c[1] * py + c[2] * pz + c[3];
    o[3 * i + 1] = c[4] * px + c[5] * py + c[6] * pz + c[7];
    o[3 * i + 2] = c[8] * px + c[9] * py + c[10] * pz + c[11];
}

/* Points to map one by one first, so that the blocks' 256-bit stores are
   32-byte aligned (a store that straddles two cache lines costs about twice
   as much): a block of 4 doubles or 8 floats is 96 bytes, so once one block
   is aligned every later one is.  0 when no head of fewer than 8 points
   aligns o (item: the size of a coordinate) or the cloud is that short. */
static inline Py_ssize_t pos_cloud3_head(const void* o, Py_ssize_t item, Py_ssize_t n) {
    Py_ssize_t k;
    for (k = 0; k < 8 && k < n; k++) {
        if (((uintptr_t)o + (uintptr_t)(3 * item * k)) % 32 == 0) return k;
    }
    return 0;
}

#if POS_HAVE_AVX_DISPATCH
static inline POS_TARGET_AVX void pos_cloud3_d_avx(const double* s, double* o, Py_ssize_t n,
                                                   const double* c) {
    const __m256d r00 = _mm256_set1_pd(c[0]), r01 = _mm256_set1_pd(c[1]);
    const __m256d r02 = _mm256_set1_pd(c[2]), t0 = _mm256_set1_pd(c[3]);
    const __m256d r10 = _mm256_set1_pd(c[4]), r11 = _mm256_set1_pd(c[5]);
    const __m256d r12 = _mm256_set1_pd(c[6]), t1 = _mm256_set1_pd(c[7]);
    const __m256d r20 = _mm256_set1_pd(c[8]), r21 = _mm256_set1_pd(c[9]);
    const __m256d r22 = _mm256_set1_pd(c[10]), t2 = _mm256_set1_pd(c[11]);
    const Py_ssize_t head = pos_cloud3_head(o, sizeof(double), n);
    Py_ssize_t i = 0;
    for (; i < head; i++) pos_cloud3_d_point(s, o, i, c);
    for (; i + 4 <= n; i += 4) {
        const double* p = s + 3 * i;
        double* q = o + 3 * i;
        /* three whole registers, then (x0 y0 | x2 y2), (z0 x1 | z2 x3),
           (y1 z1 | y3 z3): two blends and one lane swap */
        const __m256d v0 = _mm256_loadu_pd(p), v1 = _mm256_loadu_pd(p + 4);
        const __m256d v2 = _mm256_loadu_pd(p + 8);
        const __m256d a = _mm256_blend_pd(v0, v1, 0xC);
        const __m256d b = _mm256_permute2f128_pd(v0, v2, 0x21);
        const __m256d e = _mm256_blend_pd(v1, v2, 0xC);
        const __m256d x = _mm256_shuffle_pd(a, b, 0xA);
        const __m256d y = _mm256_shuffle_pd(a, e, 0x5);
        const __m256d z = _mm256_shuffle_pd(b, e, 0xA);
        const __m256d ox = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(
            _mm256_mul_pd(r00, x), _mm256_mul_pd(r01, y)), _mm256_mul_pd(r02, z)), t0);
        const __m256d oy = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(
            _mm256_mul_pd(r10, x), _mm256_mul_pd(r11, y)), _mm256_mul_pd(r12, z)), t1);
        const __m256d oz = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(
            _mm256_mul_pd(r20, x), _mm256_mul_pd(r21, y)), _mm256_mul_pd(r22, z)), t2);
        const __m256d u = _mm256_shuffle_pd(ox, oy, 0x0);
        const __m256d v = _mm256_shuffle_pd(oz, ox, 0xA);
        const __m256d w = _mm256_shuffle_pd(oy, oz, 0xF);
        _mm256_storeu_pd(q, _mm256_permute2f128_pd(u, v, 0x20));
        _mm256_storeu_pd(q + 4, _mm256_blend_pd(u, w, 0x3));
        _mm256_storeu_pd(q + 8, _mm256_permute2f128_pd(v, w, 0x31));
    }
    for (; i < n; i++) pos_cloud3_d_point(s, o, i, c);
}

static inline POS_TARGET_AVX void pos_cloud3_f_avx(const float* s, float* o, Py_ssize_t n,
                                                   const float* c) {
    const __m256 r00 = _mm256_set1_ps(c[0]), r01 = _mm256_set1_ps(c[1]);
    const __m256 r02 = _mm256_set1_ps(c[2]), t0 = _mm256_set1_ps(c[3]);
    const __m256 r10 = _mm256_set1_ps(c[4]), r11 = _mm256_set1_ps(c[5]);
    const __m256 r12 = _mm256_set1_ps(c[6]), t1 = _mm256_set1_ps(c[7]);
    const __m256 r20 = _mm256_set1_ps(c[8]), r21 = _mm256_set1_ps(c[9]);
    const __m256 r22 = _mm256_set1_ps(c[10]), t2 = _mm256_set1_ps(c[11]);
    const Py_ssize_t head = pos_cloud3_head(o, sizeof(float), n);
    Py_ssize_t i = 0;
    for (; i < head; i++) pos_cloud3_f_point(s, o, i, c);
    for (; i + 8 <= n; i += 8) {
        const float* p = s + 3 * i;
        float* q = o + 3 * i;
        /* points 0-3 in the low lanes, 4-7 in the high ones:
           (x0 y0 z0 x1), (y1 z1 x2 y2), (z2 x3 y3 z3) */
        const __m256 v0 = _mm256_loadu_ps(p), v1 = _mm256_loadu_ps(p + 8);
        const __m256 v2 = _mm256_loadu_ps(p + 16);
        const __m256 m0 = _mm256_blend_ps(v0, v1, 0xF0);
        const __m256 m1 = _mm256_permute2f128_ps(v0, v2, 0x21);
        const __m256 m2 = _mm256_blend_ps(v1, v2, 0xF0);
        const __m256 t = _mm256_shuffle_ps(m1, m2, _MM_SHUFFLE(2, 1, 3, 2)); /* x2 y2 x3 y3 */
        const __m256 u = _mm256_shuffle_ps(m0, m1, _MM_SHUFFLE(1, 0, 2, 1)); /* y0 z0 y1 z1 */
        const __m256 x = _mm256_shuffle_ps(m0, t, _MM_SHUFFLE(2, 0, 3, 0));
        const __m256 y = _mm256_shuffle_ps(u, t, _MM_SHUFFLE(3, 1, 2, 0));
        const __m256 z = _mm256_shuffle_ps(u, m2, _MM_SHUFFLE(3, 0, 3, 1));
        const __m256 ox = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(
            _mm256_mul_ps(r00, x), _mm256_mul_ps(r01, y)), _mm256_mul_ps(r02, z)), t0);
        const __m256 oy = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(
            _mm256_mul_ps(r10, x), _mm256_mul_ps(r11, y)), _mm256_mul_ps(r12, z)), t1);
        const __m256 oz = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(
            _mm256_mul_ps(r20, x), _mm256_mul_ps(r21, y)), _mm256_mul_ps(r22, z)), t2);
        const __m256 a = _mm256_shuffle_ps(ox, oy, _MM_SHUFFLE(2, 0, 2, 0)); /* x0 x2 y0 y2 */
        const __m256 b = _mm256_shuffle_ps(oz, ox, _MM_SHUFFLE(3, 1, 2, 0)); /* z0 z2 x1 x3 */
        const __m256 e = _mm256_shuffle_ps(oy, oz, _MM_SHUFFLE(3, 1, 3, 1)); /* y1 y3 z1 z3 */
        const __m256 w0 = _mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0));
        const __m256 w1 = _mm256_shuffle_ps(e, a, _MM_SHUFFLE(3, 1, 2, 0));
        const __m256 w2 = _mm256_shuffle_ps(b, e, _MM_SHUFFLE(3, 1, 3, 1));
        _mm256_storeu_ps(q, _mm256_permute2f128_ps(w0, w1, 0x20));
        _mm256_storeu_ps(q + 8, _mm256_blend_ps(w0, w2, 0x0F));
        _mm256_storeu_ps(q + 16, _mm256_permute2f128_ps(w1, w2, 0x31));
    }
    for (; i < n; i++) pos_cloud3_f_point(s, o, i, c);
}
#else
/* Never called: pos_simd_level() is 0 without the dispatch. */
static inline void pos_cloud3_d_avx(const double* s, double* o, Py_ssize_t n, const double* c) {}
static inline void pos_cloud3_f_avx(const float* s, float* o, Py_ssize_t n, const float* c) {}
#endif

#endif /* NINPOS_POS_CLOUD_H */
