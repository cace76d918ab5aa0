/* ninpos: a model's world poses for four configurations at once (AVX).
 *
 * ninpos._registry computes the world poses of every position for many
 * configurations (Model.poses(Q)); at SIMD level AVX it hands four
 * configurations at a time to pos_poses4, one per lane of a __m256d, with
 * the lane helpers of pos_jacobian.h.  Each lane runs the scalar pass of
 * _poses_q operation for operation, with no FMA (builds use
 * -ffp-contract=off): a joint's local transform is its origin times its
 * motion (_joint_motion_sc: the same helpers as the Jacobian's lanes), and
 * each world pose is tf_compose(parent's, local) as pos_compose computes
 * it.  So the lanes give the bits of four scalar passes (the tests compare
 * poses(Q)[b] with poses(Q[b]) exactly, on every SIMD level).
 *
 * Layout: a transform of the four lanes is 12 __m256d as in pos_jacobian.h
 * (entry e of a row-major 3x4 at 4 * e); the world poses of a block stay
 * in a scratch of 48 doubles a position, and each is written out, lane by
 * lane, as a row-major 4x4 as soon as it is computed.
 */
#ifndef NINPOS_POS_POSES_H
#define NINPOS_POS_POSES_H

#include "pos_jacobian.h"

#if POS_HAVE_AVX_DISPATCH
#define POS_POSES4 1

/* w = p @ o, both four lanes (w may not alias p or o). */
static inline POS_TARGET_AVX void pos_j4_mul(double* w, const double* p, const double* o) {
    __m256d b[12];
    int k, c;
    for (k = 0; k < 3; k++)
        for (c = 0; c < 4; c++) b[4 * k + c] = POS_J4_LD(o + 16 * k + 4 * c);
    pos_j4_rows(w, p, b);
}

/* w = the 3x4 of the 4x4 m in every lane. */
static inline POS_TARGET_AVX void pos_j4_splat(double* w, const double* m) {
    int e;
    for (e = 0; e < 12; e++) POS_J4_ST(w + 4 * e, POS_J4_B(m[e]));
}

/* out + 16 * n * l = lane l of w as a row-major 4x4 (last row 0 0 0 1):
   each row of the four lanes a 4x4 block transposed in registers. */
static inline POS_TARGET_AVX void pos_j4_put(double* out, Py_ssize_t n, const double* w) {
    const __m256d last = _mm256_set_pd(1.0, 0.0, 0.0, 0.0);
    const Py_ssize_t d = 16 * n;
    int r;
    for (r = 0; r < 3; r++) {
        const __m256d r0 = POS_J4_LD(w + 16 * r), r1 = POS_J4_LD(w + 16 * r + 4);
        const __m256d r2 = POS_J4_LD(w + 16 * r + 8), r3 = POS_J4_LD(w + 16 * r + 12);
        const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
        const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
        POS_J4_ST(out + 4 * r, _mm256_permute2f128_pd(t0, t2, 0x20));
        POS_J4_ST(out + d + 4 * r, _mm256_permute2f128_pd(t1, t3, 0x20));
        POS_J4_ST(out + 2 * d + 4 * r, _mm256_permute2f128_pd(t0, t2, 0x31));
        POS_J4_ST(out + 3 * d + 4 * r, _mm256_permute2f128_pd(t1, t3, 0x31));
    }
    POS_J4_ST(out + 12, last);
    POS_J4_ST(out + d + 12, last);
    POS_J4_ST(out + 2 * d + 12, last);
    POS_J4_ST(out + 3 * d + 12, last);
}

/* The world poses of n positions for four configurations: lane l into
   out + 16 * n * l (n row-major 4x4).  Position k composes with the world
   pose of position ppos[k] (< k), or for ppos[k] < 0 with the fixed pose
   fix + 16 * k; jrow[k] >= 0: the joint row (of rows) that moves it, its
   local transform origin @ motion, else the fixed local fix + 16 * k (for
   ppos[k] < 0 fix + 16 * k is then the whole world pose).  Joint values
   of lane l at q + l * nq; the sines and cosines of the a-th joint with
   an angle (revolute, planar; in position order) for the four lanes at
   ss + 4 * a, cs + 4 * a; the local transforms of the f-th free or ball
   joint (four lanes, 48 doubles) at ql + 48 * f.  work: room for
   48 * (n + 2) doubles.  sel: NULL, or write only nsel poses a
   configuration (out + 16 * nsel * l + 16 * i that of position sel[i],
   written at the end), computing only the positions k with need[k]. */
static POS_TARGET_AVX void pos_poses4(double* out, Py_ssize_t n, const Py_ssize_t* ppos,
                                      const Py_ssize_t* jrow, const pos_joint* rows,
                                      const double* fix, const double* q, Py_ssize_t nq,
                                      const double* ss, const double* cs, const double* ql,
                                      double* work, const Py_ssize_t* sel, Py_ssize_t nsel,
                                      const unsigned char* need) {
    double* L = work + 48 * n;          /* a joint's local transform */
    double* U = L + 48;                 /* a root's fixed parent pose */
    Py_ssize_t k, na = 0, nf = 0;
    for (k = 0; k < n; k++) {
        const Py_ssize_t j = jrow[k], p = ppos[k];
        double* w = work + 48 * k;
        const double* loc = L;
        if (sel != NULL && !need[k]) {  /* the angle or local it would read */
            if (j >= 0) {
                const int t = rows[j].type;
                if (t == POS_JOINT_REVOLUTE || t == POS_JOINT_PLANAR)
                    na++;
                else if (t != POS_JOINT_PRISMATIC)
                    nf++;
            }
            continue;
        }
        if (j < 0) {
            if (p >= 0)
                pos_j4_compose(w, work + 48 * p, fix + 16 * k);
            else
                pos_j4_splat(w, fix + 16 * k);
            if (sel == NULL) pos_j4_put(out + 16 * k, n, w);
            continue;
        }
        {
            const pos_joint* r = rows + j;
            const Py_ssize_t o = r->qi;
            if (r->type == POS_JOINT_REVOLUTE) {
                pos_j4_splat(L, r->origin);
                pos_j4_revolute(L, r->axis, POS_J4_LD(ss + 4 * na), POS_J4_LD(cs + 4 * na));
                na++;
            } else if (r->type == POS_JOINT_PRISMATIC) {
                const __m256d v = _mm256_set_pd(q[3 * nq + o], q[2 * nq + o], q[nq + o], q[o]);
                const __m256d x = POS_J4_ADD(POS_J4_MUL(POS_J4_B(r->mult), v),
                                             POS_J4_B(r->offset));
                pos_j4_splat(L, r->origin);
                pos_j4_move(L, POS_J4_MUL(x, POS_J4_B(r->axis[0])),
                            POS_J4_MUL(x, POS_J4_B(r->axis[1])),
                            POS_J4_MUL(x, POS_J4_B(r->axis[2])));
            } else if (r->type == POS_JOINT_PLANAR) {
                const __m256d x = _mm256_set_pd(q[3 * nq + o], q[2 * nq + o], q[nq + o], q[o]);
                const __m256d y = _mm256_set_pd(q[3 * nq + o + 1], q[2 * nq + o + 1],
                                                q[nq + o + 1], q[o + 1]);
                pos_j4_splat(L, r->origin);
                pos_j4_move(L, x, y, _mm256_setzero_pd());
                pos_j4_turn(L, 0, 1, POS_J4_LD(ss + 4 * na), POS_J4_LD(cs + 4 * na));
                na++;
            } else {                    /* free, ball: computed by the caller */
                loc = ql + 48 * nf;
                nf++;
            }
        }
        if (p >= 0) {
            pos_j4_mul(w, work + 48 * p, loc);
        } else {
            pos_j4_splat(U, fix + 16 * k);
            pos_j4_mul(w, U, loc);
        }
        if (sel == NULL) pos_j4_put(out + 16 * k, n, w);
    }
    if (sel != NULL)
        for (k = 0; k < nsel; k++) pos_j4_put(out + 16 * k, nsel, work + 48 * sel[k]);
}

#else
#define POS_POSES4 0
static inline void pos_poses4(double* out, Py_ssize_t n, const Py_ssize_t* ppos,
                              const Py_ssize_t* jrow, const pos_joint* rows, const double* fix,
                              const double* q, Py_ssize_t nq, const double* ss, const double* cs,
                              const double* ql, double* work, const Py_ssize_t* sel,
                              Py_ssize_t nsel, const unsigned char* need) {
    (void)out; (void)n; (void)ppos; (void)jrow; (void)rows; (void)fix; (void)q; (void)nq;
    (void)ss; (void)cs; (void)ql; (void)work; (void)sel; (void)nsel; (void)need;
}
#endif

#endif /* NINPOS_POS_POSES_H */
