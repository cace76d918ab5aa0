/* Rotation kernels of ninpos.transforms, for C callers and the Cython boundary.
 *
 * Transforms are row-major double[16] homogeneous matrices (m[4*i + j] is row
 * i, column j) that map child coordinates into the parent frame:
 *
 *     [ R00 R01 R02 | t0 ]      p_parent = R @ p_child + t
 *     [ R10 R11 R12 | t1 ]
 *     [ R20 R21 R22 | t2 ]
 *     [  0   0   0  |  1 ]
 *
 * Quaternions are scalar-last (x, y, z, w).  Rotation vectors are axis times
 * angle (radians).  Conventions and arithmetic follow SciPy's Rotation (its
 * compiled backend, 1.15 to 1.17): the same branches (small-angle Taylor
 * series, Shepperd's choice of the largest component) and the same order of
 * floating-point operations, so results agree with SciPy to a few ulps; the
 * builders take their sines and cosines from pos_sincos.h (within 1 ulp of
 * libm's, the same bits on every SIMD path: docs/design.md, "Sine and
 * cosine").  The stacks of Euler angles and rotation vectors have AVX
 * versions (pos_*_to_tf_n_avx, four transforms in lanes) that give the
 * bits of the portable loops.
 *
 * Every function is static inline, pure arithmetic on caller-owned memory,
 * safe without the GIL and from any thread.  Those that can fail return a
 * pos_status code (POS_OK = 0) and write nothing on failure, unless stated.
 * Builders (pos_*_to_tf, pos_about_axis, pos_translation) write all 16
 * entries: a zero translation and the last row 0 0 0 1.
 */
#ifndef NINPOS_POS_ROTATIONS_H
#define NINPOS_POS_ROTATIONS_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "pos_sincos.h"
#include "pos_status.h"

/* Rotation check of the readers and builders: |R^T R - I| <= POS_ORTHO_TOL
   entry-wise and det R > 0 (pos_rotation_error): the one rule, which the
   nodes' rigid check (tf_check) calls too, so that every reader takes
   whatever a Rigid3 node accepts. */
#define POS_ROT_TOL POS_ORTHO_TOL
/* Last-row check of the readers: |row - (0 0 0 1)| <= 1e-6 entry-wise. */
#define POS_LAST_ROW_TOL 1e-6
/* as_euler: gimbal lock when the middle angle is within this of 0 or pi
   (SciPy's threshold). */
#define POS_GIMBAL_EPS 1e-7

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ------------------------------------------------------------------------- */
/* Streaming stores                                                          */
/* ------------------------------------------------------------------------- */

/* Stacks of more than POS_STREAM_MIN transforms (4 MB) are larger than the
   caches: their 4x4s are written with non-temporal stores (SSE2 on x86-64),
   which skip reading each output line into the cache first.  Same values,
   written in a different way; pos_stream_end() must follow the last one. */
#define POS_STREAM_MIN 32768

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#include <stdint.h>
#define POS_HAVE_STREAM 1
static inline void pos_store16(double* dst, const double* src, int stream) {
    int k;
    if (stream && ((uintptr_t)dst & 15) == 0) {
        for (k = 0; k < 16; k += 2) _mm_stream_pd(dst + k, _mm_loadu_pd(src + k));
    } else {
        memcpy(dst, src, 16 * sizeof(double));
    }
}
static inline void pos_stream_end(void) { _mm_sfence(); }
#else
#define POS_HAVE_STREAM 0
static inline void pos_store16(double* dst, const double* src, int stream) {
    (void)stream;
    memcpy(dst, src, 16 * sizeof(double));
}
static inline void pos_stream_end(void) {}
#endif

/* ------------------------------------------------------------------------- */
/* Builders                                                                  */
/* ------------------------------------------------------------------------- */

static inline void pos_identity(double* out16) {
    int i;
    for (i = 0; i < 16; i++) out16[i] = 0.0;
    out16[0] = 1.0;
    out16[5] = 1.0;
    out16[10] = 1.0;
    out16[15] = 1.0;
}

/* out16 = [I | t3]. */
static inline void pos_translation(double* out16, const double* t3) {
    pos_identity(out16);
    out16[3] = t3[0];
    out16[7] = t3[1];
    out16[11] = t3[2];
}

/* Rotation by the angle whose sine and cosine are s and c (right-handed)
   about the unit axis, as a 4x4 with zero translation (Rodrigues' formula:
   c I + s [k]x + (1 - c) k k^T). */
static inline void pos_about_axis_sc(double* out16, const double* unit_axis3, double s,
                                     double c) {
    const double x = unit_axis3[0], y = unit_axis3[1], z = unit_axis3[2];
    const double v = 1.0 - c;
    const double xv = x * v, yv = y * v, zv = z * v;
    out16[0] = c + x * xv;
    out16[1] = y * xv - z * s;
    out16[2] = z * xv + y * s;
    out16[3] = 0.0;
    out16[4] = x * yv + z * s;
    out16[5] = c + y * yv;
    out16[6] = z * yv - x * s;
    out16[7] = 0.0;
    out16[8] = x * zv - y * s;
    out16[9] = y * zv + x * s;
    out16[10] = c + z * zv;
    out16[11] = 0.0;
    out16[12] = 0.0;
    out16[13] = 0.0;
    out16[14] = 0.0;
    out16[15] = 1.0;
}

/* Rotation by `angle` (radians, right-handed) about the unit axis, as a 4x4
   with zero translation.  The axis must have unit norm; pos_unit_axis
   normalises one. */
static inline void pos_about_axis(double* out16, const double* unit_axis3, double angle) {
    double s, c;
    pos_sincos(angle, &s, &c);
    pos_about_axis_sc(out16, unit_axis3, s, c);
}

/* out3 = a3 / |a3|: POS_ERR_NONFINITE for NaN/inf, POS_ERR_ZERO_NORM for a
   zero (or underflowing) vector. */
static inline int pos_unit_axis(double* out3, const double* a3) {
    const double n = sqrt(a3[0] * a3[0] + a3[1] * a3[1] + a3[2] * a3[2]);
    if (!isfinite(n)) return POS_ERR_NONFINITE;
    if (n == 0.0) return POS_ERR_ZERO_NORM;
    out3[0] = a3[0] / n;
    out3[1] = a3[1] / n;
    out3[2] = a3[2] / n;
    return POS_OK;
}

/* Rotation of the unit quaternion q (x, y, z, w) into out16 (SciPy's
   as_matrix). */
static inline void pos_quat_to_tf(double* out16, const double* q) {
    const double x = q[0], y = q[1], z = q[2], w = q[3];
    const double x2 = x * x, y2 = y * y, z2 = z * z, w2 = w * w;
    const double xy = x * y, zw = z * w, xz = x * z, yw = y * w, yz = y * z, xw = x * w;
    out16[0] = x2 - y2 - z2 + w2;
    out16[1] = 2 * (xy - zw);
    out16[2] = 2 * (xz + yw);
    out16[3] = 0.0;
    out16[4] = 2 * (xy + zw);
    out16[5] = -x2 + y2 - z2 + w2;
    out16[6] = 2 * (yz - xw);
    out16[7] = 0.0;
    out16[8] = 2 * (xz - yw);
    out16[9] = 2 * (yz + xw);
    out16[10] = -x2 - y2 + z2 + w2;
    out16[11] = 0.0;
    out16[12] = 0.0;
    out16[13] = 0.0;
    out16[14] = 0.0;
    out16[15] = 1.0;
}

/* Unit quaternion (x, y, z, w) of q, read scalar-first (w, x, y, z) if
   `scalar_first`.  POS_ERR_NONFINITE or POS_ERR_ZERO_NORM on bad input. */
static inline int pos_quat_normalize(double* out4, const double* q, int scalar_first) {
    double x, y, z, w, n;
    if (scalar_first) {
        w = q[0]; x = q[1]; y = q[2]; z = q[3];
    } else {
        x = q[0]; y = q[1]; z = q[2]; w = q[3];
    }
    n = sqrt(x * x + y * y + z * z + w * w);
    if (!isfinite(n)) return POS_ERR_NONFINITE;
    if (n == 0.0) return POS_ERR_ZERO_NORM;
    out4[0] = x / n;
    out4[1] = y / n;
    out4[2] = z / n;
    out4[3] = w / n;
    return POS_OK;
}

/* out16 = rotation of the quaternion q (normalised first, as SciPy does). */
static inline int pos_quat_any_to_tf(double* out16, const double* q, int scalar_first) {
    double u[4];
    int rc = pos_quat_normalize(u, q, scalar_first);
    if (rc != POS_OK) return rc;
    pos_quat_to_tf(out16, u);
    return POS_OK;
}

/* The angle of the rotation vector v, |v|; pos_rotvec_to_quat_sc takes the
   sine and cosine of half of it. */
static inline double pos_rotvec_angle(const double* v) {
    return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/* Quaternion of the rotation vector v of angle `angle` (pos_rotvec_angle),
   given s, c = sin(angle / 2), cos(angle / 2) (SciPy's from_rotvec, with its
   Taylor series of sin(angle / 2) / angle below 1e-3 rad). */
static inline void pos_rotvec_to_quat_sc(double* q, const double* v, double angle, double s,
                                         double c) {
    double scale;
    if (angle <= 1e-3) {
        const double a2 = angle * angle;
        scale = 0.5 - a2 / 48 + a2 * a2 / 3840;
    } else {
        scale = s / angle;
    }
    q[0] = v[0] * scale;
    q[1] = v[1] * scale;
    q[2] = v[2] * scale;
    q[3] = c;
}

/* Quaternion of the rotation vector v. */
static inline void pos_rotvec_to_quat(double* q, const double* v) {
    const double angle = pos_rotvec_angle(v);
    double s, c;
    pos_sincos(angle / 2, &s, &c);
    pos_rotvec_to_quat_sc(q, v, angle, s, c);
}

static inline void pos_rotvec_to_tf(double* out16, const double* v) {
    double q[4];
    pos_rotvec_to_quat(q, v);
    pos_quat_to_tf(out16, q);
}

/* out = p * q (Hamilton product, scalar-last; the rotation q then p). */
static inline void pos_quat_mul(double* out, const double* p, const double* q) {
    const double c0 = p[1] * q[2] - p[2] * q[1];
    const double c1 = p[2] * q[0] - p[0] * q[2];
    const double c2 = p[0] * q[1] - p[1] * q[0];
    const double r0 = p[3] * q[0] + q[3] * p[0] + c0;
    const double r1 = p[3] * q[1] + q[3] * p[1] + c1;
    const double r2 = p[3] * q[2] + q[3] * p[2] + c2;
    const double r3 = p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2];
    out[0] = r0;
    out[1] = r1;
    out[2] = r2;
    out[3] = r3;
}

/* The half angles of the Euler angles angles[0..n-1] (each times `scale`,
   e.g. pi/180 for degrees) into half[0..n-1]: pos_euler_to_quat_sc takes
   their sines and cosines. */
static inline void pos_euler_halves(double* half, const double* angles, int n, double scale) {
    int i;
    for (i = 0; i < n; i++) half[i] = angles[i] * scale / 2.0;
}

/* Quaternion of the Euler rotations about axes[0..n-1] (0, 1, 2 for x, y,
   z), intrinsic (moving axes) or extrinsic (fixed axes), given the sines and
   cosines s[i], c[i] of their half angles (pos_euler_halves); 1 <= n <= 3,
   consecutive axes different (checked by the caller). */
static inline void pos_euler_to_quat_sc(double* q, const double* s, const double* c,
                                        const int* axes, int n, int intrinsic) {
    double e[4];
    int i;
    q[0] = 0.0;
    q[1] = 0.0;
    q[2] = 0.0;
    q[3] = 1.0;
    for (i = 0; i < n; i++) {
        e[0] = 0.0;
        e[1] = 0.0;
        e[2] = 0.0;
        e[3] = c[i];
        e[axes[i]] = s[i];
        if (i == 0) {
            q[0] = e[0]; q[1] = e[1]; q[2] = e[2]; q[3] = e[3];
        } else if (intrinsic) {
            pos_quat_mul(q, q, e);
        } else {
            pos_quat_mul(q, e, q);
        }
    }
}

/* Quaternion of the Euler angles angles[0..n-1] (each times `scale`) about
   axes[0..n-1], intrinsic or extrinsic. */
static inline void pos_euler_to_quat(double* q, const double* angles, const int* axes, int n,
                                     int intrinsic, double scale) {
    double half[3], s[3], c[3];
    pos_euler_halves(half, angles, n, scale);
    pos_sincos_n(half, s, c, n);
    pos_euler_to_quat_sc(q, s, c, axes, n, intrinsic);
}

static inline void pos_euler_to_tf(double* out16, const double* angles, const int* axes, int n,
                                   int intrinsic, double scale) {
    double q[4];
    pos_euler_to_quat(q, angles, axes, n, intrinsic, scale);
    pos_quat_to_tf(out16, q);
}

/* ------------------------------------------------------------------------- */
/* Stacks of Euler angles and rotation vectors, four at a time on AVX        */
/* ------------------------------------------------------------------------- */

/* One transform of a stack, m (its rotation built), finished: the
   translation t3 (NULL: zero) put in, then stored at o with pos_store16. */
static inline void pos_item_store(double* o, double* m, const double* t3, int stream) {
    if (t3 != NULL) {
        m[3] = t3[0];
        m[7] = t3[1];
        m[11] = t3[2];
    }
    pos_store16(o, m, stream);
}

/* One transform of a stack: pos_euler_to_tf, then the translation t3 (NULL:
   zero), stored with pos_store16. */
static inline void pos_euler_item(double* o, const double* angles, const double* t3,
                                  const int* axes, int n, int intrinsic, double scale,
                                  int stream) {
    double m[16];
    pos_euler_to_tf(m, angles, axes, n, intrinsic, scale);
    pos_item_store(o, m, t3, stream);
}

#if POS_HAVE_AVX_DISPATCH
/* q = p * e of four quaternions in lanes (x, y, z, w vectors): pos_quat_mul,
   operation for operation. */
static inline POS_TARGET_AVX void pos_quat4_mul(__m256d* r, const __m256d* p, const __m256d* q) {
    const __m256d c0 = _mm256_sub_pd(_mm256_mul_pd(p[1], q[2]), _mm256_mul_pd(p[2], q[1]));
    const __m256d c1 = _mm256_sub_pd(_mm256_mul_pd(p[2], q[0]), _mm256_mul_pd(p[0], q[2]));
    const __m256d c2 = _mm256_sub_pd(_mm256_mul_pd(p[0], q[1]), _mm256_mul_pd(p[1], q[0]));
    const __m256d r0 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(p[3], q[0]),
                                                   _mm256_mul_pd(q[3], p[0])), c0);
    const __m256d r1 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(p[3], q[1]),
                                                   _mm256_mul_pd(q[3], p[1])), c1);
    const __m256d r2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(p[3], q[2]),
                                                   _mm256_mul_pd(q[3], p[2])), c2);
    const __m256d r3 = _mm256_sub_pd(_mm256_sub_pd(_mm256_sub_pd(
        _mm256_mul_pd(p[3], q[3]), _mm256_mul_pd(p[0], q[0])), _mm256_mul_pd(p[1], q[1])),
        _mm256_mul_pd(p[2], q[2]));
    r[0] = r0;
    r[1] = r1;
    r[2] = r2;
    r[3] = r3;
}

/* Four transforms whose top 3x4 entries are in lanes (m[e], lane k: entry e
   of transform k), stored at o, o + 16, o + 32, o + 48 with the last row
   0 0 0 1 (streamed when `stream` and o is 32-byte aligned). */
static inline POS_TARGET_AVX void pos_tf4_store(double* o, const __m256d* m, int stream) {
    const __m256d last = _mm256_set_pd(1.0, 0.0, 0.0, 0.0);
    __m256d t0, t1, t2, t3;
    int r, k;
    stream = stream && ((uintptr_t)o & 31) == 0;
    for (r = 0; r < 3; r++) {
        /* transpose: row r of transform k is lane k of m[4r .. 4r + 3] */
        __m256d row[4];
        t0 = _mm256_unpacklo_pd(m[4 * r], m[4 * r + 1]);
        t1 = _mm256_unpackhi_pd(m[4 * r], m[4 * r + 1]);
        t2 = _mm256_unpacklo_pd(m[4 * r + 2], m[4 * r + 3]);
        t3 = _mm256_unpackhi_pd(m[4 * r + 2], m[4 * r + 3]);
        row[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
        row[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
        row[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
        row[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
        for (k = 0; k < 4; k++) {
            if (stream) _mm256_stream_pd(o + 16 * k + 4 * r, row[k]);
            else _mm256_storeu_pd(o + 16 * k + 4 * r, row[k]);
        }
    }
    for (k = 0; k < 4; k++) {
        if (stream) _mm256_stream_pd(o + 16 * k + 12, last);
        else _mm256_storeu_pd(o + 16 * k + 12, last);
    }
}

/* The 4x4s of four quaternions in lanes (pos_quat_to_tf, operation for
   operation) with translations tx, ty, tz in lanes, stored at o, o + 16,
   o + 32, o + 48 (streamed when `stream` and o is 32-byte aligned). */
static inline POS_TARGET_AVX void pos_quat4_to_tf_store(double* o, const __m256d* q,
                                                        __m256d tx, __m256d ty, __m256d tz,
                                                        int stream) {
    const __m256d x = q[0], y = q[1], z = q[2], w = q[3];
    const __m256d two = _mm256_set1_pd(2.0), sign = _mm256_set1_pd(-0.0);
    const __m256d x2 = _mm256_mul_pd(x, x), y2 = _mm256_mul_pd(y, y);
    const __m256d z2 = _mm256_mul_pd(z, z), w2 = _mm256_mul_pd(w, w);
    const __m256d xy = _mm256_mul_pd(x, y), zw = _mm256_mul_pd(z, w);
    const __m256d xz = _mm256_mul_pd(x, z), yw = _mm256_mul_pd(y, w);
    const __m256d yz = _mm256_mul_pd(y, z), xw = _mm256_mul_pd(x, w);
    const __m256d nx2 = _mm256_xor_pd(x2, sign);
    __m256d m[12];
    m[0] = _mm256_add_pd(_mm256_sub_pd(_mm256_sub_pd(x2, y2), z2), w2);
    m[1] = _mm256_mul_pd(two, _mm256_sub_pd(xy, zw));
    m[2] = _mm256_mul_pd(two, _mm256_add_pd(xz, yw));
    m[3] = tx;
    m[4] = _mm256_mul_pd(two, _mm256_add_pd(xy, zw));
    m[5] = _mm256_add_pd(_mm256_sub_pd(_mm256_add_pd(nx2, y2), z2), w2);
    m[6] = _mm256_mul_pd(two, _mm256_sub_pd(yz, xw));
    m[7] = ty;
    m[8] = _mm256_mul_pd(two, _mm256_sub_pd(xz, yw));
    m[9] = _mm256_mul_pd(two, _mm256_add_pd(yz, xw));
    m[10] = _mm256_add_pd(_mm256_add_pd(_mm256_sub_pd(nx2, y2), z2), w2);
    m[11] = tz;
    pos_tf4_store(o, m, stream);
}

/* Lane k: p[k * step + j] (a column of four items of a stack). */
static inline POS_TARGET_AVX __m256d pos_gather4(const double* p, ptrdiff_t step, int j) {
    return _mm256_set_pd(p[3 * step + j], p[2 * step + j], p[step + j], p[j]);
}

/* count transforms of Euler angles (pos_euler_item for each: angles + i *
   astep, translation t + i * tstep or zero when t is NULL) at o, four at a
   time in AVX lanes, bit for bit what pos_euler_item writes.  A group of
   four with a half angle beyond POS_SINCOS_MAX goes through pos_euler_item.
   pos_stream_end() must follow when `stream`.  Call only after
   pos_cpu_simd() said AVX. */
/* The loop of pos_euler_to_tf_n_avx for n angles a transform; inlined with
   n a constant (1, 2 or 3), so that the lanes stay in registers. */
static inline __attribute__((always_inline)) POS_TARGET_AVX void pos_euler_loop_avx(
        double* o, const double* angles, ptrdiff_t astep, const double* t, ptrdiff_t tstep,
        long count, const int* axes, const int n, int intrinsic, double scale, int stream) {
    const __m256d lim = _mm256_set1_pd(POS_SINCOS_MAX), sign = _mm256_set1_pd(-0.0);
    const __m256d vscale = _mm256_set1_pd(scale), zero = _mm256_setzero_pd();
    const __m256d ones = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    __m256d pick[3][3];          /* pick[j][c]: all ones where axes[j] == c */
    long i = 0, k;
    int j, c;
    for (j = 0; j < n; j++)
        for (c = 0; c < 3; c++) pick[j][c] = c == axes[j] ? ones : zero;
    for (; i + 4 <= count; i += 4) {
        const double* a = angles + i * astep;
        __m256d half[3], sn[3], cs[3], q[4], e[4];
        __m256d tx = zero, ty = zero, tz = zero;
        int bad = 0;
        for (j = 0; j < n; j++) {
            /* x / 2.0, as the scalar code: times 0.5 is the same exact halving */
            half[j] = _mm256_mul_pd(_mm256_mul_pd(pos_gather4(a, astep, j), vscale),
                                    _mm256_set1_pd(0.5));
            bad |= _mm256_movemask_pd(_mm256_cmp_pd(_mm256_andnot_pd(sign, half[j]), lim,
                                                    _CMP_NLE_UQ));
        }
        if (bad) {
            for (k = i; k < i + 4; k++)
                pos_euler_item(o + 16 * k, angles + k * astep, t == NULL ? NULL : t + k * tstep,
                               axes, n, intrinsic, scale, stream);
            continue;
        }
        for (j = 0; j < n; j++) pos_sincos4_avx(half[j], sn + j, cs + j);
        /* pos_euler_to_quat_sc in lanes (e: sin on its axis, +0.0 elsewhere) */
        q[0] = q[1] = q[2] = zero;
        q[3] = _mm256_set1_pd(1.0);
        for (j = 0; j < n; j++) {
            for (c = 0; c < 3; c++) e[c] = _mm256_and_pd(pick[j][c], sn[j]);
            e[3] = cs[j];
            if (j == 0) {
                for (c = 0; c < 4; c++) q[c] = e[c];
            } else if (intrinsic) {
                pos_quat4_mul(q, q, e);
            } else {
                pos_quat4_mul(q, e, q);
            }
        }
        if (t != NULL) {
            const double* tt = t + i * tstep;
            tx = pos_gather4(tt, tstep, 0);
            ty = pos_gather4(tt, tstep, 1);
            tz = pos_gather4(tt, tstep, 2);
        }
        pos_quat4_to_tf_store(o + 16 * i, q, tx, ty, tz, stream);
    }
    for (; i < count; i++)
        pos_euler_item(o + 16 * i, angles + i * astep, t == NULL ? NULL : t + i * tstep, axes,
                       n, intrinsic, scale, stream);
}

static inline POS_TARGET_AVX void pos_euler_to_tf_n_avx(double* o, const double* angles,
                                                        ptrdiff_t astep, const double* t,
                                                        ptrdiff_t tstep, long count,
                                                        const int* axes, int n, int intrinsic,
                                                        double scale, int stream) {
    if (n == 3)
        pos_euler_loop_avx(o, angles, astep, t, tstep, count, axes, 3, intrinsic, scale, stream);
    else if (n == 2)
        pos_euler_loop_avx(o, angles, astep, t, tstep, count, axes, 2, intrinsic, scale, stream);
    else
        pos_euler_loop_avx(o, angles, astep, t, tstep, count, axes, 1, intrinsic, scale, stream);
}
#endif

/* pos_euler_to_tf_n_avx on the SIMD level `simd` (0 portable, 1 AVX:
   pos_cpu_simd() or lower): the same bits on both.  The portable loop takes
   blocks of POS_EULER_BLOCK transforms, whose sines and cosines it computes
   together. */
#define POS_EULER_BLOCK 64
static inline void pos_euler_to_tf_n(double* o, const double* angles, ptrdiff_t astep,
                                     const double* t, ptrdiff_t tstep, long count,
                                     const int* axes, int n, int intrinsic, double scale,
                                     int stream, int simd) {
    double half[3 * POS_EULER_BLOCK], sn[3 * POS_EULER_BLOCK], cs[3 * POS_EULER_BLOCK];
    double q[4], m[16];
    long i = 0, j, nb;
#if POS_HAVE_AVX_DISPATCH
    if (simd >= 1) {
        pos_euler_to_tf_n_avx(o, angles, astep, t, tstep, count, axes, n, intrinsic, scale,
                              stream);
        return;
    }
#else
    (void)simd;
#endif
    for (; i < count; i += nb) {
        nb = count - i < POS_EULER_BLOCK ? count - i : POS_EULER_BLOCK;
        for (j = 0; j < nb; j++) pos_euler_halves(half + 3 * j, angles + (i + j) * astep, n, scale);
        for (j = 0; j < nb; j++) pos_sincos_n(half + 3 * j, sn + 3 * j, cs + 3 * j, n);
        for (j = 0; j < nb; j++) {
            pos_euler_to_quat_sc(q, sn + 3 * j, cs + 3 * j, axes, n, intrinsic);
            pos_quat_to_tf(m, q);
            if (t != NULL) {
                m[3] = t[(i + j) * tstep];
                m[7] = t[(i + j) * tstep + 1];
                m[11] = t[(i + j) * tstep + 2];
            }
            pos_store16(o + 16 * (i + j), m, stream);
        }
    }
}

/* One transform of a stack of rotation vectors: pos_rotvec_to_tf, then the
   translation t3 (NULL: zero), stored with pos_store16. */
static inline void pos_rotvec_item(double* o, const double* v, const double* t3, int stream) {
    double m[16];
    pos_rotvec_to_tf(m, v);
    pos_item_store(o, m, t3, stream);
}

#if POS_HAVE_AVX_DISPATCH
/* count transforms of rotation vectors (pos_rotvec_item for each: v + i *
   vstep, translation t + i * tstep or zero when t is NULL) at o, four at a
   time in AVX lanes, bit for bit what pos_rotvec_item writes (a group of four
   with a half angle beyond POS_SINCOS_MAX goes through pos_rotvec_item).
   pos_stream_end() must follow when `stream`.  Call only after
   pos_cpu_simd() said AVX. */
static inline POS_TARGET_AVX void pos_rotvec_to_tf_n_avx(double* o, const double* v,
                                                         ptrdiff_t vstep, const double* t,
                                                         ptrdiff_t tstep, long count,
                                                         int stream) {
    const __m256d lim = _mm256_set1_pd(POS_SINCOS_MAX), zero = _mm256_setzero_pd();
    long i = 0, k;
    for (; i + 4 <= count; i += 4) {
        const double* p = v + i * vstep;
        const __m256d x = pos_gather4(p, vstep, 0), y = pos_gather4(p, vstep, 1);
        const __m256d z = pos_gather4(p, vstep, 2);
        /* pos_rotvec_angle, pos_rotvec_to_quat_sc in lanes */
        const __m256d angle = _mm256_sqrt_pd(_mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)), _mm256_mul_pd(z, z)));
        const __m256d half = _mm256_mul_pd(angle, _mm256_set1_pd(0.5));   /* angle / 2 */
        const __m256d small = _mm256_cmp_pd(angle, _mm256_set1_pd(1e-3), _CMP_LE_OQ);
        __m256d sn, cs, scale, q[4];
        __m256d tx = zero, ty = zero, tz = zero;
        if (_mm256_movemask_pd(_mm256_cmp_pd(half, lim, _CMP_NLE_UQ))) {
            for (k = i; k < i + 4; k++)
                pos_rotvec_item(o + 16 * k, v + k * vstep, t == NULL ? NULL : t + k * tstep,
                                stream);
            continue;
        }
        pos_sincos4_avx(half, &sn, &cs);
        scale = _mm256_div_pd(sn, angle);
        if (_mm256_movemask_pd(small)) {    /* the Taylor series below 1e-3 rad */
            const __m256d a2 = _mm256_mul_pd(angle, angle);
            const __m256d taylor = _mm256_add_pd(
                _mm256_sub_pd(_mm256_set1_pd(0.5), _mm256_div_pd(a2, _mm256_set1_pd(48.0))),
                _mm256_div_pd(_mm256_mul_pd(a2, a2), _mm256_set1_pd(3840.0)));
            scale = _mm256_blendv_pd(scale, taylor, small);
        }
        q[0] = _mm256_mul_pd(x, scale);
        q[1] = _mm256_mul_pd(y, scale);
        q[2] = _mm256_mul_pd(z, scale);
        q[3] = cs;
        if (t != NULL) {
            const double* tt = t + i * tstep;
            tx = pos_gather4(tt, tstep, 0);
            ty = pos_gather4(tt, tstep, 1);
            tz = pos_gather4(tt, tstep, 2);
        }
        pos_quat4_to_tf_store(o + 16 * i, q, tx, ty, tz, stream);
    }
    for (; i < count; i++)
        pos_rotvec_item(o + 16 * i, v + i * vstep, t == NULL ? NULL : t + i * tstep, stream);
}
#endif

/* pos_rotvec_to_tf_n_avx on the SIMD level `simd`: the same bits on both.
   The portable loop takes blocks of POS_EULER_BLOCK transforms, whose sines
   and cosines it computes together. */
static inline void pos_rotvec_to_tf_n(double* o, const double* v, ptrdiff_t vstep,
                                      const double* t, ptrdiff_t tstep, long count,
                                      int stream, int simd) {
    double ang[POS_EULER_BLOCK], half[POS_EULER_BLOCK];
    double sn[POS_EULER_BLOCK], cs[POS_EULER_BLOCK];
    double q[4], m[16];
    long i = 0, j, nb;
#if POS_HAVE_AVX_DISPATCH
    if (simd >= 1) {
        pos_rotvec_to_tf_n_avx(o, v, vstep, t, tstep, count, stream);
        return;
    }
#else
    (void)simd;
#endif
    for (; i < count; i += nb) {
        nb = count - i < POS_EULER_BLOCK ? count - i : POS_EULER_BLOCK;
        for (j = 0; j < nb; j++) {
            ang[j] = pos_rotvec_angle(v + (i + j) * vstep);
            half[j] = ang[j] / 2;
        }
        pos_sincos_n(half, sn, cs, nb);
        for (j = 0; j < nb; j++) {
            pos_rotvec_to_quat_sc(q, v + (i + j) * vstep, ang[j], sn[j], cs[j]);
            pos_quat_to_tf(m, q);
            if (t != NULL) {
                m[3] = t[(i + j) * tstep];
                m[7] = t[(i + j) * tstep + 1];
                m[11] = t[(i + j) * tstep + 2];
            }
            pos_store16(o + 16 * (i + j), m, stream);
        }
    }
}

/* One transform of a stack of angles about a unit axis: pos_about_axis, then
   the translation t3 (NULL: zero), stored with pos_store16. */
static inline void pos_about_axis_item(double* o, const double* unit_axis3, double angle,
                                       const double* t3, int stream) {
    double m[16];
    pos_about_axis(m, unit_axis3, angle);
    pos_item_store(o, m, t3, stream);
}

#if POS_HAVE_AVX_DISPATCH
/* pos_about_axis_sc's rotation in lanes: the rows r0, r1, r2 (three entries
   each) of the rotations about the unit axis (x, y, z) (each broadcast)
   whose angles have sines s and cosines c.  The one statement of it for
   the stack builder below and the Jacobian's lanes (pos_jacobian.h). */
static inline POS_TARGET_AVX void pos_about_axis_rot4(__m256d x, __m256d y, __m256d z,
                                                      __m256d s, __m256d c, __m256d* r0,
                                                      __m256d* r1, __m256d* r2) {
    const __m256d v = _mm256_sub_pd(_mm256_set1_pd(1.0), c);
    const __m256d xv = _mm256_mul_pd(x, v), yv = _mm256_mul_pd(y, v);
    const __m256d zv = _mm256_mul_pd(z, v);
    r0[0] = _mm256_add_pd(c, _mm256_mul_pd(x, xv));
    r0[1] = _mm256_sub_pd(_mm256_mul_pd(y, xv), _mm256_mul_pd(z, s));
    r0[2] = _mm256_add_pd(_mm256_mul_pd(z, xv), _mm256_mul_pd(y, s));
    r1[0] = _mm256_add_pd(_mm256_mul_pd(x, yv), _mm256_mul_pd(z, s));
    r1[1] = _mm256_add_pd(c, _mm256_mul_pd(y, yv));
    r1[2] = _mm256_sub_pd(_mm256_mul_pd(z, yv), _mm256_mul_pd(x, s));
    r2[0] = _mm256_sub_pd(_mm256_mul_pd(x, zv), _mm256_mul_pd(y, s));
    r2[1] = _mm256_add_pd(_mm256_mul_pd(y, zv), _mm256_mul_pd(x, s));
    r2[2] = _mm256_add_pd(c, _mm256_mul_pd(z, zv));
}

/* count rotations by angles[i * astep] about the unit axis (pos_about_axis_item
   for each, translation t + i * tstep or zero when t is NULL) at o, four at
   a time in AVX lanes, bit for bit what pos_about_axis_item writes (a group
   of four with an angle beyond POS_SINCOS_MAX goes through it).
   pos_stream_end() must follow when `stream`.  Call only after
   pos_cpu_simd() said AVX. */
static inline POS_TARGET_AVX void pos_about_axis_n_avx(double* o, const double* unit_axis3,
                                                       const double* angles, ptrdiff_t astep,
                                                       const double* t, ptrdiff_t tstep,
                                                       long count, int stream) {
    const __m256d lim = _mm256_set1_pd(POS_SINCOS_MAX), zero = _mm256_setzero_pd();
    const __m256d sign = _mm256_set1_pd(-0.0);
    const __m256d x = _mm256_set1_pd(unit_axis3[0]), y = _mm256_set1_pd(unit_axis3[1]);
    const __m256d z = _mm256_set1_pd(unit_axis3[2]);
    long i = 0, k;
    for (; i + 4 <= count; i += 4) {
        const __m256d a = pos_gather4(angles + i * astep, astep, 0);
        __m256d sn, c, m[12];
        if (_mm256_movemask_pd(_mm256_cmp_pd(_mm256_andnot_pd(sign, a), lim, _CMP_NLE_UQ))) {
            for (k = i; k < i + 4; k++)
                pos_about_axis_item(o + 16 * k, unit_axis3, angles[k * astep],
                                    t == NULL ? NULL : t + k * tstep, stream);
            continue;
        }
        pos_sincos4_avx(a, &sn, &c);
        pos_about_axis_rot4(x, y, z, sn, c, m, m + 4, m + 8);
        if (t != NULL) {
            const double* tt = t + i * tstep;
            m[3] = pos_gather4(tt, tstep, 0);
            m[7] = pos_gather4(tt, tstep, 1);
            m[11] = pos_gather4(tt, tstep, 2);
        } else {
            m[3] = m[7] = m[11] = zero;
        }
        pos_tf4_store(o + 16 * i, m, stream);
    }
    for (; i < count; i++)
        pos_about_axis_item(o + 16 * i, unit_axis3, angles[i * astep],
                            t == NULL ? NULL : t + i * tstep, stream);
}
#endif

/* pos_about_axis_n_avx on the SIMD level `simd`: the same bits on both.  The
   portable loop takes blocks of POS_EULER_BLOCK angles, whose sines and
   cosines it computes together. */
static inline void pos_about_axis_n(double* o, const double* unit_axis3, const double* angles,
                                    ptrdiff_t astep, const double* t, ptrdiff_t tstep,
                                    long count, int stream, int simd) {
    double a[POS_EULER_BLOCK], sn[POS_EULER_BLOCK], cs[POS_EULER_BLOCK], m[16];
    long i = 0, j, nb;
#if POS_HAVE_AVX_DISPATCH
    if (simd >= 1) {
        pos_about_axis_n_avx(o, unit_axis3, angles, astep, t, tstep, count, stream);
        return;
    }
#else
    (void)simd;
#endif
    for (; i < count; i += nb) {
        nb = count - i < POS_EULER_BLOCK ? count - i : POS_EULER_BLOCK;
        for (j = 0; j < nb; j++) a[j] = angles[(i + j) * astep];
        pos_sincos_n(a, sn, cs, nb);
        for (j = 0; j < nb; j++) {
            pos_about_axis_sc(m, unit_axis3, sn[j], cs[j]);
            if (t != NULL) {
                m[3] = t[(i + j) * tstep];
                m[7] = t[(i + j) * tstep + 1];
                m[11] = t[(i + j) * tstep + 2];
            }
            pos_store16(o + 16 * (i + j), m, stream);
        }
    }
}

/* ------------------------------------------------------------------------- */
/* Checks                                                                    */
/* ------------------------------------------------------------------------- */

/* POS_ERR_NONFINITE if any of the n values is NaN or inf. */
static inline int pos_check_finite(const double* p, long n) {
    long i;
    for (i = 0; i < n; i++)
        if (!isfinite(p[i])) return POS_ERR_NONFINITE;
    return POS_OK;
}

/* Last row of a 4x4 (dim 4) or planar 3x3 (dim 3) within POS_LAST_ROW_TOL of
   0 ... 0 1. */
static inline int pos_check_last_row(const double* m, int dim) {
    const double* row = m + dim * (dim - 1);
    int j;
    for (j = 0; j < dim - 1; j++)
        if (!(fabs(row[j]) <= POS_LAST_ROW_TOL)) return POS_ERR_LAST_ROW;
    if (!(fabs(row[dim - 1] - 1.0) <= POS_LAST_ROW_TOL)) return POS_ERR_LAST_ROW;
    return POS_OK;
}

/* Deviation of the 3x3 block of m (row stride `stride`: 4 in a 4x4, 3 in a
   bare 3x3) from a rotation: max |R^T R - I| in *err and det R in *det.
   Returns POS_ERR_NOT_ORTHONORMAL if *err > POS_ROT_TOL, else
   POS_ERR_REFLECTION if det < 0, else POS_OK.  (With the columns that
   close to orthonormal, det is within about 1.5 POS_ROT_TOL of +1 or -1: its
   sign is all there is left to check.) */
static inline int pos_rotation_error(const double* m, int stride, double* err, double* det) {
    double e = 0.0, d;
    int i, j, k;
    for (i = 0; i < 3; i++) {
        for (j = i; j < 3; j++) {
            double s = 0.0;
            for (k = 0; k < 3; k++) s += m[stride * k + i] * m[stride * k + j];
            s = fabs(s - (i == j ? 1.0 : 0.0));
            if (!(s <= e)) e = s;   /* NaN propagates */
        }
    }
    d = m[0] * (m[stride + 1] * m[2 * stride + 2] - m[stride + 2] * m[2 * stride + 1])
        - m[1] * (m[stride] * m[2 * stride + 2] - m[stride + 2] * m[2 * stride])
        + m[2] * (m[stride] * m[2 * stride + 1] - m[stride + 1] * m[2 * stride]);
    *err = e;
    *det = d;
    if (!(e <= POS_ROT_TOL)) return POS_ERR_NOT_ORTHONORMAL;
    if (d < 0.0) return POS_ERR_REFLECTION;
    return POS_OK;
}

/* ------------------------------------------------------------------------- */
/* Nearest rotation                                                          */
/* ------------------------------------------------------------------------- */

/* Unit quaternion of the rotation nearest (Frobenius norm) to the 3x3 block
   of m (row stride `stride`): the eigenvector of the largest eigenvalue of
   the symmetric 4x4 K with q^T K q = trace(R(q)^T M) (Bar-Itzhack 2000), by
   cyclic Jacobi rotations.  Equals the polar factor U V^T of M's SVD (with
   the last column of U negated when det M < 0).  The input must be finite. */
static inline void pos_nearest_rotation_quat(double* q, const double* m, int stride) {
    const double m00 = m[0], m01 = m[1], m02 = m[2];
    const double m10 = m[stride], m11 = m[stride + 1], m12 = m[stride + 2];
    const double m20 = m[2 * stride], m21 = m[2 * stride + 1], m22 = m[2 * stride + 2];
    double a[4][4], v[4][4];
    int p, r, k, sweep, best;
    a[0][0] = m00 - m11 - m22;
    a[1][1] = m11 - m00 - m22;
    a[2][2] = m22 - m00 - m11;
    a[3][3] = m00 + m11 + m22;
    a[0][1] = a[1][0] = m01 + m10;
    a[0][2] = a[2][0] = m02 + m20;
    a[1][2] = a[2][1] = m12 + m21;
    a[0][3] = a[3][0] = m21 - m12;
    a[1][3] = a[3][1] = m02 - m20;
    a[2][3] = a[3][2] = m10 - m01;
    for (p = 0; p < 4; p++)
        for (r = 0; r < 4; r++) v[p][r] = p == r ? 1.0 : 0.0;
    for (sweep = 0; sweep < 32; sweep++) {
        double off = 0.0, diag = 0.0;
        for (p = 0; p < 4; p++) {
            diag += a[p][p] * a[p][p];
            for (r = p + 1; r < 4; r++) off += a[p][r] * a[p][r];
        }
        if (off <= 1e-36 * diag || off == 0.0) break;
        for (p = 0; p < 3; p++) {
            for (r = p + 1; r < 4; r++) {
                double theta, t, c, s;
                if (a[p][r] == 0.0) continue;
                theta = (a[r][r] - a[p][p]) / (2.0 * a[p][r]);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (k = 0; k < 4; k++) {
                    const double akp = a[k][p], akr = a[k][r];
                    a[k][p] = c * akp - s * akr;
                    a[k][r] = s * akp + c * akr;
                }
                for (k = 0; k < 4; k++) {
                    const double apk = a[p][k], ark = a[r][k];
                    a[p][k] = c * apk - s * ark;
                    a[r][k] = s * apk + c * ark;
                }
                for (k = 0; k < 4; k++) {
                    const double vkp = v[k][p], vkr = v[k][r];
                    v[k][p] = c * vkp - s * vkr;
                    v[k][r] = s * vkp + c * vkr;
                }
            }
        }
    }
    best = 0;
    for (p = 1; p < 4; p++)
        if (a[p][p] > a[best][best]) best = p;
    {
        const double n = sqrt(v[0][best] * v[0][best] + v[1][best] * v[1][best]
                              + v[2][best] * v[2][best] + v[3][best] * v[3][best]);
        for (k = 0; k < 4; k++) q[k] = v[k][best] / n;
    }
}

/* ------------------------------------------------------------------------- */
/* Readers                                                                   */
/* ------------------------------------------------------------------------- */

/* Quaternion of the rotation block of m16 with SciPy's from_matrix: a block
   that is not orthogonal to 1e-12 (SciPy's np.isclose(M M^T, I, atol=1e-12))
   is first replaced by its nearest rotation; then Shepperd's method, the sign
   making the largest of |x|, |y|, |z|, |w| positive (SciPy's as_quat with
   canonical=False). */
static inline void pos_tf_to_quat(double* q, const double* m16) {
    double m[9], tr, n;
    int i, j, k, choice;
    int orthogonal = 1;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) m[3 * i + j] = m16[4 * i + j];
    for (i = 0; i < 3 && orthogonal; i++) {
        for (j = 0; j < 3; j++) {
            const double s = m[3 * i] * m[3 * j] + m[3 * i + 1] * m[3 * j + 1]
                             + m[3 * i + 2] * m[3 * j + 2];
            const double ref = i == j ? 1.0 : 0.0;
            if (!(fabs(s - ref) <= 1e-12 + 1e-5 * ref)) {
                orthogonal = 0;
                break;
            }
        }
    }
    if (!orthogonal) {
        double u[4], r16[16];
        pos_nearest_rotation_quat(u, m, 3);
        pos_quat_to_tf(r16, u);
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) m[3 * i + j] = r16[4 * i + j];
    }
    tr = m[0] + m[4] + m[8];
    choice = 0;
    if (m[4] > m[3 * choice + choice]) choice = 1;
    if (m[8] > m[3 * choice + choice]) choice = 2;
    if (tr > m[3 * choice + choice]) choice = 3;
    if (choice == 3) {
        q[0] = m[7] - m[5];
        q[1] = m[2] - m[6];
        q[2] = m[3] - m[1];
        q[3] = 1 + tr;
    } else {
        i = choice;
        j = (i + 1) % 3;
        k = (j + 1) % 3;
        q[i] = 1 - tr + 2 * m[3 * i + i];
        q[j] = m[3 * j + i] + m[3 * i + j];
        q[k] = m[3 * k + i] + m[3 * i + k];
        q[3] = m[3 * k + j] - m[3 * j + k];
    }
    n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    q[0] /= n;
    q[1] /= n;
    q[2] /= n;
    q[3] /= n;
}

/* Rotation vector of the unit quaternion q (SciPy's as_rotvec: the sign
   making w positive, or the first nonzero of x, y, z; angle in [0, pi]). */
static inline void pos_quat_to_rotvec(double* v, const double* q) {
    double x = q[0], y = q[1], z = q[2], w = q[3], angle, scale;
    const double lead = w != 0.0 ? w : (x != 0.0 ? x : (y != 0.0 ? y : z));
    if (lead < 0.0) {
        x = -x; y = -y; z = -z; w = -w;
    }
    angle = 2 * atan2(sqrt(x * x + y * y + z * z), w);
    if (angle <= 1e-3) {
        const double a2 = angle * angle;
        scale = 2 + a2 / 12 + 7 * a2 * a2 / 2880;
    } else {
        scale = angle / sin(angle / 2);
    }
    v[0] = scale * x;
    v[1] = scale * y;
    v[2] = scale * z;
}

/* Euler angles (radians, in the order of the sequence) of the unit quaternion
   q for the three-axis sequence axes[0..2], intrinsic or extrinsic: SciPy's
   algorithm (Bernardes & Viollet 2022) and angle ranges.  Returns 1 at gimbal
   lock (the third angle is then set to zero, as SciPy does), else 0. */
static inline int pos_quat_to_euler(double* angles, const double* q, const int* axes,
                                    int intrinsic) {
    int i, j, k, symmetric, sign, first, third, locked, n;
    double a, b, c, d, half_sum, half_diff, third_angle;
    if (intrinsic) {
        i = axes[2]; j = axes[1]; k = axes[0];
    } else {
        i = axes[0]; j = axes[1]; k = axes[2];
    }
    symmetric = i == k;
    if (symmetric) k = 3 - i - j;
    sign = (i - j) * (j - k) * (k - i) / 2;
    if (symmetric) {
        a = q[3]; b = q[i]; c = q[j]; d = q[k] * sign;
    } else {
        a = q[3] - q[j];
        b = q[i] + q[k] * sign;
        c = q[j] + q[3];
        d = q[k] * sign - q[i];
    }
    half_sum = atan2(b, a);
    half_diff = atan2(d, c);
    angles[0] = 0.0;
    angles[1] = 2 * atan2(hypot(c, d), hypot(a, b));
    angles[2] = 0.0;
    first = intrinsic ? 2 : 0;
    third = intrinsic ? 0 : 2;
    locked = fabs(angles[1]) <= POS_GIMBAL_EPS || fabs(angles[1] - M_PI) <= POS_GIMBAL_EPS;
    if (locked) {
        if (fabs(angles[1]) <= POS_GIMBAL_EPS)
            angles[0] = 2 * half_sum;
        else
            angles[0] = 2 * half_diff * (intrinsic ? 1 : -1);
        third_angle = angles[third];
    } else {
        angles[first] = half_sum - half_diff;
        third_angle = half_sum + half_diff;
    }
    if (!symmetric) {
        third_angle *= sign;
        angles[1] -= M_PI / 2;
    }
    angles[third] = third_angle;
    for (n = 0; n < 3; n++) {
        if (angles[n] < -M_PI)
            angles[n] += 2 * M_PI;
        else if (angles[n] > M_PI)
            angles[n] -= 2 * M_PI;
    }
    return locked;
}

#endif /* NINPOS_POS_ROTATIONS_H */
