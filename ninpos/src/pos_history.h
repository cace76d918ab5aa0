/* ninpos: the history of a node's local transform, interpolation, and the
 * stamped walk.
 *
 * A node's history (pos_node.history, NULL when it never had one) is a
 * time-sorted array of samples: stamps[start .. start + n) ascending, each
 * with its transform (16 doubles, row-major, last row 0 0 0 1) in the same
 * slot of tfs.  Appending is O(1) amortised (pruning the oldest samples only
 * advances start; the free space at the front is reclaimed before the array
 * grows), a look-up is a binary search, and an out-of-order sample is
 * inserted in place.  Samples more than cache_time older than the newest are
 * dropped when a newer one arrives; a sample that old on arrival is not
 * recorded.  Memory comes from PyMem_Raw* (safe without the GIL).
 *
 * Interpolation between two samples, per kind (pos_span_of, pos_interp_span):
 *   POS_RIGID3   translation linear, rotation by slerp on the shorter path
 *                (r0 * exp(u * log(r0^-1 r1)), as SciPy's Slerp, through the
 *                quaternion kernels of pos_rotations.h);
 *   POS_RIGID2   translation linear, the angle on the shorter way round;
 *   POS_OFFSET3  translation linear;
 *   POS_AFFINE3  every entry linear.
 *
 * Each sample keeps its rotation as a quaternion and what the pair of it and
 * the next sample needs (the rotation vector between them, pos_span_of),
 * both computed on insertion (pos_history_respan), so that a look-up at any
 * stamp only evaluates the slerp itself.
 *
 * The stamped walk (pos_path_climb) runs over a path of pos_hop records,
 * one per node whose local transform enters the product: a view of a node's
 * samples (or of a private copy of them, for calls without the GIL), and its
 * static transform for a node with no samples.  Locks play no part: a lock
 * caches the present.
 */
#ifndef NINPOS_POS_HISTORY_H
#define NINPOS_POS_HISTORY_H

#include <math.h>
#include <string.h>

#include "pos_status.h"
#include "pos_walk.h"
#include "pos_rotations.h"
#include "pos_sincos.h"

struct pos_history {
    double* stamps;        /* cap slots; samples in [start, start + n), ascending */
    double* tfs;           /* cap transforms of 16 doubles, slot for slot */
    double* keys;          /* cap interpolation keys of POS_KEY_WIDTH doubles, slot
                              for slot (pos_sample_key, and the span to the next
                              sample: computed on insertion) */
    Py_ssize_t start;      /* slot of the oldest sample */
    Py_ssize_t n;          /* samples held */
    Py_ssize_t cap;        /* slots allocated */
    double cache_time;     /* seconds kept behind the newest sample (>= 0, inf) */
};

#define POS_HISTORY_DEFAULT_CACHE_TIME 10.0
/* Doubles a sample's key takes: [0, 4) pos_sample_key, [4, 7) pos_span_of
   this sample and the next one (zero for the newest), [7] unused. */
#define POS_KEY_WIDTH 8
#define POS_TWO_PI 6.283185307179586

static inline pos_history* pos_history_new(double cache_time) {
    pos_history* h = (pos_history*)PyMem_RawMalloc(sizeof(pos_history));
    if (h == NULL) return NULL;
    h->stamps = NULL;
    h->tfs = NULL;
    h->keys = NULL;
    h->start = h->n = h->cap = 0;
    h->cache_time = cache_time;
    return h;
}

static inline void pos_history_free(pos_history* h) {
    if (h == NULL) return;
    PyMem_RawFree(h->stamps);
    PyMem_RawFree(h->tfs);
    PyMem_RawFree(h->keys);
    PyMem_RawFree(h);
}

/* Drop every sample (cache_time is kept). */
static inline void pos_history_clear(pos_history* h) {
    PyMem_RawFree(h->stamps);
    PyMem_RawFree(h->tfs);
    PyMem_RawFree(h->keys);
    h->stamps = NULL;
    h->tfs = NULL;
    h->keys = NULL;
    h->start = h->n = h->cap = 0;
}

/* Number of samples with stamp <= t (the slot after the last of them). */
static inline Py_ssize_t pos_stamps_upper(const double* s, Py_ssize_t n, double t) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (s[mid] <= t) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* Room for `extra` more samples after the newest, so that as many
   insertions that follow cannot fail: the pruned front is reclaimed when it
   is at least half the array and that makes room (so that a history pruned
   as it grows moves each sample O(1) times), else the arrays grow, at least
   doubling.  POS_ERR_NOMEM leaves the samples unchanged. */
static inline int pos_history_reserve_n(pos_history* h, Py_ssize_t extra) {
    const Py_ssize_t need = h->n + extra;
    Py_ssize_t cap;
    double* s;
    double* m;
    double* k;
    if (h->start + need <= h->cap) return POS_OK;
    if (h->start > 0 && h->start >= h->n && need <= h->cap) {
        memmove(h->stamps, h->stamps + h->start, (size_t)h->n * sizeof(double));
        memmove(h->tfs, h->tfs + 16 * h->start, (size_t)h->n * 16 * sizeof(double));
        memmove(h->keys, h->keys + POS_KEY_WIDTH * h->start,
                (size_t)h->n * POS_KEY_WIDTH * sizeof(double));
        h->start = 0;
        return POS_OK;
    }
    cap = 2 * h->cap > h->start + need ? 2 * h->cap : h->start + need;
    if (cap < 4) cap = 4;
    s = (double*)PyMem_RawRealloc(h->stamps, (size_t)cap * sizeof(double));
    if (s == NULL) return POS_ERR_NOMEM;
    h->stamps = s;
    m = (double*)PyMem_RawRealloc(h->tfs, (size_t)cap * 16 * sizeof(double));
    if (m == NULL) return POS_ERR_NOMEM;   /* stamps grew alone: still consistent */
    h->tfs = m;
    k = (double*)PyMem_RawRealloc(h->keys, (size_t)cap * POS_KEY_WIDTH * sizeof(double));
    if (k == NULL) return POS_ERR_NOMEM;
    h->keys = k;
    h->cap = cap;
    return POS_OK;
}

/* Room for one more sample after the newest. */
static inline int pos_history_reserve(pos_history* h) {
    return pos_history_reserve_n(h, 1);
}

/* Drop the samples more than cache_time older than the newest. */
static inline void pos_history_prune(pos_history* h) {
    double newest;
    if (h->n == 0) return;
    newest = h->stamps[h->start + h->n - 1];
    while (h->n > 1 && newest - h->stamps[h->start] > h->cache_time) {
        h->start += 1;
        h->n -= 1;
    }
    if (h->n == 0) h->start = 0;
}

/* The interpolation key of a sample of kind: for POS_RIGID3 the unit
   quaternion (x, y, z, w) of its rotation, for POS_RIGID2 its angle (key[0]);
   unused otherwise.  Computed once per sample, so that a look-up does not
   convert matrices again. */
static inline void pos_sample_key(int kind, const double* tf, double* key) {
    key[0] = key[1] = key[2] = 0.0;
    key[3] = 1.0;
    if (kind == POS_RIGID3) pos_tf_to_quat(key, tf);
    else if (kind == POS_RIGID2) key[0] = atan2(tf[4], tf[0]);
}

static inline void pos_span_of(int kind, const double* ka, const double* kb, double* span);

/* The span cached in the key of sample i (slots from h->start), to sample
   i + 1; zero for the newest.  Nothing for i outside [0, n). */
static inline void pos_history_respan(pos_history* h, Py_ssize_t i, int kind) {
    double* key = h->keys + POS_KEY_WIDTH * (h->start + i);
    if (i < 0 || i >= h->n) return;
    if (i + 1 < h->n) {
        pos_span_of(kind, key, key + POS_KEY_WIDTH, key + 4);
    } else {
        key[4] = key[5] = key[6] = 0.0;
    }
    key[7] = 0.0;
}

/* Record the sample (t, tf) (t finite, tf checked).  *where says what
   happened: 1 recorded as the newest sample (or replacing it), 0 recorded
   before the newest, -1 not recorded (more than cache_time older than the
   newest).  The spans of the pairs it is part of are computed again.
   POS_ERR_NOMEM leaves the history unchanged. */
static inline int pos_history_insert(pos_history* h, double t, const double* tf, int kind,
                                     int* where) {
    double* s = h->stamps + h->start;
    double key[4];
    Py_ssize_t k;
    int rc;
    if (h->n > 0 && s[h->n - 1] - t > h->cache_time) {
        *where = -1;
        return POS_OK;
    }
    pos_sample_key(kind, tf, key);
    /* appending (the common case) needs no search */
    k = h->n == 0 || t > s[h->n - 1] ? h->n : pos_stamps_upper(s, h->n, t);
    if (k > 0 && s[k - 1] == t) {        /* a sample at an existing stamp replaces it */
        memcpy(h->tfs + 16 * (h->start + k - 1), tf, 16 * sizeof(double));
        memcpy(h->keys + POS_KEY_WIDTH * (h->start + k - 1), key, 4 * sizeof(double));
        pos_history_respan(h, k - 2, kind);
        pos_history_respan(h, k - 1, kind);
        *where = k == h->n ? 1 : 0;
        return POS_OK;
    }
    rc = pos_history_reserve(h);
    if (rc != POS_OK) return rc;
    s = h->stamps + h->start;
    if (k < h->n) {                       /* out of order: shift the newer ones */
        memmove(s + k + 1, s + k, (size_t)(h->n - k) * sizeof(double));
        memmove(h->tfs + 16 * (h->start + k + 1), h->tfs + 16 * (h->start + k),
                (size_t)(h->n - k) * 16 * sizeof(double));
        memmove(h->keys + POS_KEY_WIDTH * (h->start + k + 1),
                h->keys + POS_KEY_WIDTH * (h->start + k),
                (size_t)(h->n - k) * POS_KEY_WIDTH * sizeof(double));
    }
    s[k] = t;
    memcpy(h->tfs + 16 * (h->start + k), tf, 16 * sizeof(double));
    memcpy(h->keys + POS_KEY_WIDTH * (h->start + k), key, 4 * sizeof(double));
    h->n += 1;
    pos_history_respan(h, k - 1, kind);
    pos_history_respan(h, k, kind);
    if (k == h->n - 1) {
        *where = 1;
        pos_history_prune(h);
    } else {
        *where = 0;
    }
    return POS_OK;
}

/* A copy of the samples of src (NULL: none) into a new history with
   src's cache_time; NULL when out of memory. */
static inline pos_history* pos_history_copy(const pos_history* src) {
    pos_history* h = pos_history_new(src->cache_time);
    if (h == NULL || src->n == 0) return h;
    h->stamps = (double*)PyMem_RawMalloc((size_t)src->n * sizeof(double));
    h->tfs = (double*)PyMem_RawMalloc((size_t)src->n * 16 * sizeof(double));
    h->keys = (double*)PyMem_RawMalloc((size_t)src->n * POS_KEY_WIDTH * sizeof(double));
    if (h->stamps == NULL || h->tfs == NULL || h->keys == NULL) {
        pos_history_free(h);
        return NULL;
    }
    memcpy(h->stamps, src->stamps + src->start, (size_t)src->n * sizeof(double));
    memcpy(h->tfs, src->tfs + 16 * src->start, (size_t)src->n * 16 * sizeof(double));
    memcpy(h->keys, src->keys + POS_KEY_WIDTH * src->start,
           (size_t)src->n * POS_KEY_WIDTH * sizeof(double));
    h->n = h->cap = src->n;
    return h;
}

/* -- interpolation ------------------------------------------------------------------ */

/* What an interpolation computes once per pair of samples (a span), from
   their keys: for POS_RIGID3 the rotation vector of r0^-1 r1 (the shorter
   path: angle in [0, pi]), for POS_RIGID2 the shorter angle from a to b
   (span[0], in [-pi, pi]); nothing otherwise. */
static inline void pos_span_of(int kind, const double* ka, const double* kb, double* span) {
    span[0] = span[1] = span[2] = 0.0;
    if (kind == POS_RIGID3) {
        double inv0[4], rel[4];
        inv0[0] = -ka[0];                   /* conjugate: the inverse of r0 */
        inv0[1] = -ka[1];
        inv0[2] = -ka[2];
        inv0[3] = ka[3];
        pos_quat_mul(rel, inv0, kb);
        pos_quat_to_rotvec(span, rel);
    } else if (kind == POS_RIGID2) {
        span[0] = remainder(kb[0] - ka[0], POS_TWO_PI);
    }
}

/* The translation of out, a fraction u of the way from a's to b's. */
static inline void pos_interp_translation(const double* a, const double* b, double u,
                                          double* out) {
    int i;
    for (i = 0; i < 3; i++) out[4 * i + 3] = a[4 * i + 3] + u * (b[4 * i + 3] - a[4 * i + 3]);
}

/* The rotation vector of a Rigid3 interpolation, v = u * span, and its angle
   |v| (pos_rotvec_angle): the slerp needs the sine and cosine of half of it. */
static inline double pos_slerp_rotvec(const double* span, double u, double* v) {
    v[0] = u * span[0];
    v[1] = u * span[1];
    v[2] = u * span[2];
    return pos_rotvec_angle(v);
}

/* The Rigid3 interpolation from a to b given v, its angle (pos_slerp_rotvec)
   and the sine s and cosine c of half the angle: r0 * exp(v) with the
   translation linear. */
static inline void pos_slerp_finish(const double* a, const double* b, const double* ka,
                                    const double* v, double angle, double s, double c,
                                    double u, double* out) {
    double dq[4], q[4];
    pos_rotvec_to_quat_sc(dq, v, angle, s, c);
    pos_quat_mul(q, ka, dq);
    pos_quat_to_tf(out, q);
    pos_interp_translation(a, b, u, out);
}

/* out = the transform a fraction u (0 < u < 1) of the way from a to b (ka:
   a's key, span: pos_span_of the pair).  Rigid3: r0 * exp(u * log(r0^-1 r1))
   with the translation linear, as SciPy's Slerp. */
static inline void pos_interp_span(int kind, const double* a, const double* b,
                                   const double* ka, const double* span, double u,
                                   double* out) {
    int i;
    if (kind == POS_AFFINE3) {
        for (i = 0; i < 12; i++) out[i] = a[i] + u * (b[i] - a[i]);
        out[12] = out[13] = out[14] = 0.0;
        out[15] = 1.0;
        return;
    }
    if (kind == POS_RIGID3) {
        double v[3], sn, cs;
        const double angle = pos_slerp_rotvec(span, u, v);
        pos_sincos(angle / 2, &sn, &cs);
        pos_slerp_finish(a, b, ka, v, angle, sn, cs, u, out);
        return;
    }
    if (kind == POS_RIGID2) {
        double sn, cs;
        pos_sincos(ka[0] + u * span[0], &sn, &cs);
        pos_walk_identity(out);
        out[0] = out[5] = cs;
        out[4] = sn;
        out[1] = -out[4];
    } else {                                /* POS_OFFSET3: the rotation is I */
        pos_walk_identity(out);
    }
    pos_interp_translation(a, b, u, out);
}

/* The fraction (t - t0) / (t1 - t0) of the way from t0 to t1 (t0 < t < t1, all
   finite).  t1 - t0 overflows to inf for stamps of opposite signs beyond
   DBL_MAX / 2 (-1.5e308 and 1.5e308), which would make u 0 or NaN; then both
   differences are taken of halved stamps, which cannot overflow.  Halving t0
   and t1 is exact there (both are then above 1e292 in magnitude) and t loses
   at most 2^-1075, nothing against a difference above DBL_MAX / 2.  Only the
   overflowing case takes that branch: ordinary stamps keep the bits of the
   plain formula. */
static inline double pos_stamp_fraction(double t0, double t, double t1) {
    const double d = t1 - t0;
    if (d - d == 0.0) return (t - t0) / d;   /* d finite (t - t0 <= d: finite too) */
    return (0.5 * t - 0.5 * t0) / (0.5 * t1 - 0.5 * t0);
}

/* -- the path of a stamped walk ------------------------------------------------------ */

/* One node of a stamped walk: its samples (n of them, ascending), or, when n
   is 0, its static transform. */
typedef struct pos_hop {
    const double* local;      /* static transform (n == 0) */
    const double* stamps;     /* n stamps, ascending */
    const double* tfs;        /* n transforms, 16 doubles each */
    const double* keys;       /* n interpolation keys, POS_KEY_WIDTH doubles each */
    Py_ssize_t n;
    Py_ssize_t cursor;        /* slot of the last look-up: a sorted series walks on */
    Py_ssize_t span_k;        /* the pair (span_k, span_k + 1) span is of, -1: none */
    double span[3];           /* pos_span_of that pair, reused while t stays in it */
    double oldest, newest;    /* the range the node holds (of the whole history) */
} pos_hop;

/* Where t falls in a hop (pos_hop_locate). */
enum {
    POS_AT_OUTSIDE = 0,       /* outside [oldest, newest] of what the hop holds */
    POS_AT_SAMPLE = 1,        /* *m: the sample at t, or the static transform */
    POS_AT_SPAN = 2           /* inside the pair (*k, *k + 1); hp->span is of it */
};

/* Find t in the hop's samples: forward from the cursor for sorted stamps
   (amortised O(1)), else a binary search; the cursor follows, and the span
   is computed when the pair changes. */
static inline int pos_hop_locate(pos_hop* hp, double t, int kind, const double** m,
                                 Py_ssize_t* kout) {
    Py_ssize_t k = hp->cursor;
    const double* s = hp->stamps;
    if (hp->n == 0) {
        *m = hp->local;
        return POS_AT_SAMPLE;
    }
    if (t < s[0] || t > s[hp->n - 1]) return POS_AT_OUTSIDE;
    /* k: the last slot with s[k] <= t */
    if (k < 0 || k >= hp->n || s[k] > t) {
        k = pos_stamps_upper(s, hp->n, t) - 1;
    } else {
        while (k + 1 < hp->n && s[k + 1] <= t) k += 1;
    }
    hp->cursor = k;
    if (s[k] == t) {
        *m = hp->tfs + 16 * k;
        return POS_AT_SAMPLE;
    }
    if (hp->span_k != k) {                  /* cached in the key (pos_history_respan) */
        memcpy(hp->span, hp->keys + POS_KEY_WIDTH * k + 4, 3 * sizeof(double));
        hp->span_k = k;
    }
    *kout = k;
    return POS_AT_SPAN;
}

/* The fraction of the way from stamp s[k] to s[k + 1] at which t lies
   (pos_stamp_fraction: safe where the difference of the stamps overflows). */
static inline double pos_hop_fraction(const double* s, Py_ssize_t k, double t) {
    return pos_stamp_fraction(s[k], t, s[k + 1]);
}

/* The hop's transform at t: a pointer to a sample or the static transform,
   or the interpolation written into scratch; NULL when t is outside
   [oldest, newest] of its samples (t compared with what the hop holds). */
static inline const double* pos_hop_at(pos_hop* hp, double t, int kind, double* scratch) {
    const double* m = NULL;
    Py_ssize_t k = 0;
    const int where = pos_hop_locate(hp, t, kind, &m, &k);
    if (where == POS_AT_OUTSIDE) return NULL;
    if (where == POS_AT_SAMPLE) return m;
    pos_interp_span(kind, hp->tfs + 16 * k, hp->tfs + 16 * (k + 1), hp->keys + POS_KEY_WIDTH * k,
                    hp->span, pos_hop_fraction(hp->stamps, k, t), scratch);
    return scratch;
}

/* Most stamps one pos_hop_block or pos_path_climb_block call takes. */
#define POS_HOP_BLOCK 64

/* pos_hop_at at n <= POS_HOP_BLOCK stamps t[0 .. n), in order: m[j] is the
   hop's transform at t[j] (a sample, the static transform, or the
   interpolation written into scratch + 16 j; scratch holds 16 *
   POS_HOP_BLOCK doubles), bit for bit what pos_hop_at gives.  The sines and
   cosines of the Rigid3 slerps are computed together (pos_sincos_n_simd on
   SIMD level simd).  Returns -1, or the first j whose stamp the hop holds
   no data at (m is then unspecified). */
static inline Py_ssize_t pos_hop_block(pos_hop* hp, const double* t, Py_ssize_t n, int kind,
                                       int simd, double* scratch, const double** m) {
    Py_ssize_t slot[POS_HOP_BLOCK];     /* the stamp of each slerp */
    Py_ssize_t pair[POS_HOP_BLOCK];     /* its pair of samples (k, k + 1) */
    double u[POS_HOP_BLOCK];            /* its fraction of the way */
    double v[3 * POS_HOP_BLOCK];        /* its rotation vector u * span */
    double ang[POS_HOP_BLOCK];          /* |v| */
    double half[POS_HOP_BLOCK], sn[POS_HOP_BLOCK], cs[POS_HOP_BLOCK];
    Py_ssize_t j, i, k = 0, ns = 0;
    for (j = 0; j < n; j++) {
        const int where = pos_hop_locate(hp, t[j], kind, m + j, &k);
        double frac;
        if (where == POS_AT_OUTSIDE) return j;
        if (where == POS_AT_SAMPLE) continue;
        m[j] = scratch + 16 * j;
        frac = pos_hop_fraction(hp->stamps, k, t[j]);
        if (kind != POS_RIGID3) {
            pos_interp_span(kind, hp->tfs + 16 * k, hp->tfs + 16 * (k + 1), hp->keys + POS_KEY_WIDTH * k,
                            hp->span, frac, scratch + 16 * j);
            continue;
        }
        slot[ns] = j;
        pair[ns] = k;
        u[ns] = frac;
        ang[ns] = pos_slerp_rotvec(hp->span, frac, v + 3 * ns);   /* the span of k */
        half[ns] = ang[ns] / 2;
        ns += 1;
    }
    pos_sincos_n_simd(half, sn, cs, (long)ns, simd);
    for (i = 0; i < ns; i++) {
        k = pair[i];
        pos_slerp_finish(hp->tfs + 16 * k, hp->tfs + 16 * (k + 1), hp->keys + POS_KEY_WIDTH * k, v + 3 * i,
                         ang[i], sn[i], cs[i], u[i], scratch + 16 * slot[i]);
    }
    return -1;
}

/* pos_path_climb at n <= POS_HOP_BLOCK stamps t[0 .. n): ma + 16 j and
   mb + 16 j are what pos_path_climb writes for t[j], bit for bit (the same
   products in the same order; the running products wait in ma and mb
   between hops).  scratch: 16 * POS_HOP_BLOCK doubles.
   POS_ERR_EXTRAPOLATION when a hop holds no data at a stamp (*failed = the
   hop, *failed_stamp = j); ma and mb are then unspecified. */
static inline int pos_path_climb_block(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb,
                                       const double* t, Py_ssize_t n, int kind, int simd,
                                       double* ma, double* mb, double* scratch,
                                       Py_ssize_t* failed, Py_ssize_t* failed_stamp) {
    const double* m[POS_HOP_BLOCK];
    double id[16];
    double* acc_out;
    pos_acc acc;
    Py_ssize_t i, j, side, lo, hi, bad;
    pos_walk_identity(id);
    for (side = 0; side < 2; side++) {
        lo = side == 0 ? 0 : na;
        hi = side == 0 ? na : na + nb;
        acc_out = side == 0 ? ma : mb;
        pos_acc_load(&acc, id);
        for (j = 0; j < n; j++) pos_acc_store(acc_out + 16 * j, &acc);
        for (i = lo; i < hi; i++) {
            bad = pos_hop_block(hops + i, t, n, kind, simd, scratch, m);
            if (bad >= 0) {
                *failed = i;
                *failed_stamp = bad;
                return POS_ERR_EXTRAPOLATION;
            }
            for (j = 0; j < n; j++) {
                pos_acc_load(&acc, acc_out + 16 * j);
                pos_acc_lmul(&acc, m[j]);
                pos_acc_store(acc_out + 16 * j, &acc);
            }
        }
    }
    return POS_OK;
}

/* The stamped walk at t over a path of na + nb hops: hops[0 .. na) from the
   source up (nearest first) and hops[na .. na + nb) from the destination up,
   both to their lowest common ancestor: ma = source -> ancestor, mb =
   destination -> ancestor.  POS_ERR_EXTRAPOLATION when a hop holds no data
   at t (*failed = its index); ma and mb are then unspecified. */
static inline int pos_path_climb(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb, double t,
                                 int kind, double* ma, double* mb, Py_ssize_t* failed) {
    double scratch[16];
    const double* m;
    pos_acc acc;
    Py_ssize_t i, side, lo, hi;
    for (side = 0; side < 2; side++) {
        lo = side == 0 ? 0 : na;
        hi = side == 0 ? na : na + nb;
        pos_walk_identity(scratch);
        pos_acc_load(&acc, scratch);
        for (i = lo; i < hi; i++) {
            m = pos_hop_at(hops + i, t, kind, scratch);
            if (m == NULL) {
                *failed = i;
                return POS_ERR_EXTRAPOLATION;
            }
            pos_acc_lmul(&acc, m);
        }
        pos_acc_store(side == 0 ? ma : mb, &acc);
    }
    return POS_OK;
}

/* "latest": the newest time at which every hop with samples has data, the
   smallest newest stamp; POS_ERR_EXTRAPOLATION when they share no time;
   *t untouched and *any = 0 when no hop has samples. */
static inline int pos_path_latest(const pos_hop* hops, Py_ssize_t n, double* t, int* any) {
    double newest = INFINITY, oldest = -INFINITY;
    Py_ssize_t i;
    *any = 0;
    for (i = 0; i < n; i++) {
        if (hops[i].n == 0) continue;
        *any = 1;
        if (hops[i].newest < newest) newest = hops[i].newest;
        if (hops[i].oldest > oldest) oldest = hops[i].oldest;
    }
    if (!*any) return POS_OK;
    if (newest < oldest) return POS_ERR_EXTRAPOLATION;
    *t = newest;
    return POS_OK;
}

/* -- a series of samples at once ------------------------------------------------------ */

/* The spans cached in the keys of samples first - 1 .. last (see
   pos_history_respan): after samples first .. last were appended. */
static inline void pos_history_respan_range(pos_history* h, Py_ssize_t first,
                                            Py_ssize_t last, int kind) {
    Py_ssize_t i;
    for (i = first - 1; i <= last; i++) pos_history_respan(h, i, kind);
}

/* The count samples the caller wrote into the reserved room (slots start + n
   .. start + n + count of stamps, tfs and keys (the first 4 doubles of each
   POS_KEY_WIDTH: pos_sample_key), after
   pos_history_reserve_n(h, count); stamps ascending strictly from after the
   newest, pos_series_appends) join the history: what count appending
   insertions would leave, pruning included (one prune: it is monotone in
   the newest stamp). */
static inline void pos_history_append_reserved(pos_history* h, Py_ssize_t count, int kind) {
    const Py_ssize_t first = h->n;
    h->n += count;
    pos_history_respan_range(h, first, h->n - 1, kind);
    pos_history_prune(h);
}

/* True when stamps[0 .. count) ascend strictly from after the newest
   sample held: a series that only appends. */
static inline int pos_series_appends(const pos_history* h, const double* stamps,
                                     Py_ssize_t count) {
    Py_ssize_t i;
    if (h->n > 0 && !(stamps[0] > h->stamps[h->start + h->n - 1])) return 0;
    for (i = 1; i < count; i++)
        if (!(stamps[i] > stamps[i - 1])) return 0;
    return 1;
}

/* Record the samples (stamps[i], tfs + 16 i), i < count (stamps finite,
   transforms checked), exactly as count calls of pos_history_insert in that
   order would: out of order, duplicates (a later one replaces) and pruning
   included.  *newest = the last i recorded as the newest (where == 1), -1
   when none: the node's present transform follows that sample, as set_tf
   makes it.  *recorded = the samples recorded (not refused as too old).
   keys, when not NULL, holds the pos_sample_key of each transform (4
   doubles each, computed by the caller while it checked them).
   Room is reserved first, so POS_ERR_NOMEM leaves the samples unchanged and
   nothing fails later. */
static inline int pos_history_insert_series(pos_history* h, const double* stamps,
                                            const double* tfs, const double* keys,
                                            Py_ssize_t count, int kind,
                                            Py_ssize_t* newest, Py_ssize_t* recorded) {
    Py_ssize_t i;
    int where = 0, rc = pos_history_reserve_n(h, count);
    *newest = -1;
    *recorded = 0;
    if (rc != POS_OK) return rc;
    if (count > 0 && pos_series_appends(h, stamps, count)) {
        /* Every sample is newer than the one before: each insertion would
           append and prune; pruning is monotone in the newest stamp, so one
           prune at the end drops exactly what the insertions would have. */
        const Py_ssize_t end = h->start + h->n;
        const Py_ssize_t first = h->n;
        memcpy(h->stamps + end, stamps, (size_t)count * sizeof(double));
        memcpy(h->tfs + 16 * end, tfs, (size_t)count * 16 * sizeof(double));
        for (i = 0; i < count; i++) {
            double* key = h->keys + POS_KEY_WIDTH * (end + i);
            if (keys != NULL) memcpy(key, keys + 4 * i, 4 * sizeof(double));
            else pos_sample_key(kind, tfs + 16 * i, key);
        }
        h->n += count;
        pos_history_respan_range(h, first, h->n - 1, kind);
        pos_history_prune(h);
        *newest = count - 1;
        *recorded = count;
        return POS_OK;
    }
    for (i = 0; i < count; i++) {
        rc = pos_history_insert(h, stamps[i], tfs + 16 * i, kind, &where);
        if (rc != POS_OK) return rc;      /* not reached: the room is reserved */
        if (where == 1) *newest = i;
        if (where >= 0) *recorded += 1;
    }
    return POS_OK;
}

#endif /* NINPOS_POS_HISTORY_H */
