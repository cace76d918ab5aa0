/* ninpos: sine and cosine of the same argument, scalar and four at a time.
 *
 * The rotation builders (pos_rotations.h) and the slerp of the stamped walks
 * (pos_history.h) need sin and cos of one angle, often of many angles at once.
 * pos_sincos() computes both for one argument; pos_sincos_n() for an array,
 * four lanes of AVX at a time where the CPU has it (chosen by the caller, see
 * pos_sincos_n_simd).  Every path gives the same bits: the AVX lanes run the
 * scalar formula, operation for operation, with no FMA (builds use
 * -ffp-contract=off and target("avx") does not enable FMA).
 *
 * Accuracy rule (docs/design.md, "Sine and cosine"): for |x| <= POS_SINCOS_MAX
 * (2^20) the result is within 1 ulp of the exact value, so within 1 ulp of
 * libm's sin and cos (which round to within 1 ulp, and glibc's nearly
 * correctly); beyond that bound, for inf and for NaN, the results ARE libm's
 * sin(x) and cos(x) (NaN in, NaN out; inf gives NaN), on every path.
 * sin(-0.0) is -0.0, as in libm.
 *
 * Method:
 *   1. Cody-Waite reduction by pi/2: n = x * 2/pi rounded to nearest (the
 *      1.5 * 2^52 trick: exact for |x * 2/pi| < 2^51), then the reduced
 *      argument x - n pi/2 as a head y0 and a tail y1 (|y1| <= ulp(y0) / 2).
 *      Short form: x - n P1 - n P1t, pi/2 = P1 (33 bits) + P1t to 2^-87,
 *      good to 2^-65 relative unless x is within |n| 2^-20 of n pi/2.  Long
 *      form, for those: pi/2 split into three parts of 33 bits and a fourth
 *      (P1 + P2 + P3 + P3t equals pi/2 to 2^-160); for |n| < 2^20 the
 *      products n P1, n P2, n P3 are exact, x - n P1 is exact (Sterbenz),
 *      and the two further subtractions are error-free (Knuth's TwoSum): good
 *      to about 2^-130, enough even next to a multiple of pi/2, where
 *      x - n pi/2 cancels.  Each lane decides by the same rule.
 *   2. sin and cos of y0 + y1 on [-pi/4, pi/4] by fdlibm's minimax
 *      polynomials and its evaluation with the tail (__kernel_sin with iy = 1
 *      and __kernel_cos, as in musl): error below 1 ulp.
 *   3. The quadrant n mod 4 swaps the two and sets their signs (exact).
 *
 * The polynomial coefficients and the split of pi/2 are those of fdlibm:
 *   Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
 *   Developed at SunSoft, a Sun Microsystems, Inc. business.
 *   Permission to use, copy, modify, and distribute this software is freely
 *   granted, provided that this notice is preserved.
 */
#ifndef NINPOS_POS_SINCOS_H
#define NINPOS_POS_SINCOS_H

#include <math.h>

#include "pos_acc.h"  /* POS_HAVE_AVX_DISPATCH, POS_TARGET_AVX, <immintrin.h> */

/* Largest |x| the polynomial path takes; beyond it (and for NaN and inf),
   libm's sin and cos. */
#define POS_SINCOS_MAX 0x1p20

/* 2/pi, and pi/2 = P1 + P2 + P3 + P3T (P1..P3 of 33 bits: n * Pk is exact
   for |n| < 2^20) = P1 + P1T to 2^-87. */
#define POS_SC_INV_PIO2 0x1.45f306dc9c883p-1
#define POS_SC_PIO2_1 0x1.921fb544p+0
#define POS_SC_PIO2_1T 0x1.0b4611a626331p-34   /* pi/2 - P1, rounded */
#define POS_SC_PIO2_2 0x1.0b4611a6p-34
#define POS_SC_PIO2_3 0x1.3198a2ep-69
#define POS_SC_PIO2_3T 0x1.b839a252049c1p-104
/* x + 1.5 * 2^52 - 1.5 * 2^52 rounds x to an integer (to nearest, even). */
#define POS_SC_ROUND 0x1.8p52

/* fdlibm's sin polynomial: sin(x) ~ x + S1 x^3 + ... + S6 x^13 on [-pi/4, pi/4]. */
#define POS_SC_S1 -0x1.5555555555549p-3
#define POS_SC_S2 0x1.111111110f8a6p-7
#define POS_SC_S3 -0x1.a01a019c161d5p-13
#define POS_SC_S4 0x1.71de357b1fe7dp-19
#define POS_SC_S5 -0x1.ae5e68a2b9cebp-26
#define POS_SC_S6 0x1.5d93a5acfd57cp-33
/* fdlibm's cos polynomial: cos(x) ~ 1 - x^2/2 + C1 x^4 + ... + C6 x^14. */
#define POS_SC_C1 0x1.555555555554cp-5
#define POS_SC_C2 -0x1.6c16c16c15177p-10
#define POS_SC_C3 0x1.a01a019cb1590p-16
#define POS_SC_C4 -0x1.27e4f809c52adp-22
#define POS_SC_C5 0x1.1ee9ebdb4b1c4p-29
#define POS_SC_C6 -0x1.8fae9be8838d4p-37

/* Step 1, short form (fdlibm's first round): y0 + y1 = x - n (P1 + P1T),
   off by at most |n| 2^-85 from x - n pi/2.  Taken when it returns 1,
   |y0| >= |n| 2^-20 (the error is then below 2^-65 |y0|, and y1 is exact:
   |x - n P1| > |n P1T|); that leaves out only arguments within |n| 2^-20 of
   a nonzero multiple of pi/2, where x - n pi/2 cancels.  x = -0.0 gives
   y0 = -0.0. */
static inline int pos_sincos_reduce_short(double x, double fn, double* y0, double* y1) {
    const double r = x - fn * POS_SC_PIO2_1;               /* exact */
    const double w = fn * POS_SC_PIO2_1T;
    *y0 = r - w;
    *y1 = (r - *y0) - w;
    return fabs(*y0) >= fabs(fn) * 0x1p-20;
}

/* Step 1, long form: y0 + y1 = x - n (P1 + P2 + P3 + P3T) to about 2^-130,
   with n P1, n P2, n P3 exact and two TwoSums. */
static inline void pos_sincos_reduce_long(double x, double fn, double* y0, double* y1) {
    const double r = x - fn * POS_SC_PIO2_1;               /* exact */
    const double w2 = fn * POS_SC_PIO2_2, w3 = fn * POS_SC_PIO2_3;   /* exact */
    const double s1 = r - w2;                              /* s1 + e1 = r - w2 */
    const double b1 = s1 - r;
    const double e1 = (r - (s1 - b1)) - (w2 + b1);
    const double s2 = s1 - w3;                             /* s2 + e2 = s1 - w3 */
    const double b2 = s2 - s1;
    const double e2 = (s1 - (s2 - b2)) - (w3 + b2);
    const double lo = (e1 + e2) - fn * POS_SC_PIO2_3T;
    *y0 = s2 + lo;
    *y1 = (s2 - *y0) + lo;
}

/* Steps 2 and 3: sin and cos of y0 + y1 on [-pi/4, pi/4], then of
   y0 + y1 + n pi/2 (the quadrant q = n mod 4 swaps them and sets signs). */
static inline void pos_sincos_finish(double y0, double y1, double fn, double* s, double* c) {
    const double z = y0 * y0, w = z * z;
    const double rs = POS_SC_S2 + z * (POS_SC_S3 + z * POS_SC_S4)
                      + z * w * (POS_SC_S5 + z * POS_SC_S6);
    const double v = z * y0;
    const double sn = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * POS_SC_S1);
    const double rc = z * (POS_SC_C1 + z * (POS_SC_C2 + z * POS_SC_C3))
                      + w * w * (POS_SC_C4 + z * (POS_SC_C5 + z * POS_SC_C6));
    const double hz = 0.5 * z, wc = 1.0 - hz;
    const double cs = wc + (((1.0 - wc) - hz) + (z * rc - y0 * y1));
    const int q = (int)(long)fn & 3;
    const int odd = q & 1, high = q >> 1;
    double so = odd ? cs : sn, co = odd ? sn : cs;
    if (high) so = -so;                     /* q = 2, 3 */
    if (odd != high) co = -co;              /* q = 1, 2 */
    *s = so;
    *c = co;
}

/* The polynomial path for |x| <= POS_SINCOS_MAX (no check).  The AVX lanes
   (pos_sincos4_avx) follow it operation for operation. */
static inline void pos_sincos_poly(double x, double* s, double* c) {
    /* n = x * 2/pi rounded to an integer */
    const double fn = (x * POS_SC_INV_PIO2 + POS_SC_ROUND) - POS_SC_ROUND;
    double y0, y1;
    if (!pos_sincos_reduce_short(x, fn, &y0, &y1)) pos_sincos_reduce_long(x, fn, &y0, &y1);
    pos_sincos_finish(y0, y1, fn, s, c);
}

/* sin(x) and cos(x): the polynomial path, or libm beyond POS_SINCOS_MAX. */
static inline void pos_sincos(double x, double* s, double* c) {
    if (fabs(x) <= POS_SINCOS_MAX) {
        pos_sincos_poly(x, s, c);
    } else {                    /* large, inf or NaN */
        *s = sin(x);
        *c = cos(x);
    }
}

/* s[i], c[i] = sin(x[i]), cos(x[i]) for i < n, one at a time (any CPU).
   s and c must not overlap x. */
static inline void pos_sincos_n(const double* x, double* s, double* c, long n) {
    long i;
    for (i = 0; i < n; i++) pos_sincos(x[i], s + i, c + i);
}

#if POS_HAVE_AVX_DISPATCH
#define POS_SC_K(v) _mm256_set1_pd(v)
#define POS_SC_ADD _mm256_add_pd
#define POS_SC_SUB _mm256_sub_pd
#define POS_SC_MUL _mm256_mul_pd

/* Four lanes of pos_sincos_reduce_long. */
static inline POS_TARGET_AVX void pos_sincos4_reduce_long(__m256d x, __m256d fn, __m256d* y0,
                                                          __m256d* y1) {
    const __m256d r = POS_SC_SUB(x, POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_1)));
    const __m256d w2 = POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_2));
    const __m256d w3 = POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_3));
    const __m256d s1 = POS_SC_SUB(r, w2);
    const __m256d b1 = POS_SC_SUB(s1, r);
    const __m256d e1 = POS_SC_SUB(POS_SC_SUB(r, POS_SC_SUB(s1, b1)), POS_SC_ADD(w2, b1));
    const __m256d s2 = POS_SC_SUB(s1, w3);
    const __m256d b2 = POS_SC_SUB(s2, s1);
    const __m256d e2 = POS_SC_SUB(POS_SC_SUB(s1, POS_SC_SUB(s2, b2)), POS_SC_ADD(w3, b2));
    const __m256d lo = POS_SC_SUB(POS_SC_ADD(e1, e2), POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_3T)));
    *y0 = POS_SC_ADD(s2, lo);
    *y1 = POS_SC_ADD(POS_SC_SUB(s2, *y0), lo);
}

/* Four lanes of pos_sincos_poly (no range check): each lane takes the short
   or the long reduction by the scalar rule. */
static inline POS_TARGET_AVX void pos_sincos4_avx(__m256d x, __m256d* s, __m256d* c) {
    const __m256d sign = _mm256_set1_pd(-0.0);
    const __m256d fn = POS_SC_SUB(POS_SC_ADD(POS_SC_MUL(x, POS_SC_K(POS_SC_INV_PIO2)),
                                             POS_SC_K(POS_SC_ROUND)), POS_SC_K(POS_SC_ROUND));
    /* short reduction, and the lanes where it holds */
    const __m256d r = POS_SC_SUB(x, POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_1)));
    const __m256d wr = POS_SC_MUL(fn, POS_SC_K(POS_SC_PIO2_1T));
    __m256d y0 = POS_SC_SUB(r, wr);
    __m256d y1 = POS_SC_SUB(POS_SC_SUB(r, y0), wr);
    const __m256d ok = _mm256_cmp_pd(_mm256_andnot_pd(sign, y0),
                                     POS_SC_MUL(_mm256_andnot_pd(sign, fn), POS_SC_K(0x1p-20)),
                                     _CMP_GE_OQ);
    if (_mm256_movemask_pd(ok) != 0xF) {
        __m256d l0, l1;
        pos_sincos4_reduce_long(x, fn, &l0, &l1);
        y0 = _mm256_blendv_pd(l0, y0, ok);
        y1 = _mm256_blendv_pd(l1, y1, ok);
    }
    {
        const __m256d z = POS_SC_MUL(y0, y0), w = POS_SC_MUL(z, z);
        const __m256d rs = POS_SC_ADD(
            POS_SC_ADD(POS_SC_K(POS_SC_S2),
                       POS_SC_MUL(z, POS_SC_ADD(POS_SC_K(POS_SC_S3),
                                                POS_SC_MUL(z, POS_SC_K(POS_SC_S4))))),
            POS_SC_MUL(POS_SC_MUL(z, w), POS_SC_ADD(POS_SC_K(POS_SC_S5),
                                                    POS_SC_MUL(z, POS_SC_K(POS_SC_S6)))));
        const __m256d v = POS_SC_MUL(z, y0);
        const __m256d sn = POS_SC_SUB(y0, POS_SC_SUB(
            POS_SC_SUB(POS_SC_MUL(z, POS_SC_SUB(POS_SC_MUL(POS_SC_K(0.5), y1),
                                                POS_SC_MUL(v, rs))),
                       y1),
            POS_SC_MUL(v, POS_SC_K(POS_SC_S1))));
        const __m256d rc = POS_SC_ADD(
            POS_SC_MUL(z, POS_SC_ADD(POS_SC_K(POS_SC_C1),
                                     POS_SC_MUL(z, POS_SC_ADD(POS_SC_K(POS_SC_C2),
                                                              POS_SC_MUL(z, POS_SC_K(POS_SC_C3)))))),
            POS_SC_MUL(POS_SC_MUL(w, w),
                       POS_SC_ADD(POS_SC_K(POS_SC_C4),
                                  POS_SC_MUL(z, POS_SC_ADD(POS_SC_K(POS_SC_C5),
                                                           POS_SC_MUL(z, POS_SC_K(POS_SC_C6)))))));
        const __m256d hz = POS_SC_MUL(POS_SC_K(0.5), z);
        const __m256d wc = POS_SC_SUB(POS_SC_K(1.0), hz);
        const __m256d cs = POS_SC_ADD(wc, POS_SC_ADD(POS_SC_SUB(POS_SC_SUB(POS_SC_K(1.0), wc), hz),
                                                     POS_SC_SUB(POS_SC_MUL(z, rc),
                                                                POS_SC_MUL(y0, y1))));
        /* the quadrant, in doubles (AVX has no 256-bit integers): odd = n is
           odd, high = floor(n / 2) is odd (q = 2, 3); all exact */
        const __m256d h = _mm256_floor_pd(POS_SC_MUL(fn, POS_SC_K(0.5)));
        const __m256d odd = _mm256_cmp_pd(fn, POS_SC_ADD(h, h), _CMP_NEQ_OQ);
        const __m256d hh = _mm256_floor_pd(POS_SC_MUL(h, POS_SC_K(0.5)));
        const __m256d high = _mm256_cmp_pd(h, POS_SC_ADD(hh, hh), _CMP_NEQ_OQ);
        const __m256d so = _mm256_xor_pd(_mm256_blendv_pd(sn, cs, odd), _mm256_and_pd(high, sign));
        const __m256d co = _mm256_xor_pd(_mm256_blendv_pd(cs, sn, odd),
                                         _mm256_and_pd(_mm256_xor_pd(odd, high), sign));
        *s = so;
        *c = co;
    }
}
#undef POS_SC_K
#undef POS_SC_ADD
#undef POS_SC_SUB
#undef POS_SC_MUL

/* pos_sincos_n on AVX: four at a time, lanes outside the polynomial range
   (and the tail) through pos_sincos.  Call only after pos_cpu_simd() said
   AVX. */
static inline POS_TARGET_AVX void pos_sincos_n_avx(const double* x, double* s, double* c,
                                                   long n) {
    const __m256d lim = _mm256_set1_pd(POS_SINCOS_MAX);
    const __m256d absmask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
    long i = 0;
    int k;
    for (; i + 4 <= n; i += 4) {
        const __m256d v = _mm256_loadu_pd(x + i);
        __m256d vs, vc;
        /* a lane that is not <= the bound (large, inf, NaN): libm */
        const int bad = _mm256_movemask_pd(
            _mm256_cmp_pd(_mm256_and_pd(v, absmask), lim, _CMP_NLE_UQ));
        pos_sincos4_avx(v, &vs, &vc);
        _mm256_storeu_pd(s + i, vs);
        _mm256_storeu_pd(c + i, vc);
        if (bad) {
            for (k = 0; k < 4; k++)
                if (bad & (1 << k)) pos_sincos(x[i + k], s + i + k, c + i + k);
        }
    }
    for (; i < n; i++) pos_sincos(x[i], s + i, c + i);
}
#endif

/* pos_sincos_n on the SIMD level `simd` (0 portable, 1 AVX: pos_cpu_simd()
   or lower); the same bits on both. */
static inline void pos_sincos_n_simd(const double* x, double* s, double* c, long n, int simd) {
#if POS_HAVE_AVX_DISPATCH
    if (simd >= 1) {
        pos_sincos_n_avx(x, s, c, n);
        return;
    }
#else
    (void)simd;
#endif
    pos_sincos_n(x, s, c, n);
}

#endif /* NINPOS_POS_SINCOS_H */
