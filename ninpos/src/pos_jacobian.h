/* ninpos: a frame's Jacobian for four configurations at once (AVX).
 *
 * ninpos._registry computes a frame's Jacobian for many configurations
 * (Model.jacobian(name, Q)) in blocks; on a path of revolute and prismatic
 * joints it hands four configurations at a time to pos_jac4, one per lane
 * of a __m256d.  Each lane runs the scalar formulas of _registry.pyx
 * operation for operation, with no FMA (builds use -ffp-contract=off, and
 * target("avx") does not enable FMA): tf_compose as pos_compose computes
 * it, _joint_motion_sc for revolute and prismatic rows, _jac_joint and
 * _jac_column.  So the lanes give the bits of four scalar calls (the tests
 * compare jacobian(Q)[b] with jacobian(Q[b]) exactly).
 *
 * Layout.  A transform of the four lanes is 12 __m256d, entry e of a
 * row-major 3x4 in m[e]; the Jacobian is accumulated lane-interleaved,
 * J4[nv * row + col] holding that entry of the four configurations, and
 * written out at the end.  Buffers are doubles, read and written with
 * unaligned loads and stores.
 */
#ifndef NINPOS_POS_JACOBIAN_H
#define NINPOS_POS_JACOBIAN_H

#include "pos_acc.h"
#include "pos_registry.h"
#include "pos_rotations.h"

#if POS_HAVE_AVX_DISPATCH
#define POS_JAC4 1

#define POS_J4_B(x) _mm256_set1_pd(x)
#define POS_J4_LD(p) _mm256_loadu_pd(p)
#define POS_J4_ST(p, v) _mm256_storeu_pd((p), (v))
#define POS_J4_ADD _mm256_add_pd
#define POS_J4_SUB _mm256_sub_pd
#define POS_J4_MUL _mm256_mul_pd

/* w = p @ b, b the top 3x4 of the right-hand side in lanes (b[4 * k + c]:
   row k, column c), p and w four lanes of 3x4 (16 doubles a row, w may not
   alias p): pos_compose's order, (x b0 + y b1) + z b2 for the rotation and
   (x b0 + y b1) + (z b2 + t) for the translation (its rotation columns add
   -0.0 to z b2, which changes no value).  The one lane product of
   pos_j4_compose and pos_j4_mul (pos_poses.h). */
static inline POS_TARGET_AVX void pos_j4_rows(double* w, const double* p, const __m256d* b) {
    int r, c;
    for (r = 0; r < 3; r++) {
        const __m256d x = POS_J4_LD(p + 16 * r), y = POS_J4_LD(p + 16 * r + 4);
        const __m256d z = POS_J4_LD(p + 16 * r + 8), t = POS_J4_LD(p + 16 * r + 12);
        for (c = 0; c < 3; c++)
            POS_J4_ST(w + 16 * r + 4 * c,
                      POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(x, b[c]), POS_J4_MUL(y, b[4 + c])),
                                 POS_J4_MUL(z, b[8 + c])));
        POS_J4_ST(w + 16 * r + 12,
                  POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(x, b[3]), POS_J4_MUL(y, b[7])),
                             POS_J4_ADD(POS_J4_MUL(z, b[11]), t)));
    }
}

/* w = p @ o, o one 4x4 for every lane (w may not alias p). */
static inline POS_TARGET_AVX void pos_j4_compose(double* w, const double* p, const double* o) {
    __m256d b[12];
    int k;
    for (k = 0; k < 12; k++) b[k] = POS_J4_B(o[k]);
    pos_j4_rows(w, p, b);
}

static inline POS_TARGET_AVX void pos_j4_turn(double* w, int i, int j, __m256d s, __m256d c) {
    int r;
    for (r = 0; r < 3; r++) {
        const __m256d a = POS_J4_LD(w + 16 * r + 4 * i), b = POS_J4_LD(w + 16 * r + 4 * j);
        POS_J4_ST(w + 16 * r + 4 * i, POS_J4_ADD(POS_J4_MUL(c, a), POS_J4_MUL(s, b)));
        POS_J4_ST(w + 16 * r + 4 * j, POS_J4_SUB(POS_J4_MUL(c, b), POS_J4_MUL(s, a)));
    }
}

/* _rmul_move: w = w @ [I | (t0, t1, t2)]. */
static inline POS_TARGET_AVX void pos_j4_move(double* w, __m256d t0, __m256d t1, __m256d t2) {
    int r;
    for (r = 0; r < 3; r++) {
        double* m = w + 16 * r;
        POS_J4_ST(m + 12, POS_J4_ADD(POS_J4_LD(m + 12),
                                     POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(POS_J4_LD(m), t0),
                                                           POS_J4_MUL(POS_J4_LD(m + 4), t1)),
                                                POS_J4_MUL(POS_J4_LD(m + 8), t2))));
    }
}

/* _rmul_about for an axis along none of x, y, z: pos_about_axis_sc's
   rotation, then _rmul_rot. */
static inline POS_TARGET_AVX void pos_j4_about(double* w, const double* axis, __m256d s,
                                               __m256d c) {
    __m256d m[9];
    int r, k;
    pos_about_axis_rot4(POS_J4_B(axis[0]), POS_J4_B(axis[1]), POS_J4_B(axis[2]), s, c, m,
                        m + 3, m + 6);
    for (r = 0; r < 3; r++) {
        const __m256d a0 = POS_J4_LD(w + 16 * r), a1 = POS_J4_LD(w + 16 * r + 4);
        const __m256d a2 = POS_J4_LD(w + 16 * r + 8);
        for (k = 0; k < 3; k++)
            POS_J4_ST(w + 16 * r + 4 * k,
                      POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(a0, m[k]), POS_J4_MUL(a1, m[3 + k])),
                                 POS_J4_MUL(a2, m[6 + k])));
    }
}

/* _rmul_about: w = w @ the rotation about the unit axis x by the angle
   of sines s and cosines c (two columns for an axis along +-x, +-y, +-z). */
static inline POS_TARGET_AVX void pos_j4_revolute(double* w, const double* x, __m256d s,
                                                  __m256d c) {
    if (x[1] == 0.0 && x[2] == 0.0)
        pos_j4_turn(w, 1, 2, POS_J4_MUL(s, POS_J4_B(x[0])), c);
    else if (x[2] == 0.0 && x[0] == 0.0)
        pos_j4_turn(w, 2, 0, POS_J4_MUL(s, POS_J4_B(x[1])), c);
    else if (x[0] == 0.0 && x[1] == 0.0)
        pos_j4_turn(w, 0, 1, POS_J4_MUL(s, POS_J4_B(x[2])), c);
    else
        pos_j4_about(w, x, s, c);
}

/* _jac_column into the lane-interleaved J4: J[:, col] += mult * the
   column of a unit motion about (about) or along the world axis a
   through the translation of w, pr the reference point, cur the frame's
   pose (its axes for local). */
static inline POS_TARGET_AVX void pos_j4_column(double* J4, Py_ssize_t nv, Py_ssize_t col,
                                                const __m256d* a, const double* w, int about,
                                                const __m256d* pr, const double* cur,
                                                int local, double mult) {
    __m256d lin[3], ang[3], cv[6];
    int e;
    if (about) {
        const __m256d d0 = POS_J4_SUB(pr[0], POS_J4_LD(w + 12));
        const __m256d d1 = POS_J4_SUB(pr[1], POS_J4_LD(w + 28));
        const __m256d d2 = POS_J4_SUB(pr[2], POS_J4_LD(w + 44));
        lin[0] = POS_J4_SUB(POS_J4_MUL(a[1], d2), POS_J4_MUL(a[2], d1));
        lin[1] = POS_J4_SUB(POS_J4_MUL(a[2], d0), POS_J4_MUL(a[0], d2));
        lin[2] = POS_J4_SUB(POS_J4_MUL(a[0], d1), POS_J4_MUL(a[1], d0));
        ang[0] = a[0];
        ang[1] = a[1];
        ang[2] = a[2];
    } else {
        lin[0] = a[0];
        lin[1] = a[1];
        lin[2] = a[2];
        ang[0] = ang[1] = ang[2] = _mm256_setzero_pd();
    }
    for (e = 0; e < 3; e++) {
        if (local) {            /* R^T: the frame's axes are cur's columns */
            const __m256d r0 = POS_J4_LD(cur + 4 * e), r1 = POS_J4_LD(cur + 16 + 4 * e);
            const __m256d r2 = POS_J4_LD(cur + 32 + 4 * e);
            cv[e] = POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(r0, lin[0]), POS_J4_MUL(r1, lin[1])),
                               POS_J4_MUL(r2, lin[2]));
            cv[3 + e] = POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(r0, ang[0]), POS_J4_MUL(r1, ang[1])),
                                   POS_J4_MUL(r2, ang[2]));
        } else {
            cv[e] = lin[e];
            cv[3 + e] = ang[e];
        }
    }
    for (e = 0; e < 6; e++) {
        double* p = J4 + 4 * (nv * e + col);
        POS_J4_ST(p, POS_J4_ADD(POS_J4_LD(p), POS_J4_MUL(POS_J4_B(mult), cv[e])));
    }
}

/* out[k * n + e] = lane k of J4 entry e, for e < n and the four lanes:
   4x4 blocks transposed in registers (unpack, then swap the halves). */
static inline POS_TARGET_AVX void pos_j4_write(double* out, Py_ssize_t n, const double* J4) {
    Py_ssize_t e = 0;
    int k;
    for (; e + 4 <= n; e += 4) {
        const __m256d r0 = POS_J4_LD(J4 + 4 * e), r1 = POS_J4_LD(J4 + 4 * e + 4);
        const __m256d r2 = POS_J4_LD(J4 + 4 * e + 8), r3 = POS_J4_LD(J4 + 4 * e + 12);
        const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
        const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
        POS_J4_ST(out + e, _mm256_permute2f128_pd(t0, t2, 0x20));
        POS_J4_ST(out + n + e, _mm256_permute2f128_pd(t1, t3, 0x20));
        POS_J4_ST(out + 2 * n + e, _mm256_permute2f128_pd(t0, t2, 0x31));
        POS_J4_ST(out + 3 * n + e, _mm256_permute2f128_pd(t1, t3, 0x31));
    }
    for (; e < n; e++)
        for (k = 0; k < 4; k++) out[k * n + e] = J4[4 * e + k];
}

/* The Jacobians of four configurations (out + k * 6 * nv for lane k, row-
   major (6, nv)) of a frame whose path has nk >= 1 joints, all revolute
   or prismatic: rows as _jacobians takes them (origins folded), tail the
   fixed transforms after the last, q the first configuration's values
   (the others at strides of nq), ss and cs the sines and cosines of the
   a-th revolute joint's angle for the four lanes at ss + a * sstride;
   world: the reference point is the world origin, local: rows in the
   frame's axes.  work: room for 48 * (nk + 1) + 24 * nv doubles. */
static POS_TARGET_AVX void pos_jac4(double* out, Py_ssize_t nv, Py_ssize_t nk,
                                    const pos_joint* rows, const double* tail, const double* q,
                                    Py_ssize_t nq, const double* ss, const double* cs,
                                    Py_ssize_t sstride, int world, int local, double* work) {
    double* cur = work + 48 * nk;
    double* J4 = work + 48 * (nk + 1);
    __m256d a[3], pr[3];
    Py_ssize_t i, e, na = 0;
    for (e = 0; e < 6 * nv; e++) POS_J4_ST(J4 + 4 * e, _mm256_setzero_pd());
    for (i = 0; i < nk; i++) {
        const pos_joint* j = rows + i;
        double* w = work + 48 * i;
        if (i == 0) {
            for (e = 0; e < 12; e++) POS_J4_ST(w + 4 * e, POS_J4_B(j->origin[e]));
        } else {
            pos_j4_compose(w, w - 48, j->origin);
        }
        if (j->type == POS_JOINT_REVOLUTE) {
            const __m256d s = POS_J4_LD(ss + na * sstride), c = POS_J4_LD(cs + na * sstride);
            na++;
            pos_j4_revolute(w, j->axis, s, c);
        } else {                /* prismatic: _rmul_move by x * axis */
            const Py_ssize_t o = j->qi;
            const __m256d v = _mm256_set_pd(q[3 * nq + o], q[2 * nq + o], q[nq + o], q[o]);
            const __m256d x = POS_J4_ADD(POS_J4_MUL(POS_J4_B(j->mult), v), POS_J4_B(j->offset));
            const __m256d t0 = POS_J4_MUL(x, POS_J4_B(j->axis[0]));
            const __m256d t1 = POS_J4_MUL(x, POS_J4_B(j->axis[1]));
            const __m256d t2 = POS_J4_MUL(x, POS_J4_B(j->axis[2]));
            pos_j4_move(w, t0, t1, t2);
        }
    }
    pos_j4_compose(cur, work + 48 * (nk - 1), tail);
    for (e = 0; e < 3; e++)
        pr[e] = world ? _mm256_setzero_pd() : POS_J4_LD(cur + 16 * e + 12);
    for (i = 0; i < nk; i++) {
        const pos_joint* j = rows + i;
        const double* w = work + 48 * i;
        const __m256d x0 = POS_J4_B(j->axis[0]), x1 = POS_J4_B(j->axis[1]);
        const __m256d x2 = POS_J4_B(j->axis[2]);
        for (e = 0; e < 3; e++)
            a[e] = POS_J4_ADD(POS_J4_ADD(POS_J4_MUL(POS_J4_LD(w + 16 * e), x0),
                                         POS_J4_MUL(POS_J4_LD(w + 16 * e + 4), x1)),
                              POS_J4_MUL(POS_J4_LD(w + 16 * e + 8), x2));
        pos_j4_column(J4, nv, j->vi, a, w, j->type == POS_JOINT_REVOLUTE, pr, cur, local,
                      j->mult);
    }
    pos_j4_write(out, 6 * nv, J4);
}

#else
#define POS_JAC4 0
static inline void pos_jac4(double* out, Py_ssize_t nv, Py_ssize_t nk, const pos_joint* rows,
                            const double* tail, const double* q, Py_ssize_t nq,
                            const double* ss, const double* cs, Py_ssize_t sstride, int world,
                            int local, double* work) {
    (void)out; (void)nv; (void)nk; (void)rows; (void)tail; (void)q; (void)nq; (void)ss;
    (void)cs; (void)sstride; (void)world; (void)local; (void)work;
}
#endif

#endif /* NINPOS_POS_JACOBIAN_H */
