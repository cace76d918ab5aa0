/* The C limit of the benchmark tables: the same work as ninpos, in plain C.
 *
 * Compiled at benchmark time by benchmarks/limit.py
 * (gcc -O3 -march=native -fopenmp -shared -fPIC) and called through ctypes,
 * so that every figure is timed by the suite's one timer, taking turns with
 * ninpos and its peers on the same data.  Each entry point repeats its work
 * `reps` times inside one call, so the Python call is not what is measured;
 * a compiler barrier after each repeat keeps the work from being hoisted or
 * dropped.
 *
 * What it does, and why it is a floor:
 * - frames are rigid 3x4 rows [R | t] in one contiguous array, linked by
 *   parent pointers (the pointer chase stays, the allocator's scatter does
 *   not);
 * - a walk composes acc = parent @ acc up to the root, one 256-bit register
 *   a row with AVX2 and FMA when the compiler targets both (-march=native on
 *   this CPU), else the scalar loop the compiler makes of it;
 * - a map walks both sides in lockstep (two independent chains in flight)
 *   and inverts the rigid result of one side by transposition;
 * - a refresh of every world pose reads each node's parent pose from the
 *   output array, in index (topological) order;
 * - a point map is the plain affine loop, vectorised by the compiler, with
 *   no check of its input; memcpy of the same bytes is the bandwidth floor.
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LIM_SIMD 1
#else
#define LIM_SIMD 0
#endif

#define LIM_BARRIER() __asm__ volatile("" ::: "memory")

typedef struct lim_node {
    double m[12];                  /* local pose: rows of [R | t], row-major */
    const struct lim_node *parent; /* NULL at a root (a child of the world) */
} lim_node;

/* 1 when the walks run on AVX2+FMA rows, 0 for the scalar loop. */
int lim_simd(void) { return LIM_SIMD; }

/* n nodes from n row-major 4x4 locals; parents[i] is an index < n or -1.
 * NULL when out of memory.  Free with lim_free. */
lim_node *lim_nodes_new(const double *tfs, const long *parents, long n) {
    lim_node *nodes = malloc((size_t)(n > 0 ? n : 1) * sizeof(lim_node));
    if (nodes == NULL) return NULL;
    for (long i = 0; i < n; i++) {
        memcpy(nodes[i].m, tfs + 16 * i, 12 * sizeof(double));
        nodes[i].parent = parents[i] >= 0 ? &nodes[parents[i]] : NULL;
    }
    return nodes;
}

void lim_free(void *p) { free(p); }

static void store44(const double *rows, double *out) {
    memcpy(out, rows, 12 * sizeof(double));
    out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
}

#if LIM_SIMD
/* r = A @ r for 3x4 rows: row i is A[i0] r0 + A[i1] r1 + A[i2] r2 + A[i3] e3;
 * the e3 term does not depend on r, so a hop is 3 FMAs of latency. */
static inline void hop(const double *A, __m256d r[3]) {
    const __m256d e3 = _mm256_set_pd(1.0, 0.0, 0.0, 0.0);
    __m256d s[3];
    for (int i = 0; i < 3; i++) {
        __m256d c = _mm256_mul_pd(_mm256_broadcast_sd(A + 4 * i + 3), e3);
        c = _mm256_fmadd_pd(_mm256_broadcast_sd(A + 4 * i), r[0], c);
        c = _mm256_fmadd_pd(_mm256_broadcast_sd(A + 4 * i + 1), r[1], c);
        s[i] = _mm256_fmadd_pd(_mm256_broadcast_sd(A + 4 * i + 2), r[2], c);
    }
    r[0] = s[0]; r[1] = s[1]; r[2] = s[2];
}

typedef struct { __m256d r[3]; } acc_t;   /* an accumulated pose, 3 rows */
static inline void acc_load(acc_t *a, const double *m) {
    for (int i = 0; i < 3; i++) a->r[i] = _mm256_loadu_pd(m + 4 * i);
}
static inline void acc_store(const acc_t *a, double *m) {
    for (int i = 0; i < 3; i++) _mm256_storeu_pd(m + 4 * i, a->r[i]);
}
#define ACC_HOP(a, A) hop((A), (a)->r)
#else
/* r = A @ r for 3x4 rows, scalar. */
static inline void hop(const double *A, double r[12]) {
    double s[12];
    for (int i = 0; i < 3; i++) {
        const double x = A[4 * i], y = A[4 * i + 1], z = A[4 * i + 2];
        for (int j = 0; j < 4; j++)
            s[4 * i + j] = x * r[j] + y * r[4 + j] + z * r[8 + j];
        s[4 * i + 3] += A[4 * i + 3];
    }
    memcpy(r, s, sizeof s);
}

typedef struct { double r[12]; } acc_t;   /* an accumulated pose, 3 rows */
static inline void acc_load(acc_t *a, const double *m) { memcpy(a->r, m, sizeof a->r); }
static inline void acc_store(const acc_t *a, double *m) { memcpy(m, a->r, sizeof a->r); }
#define ACC_HOP(a, A) hop((A), (a)->r)
#endif

/* The pose of `leaf` in the world (4x4 rows into out16). */
static inline void walk(const lim_node *leaf, double *out16) {
    acc_t a;
    double rows[12];
    acc_load(&a, leaf->m);
    for (const lim_node *p = leaf->parent; p != NULL; p = p->parent) ACC_HOP(&a, p->m);
    acc_store(&a, rows);
    store44(rows, out16);
}

/* tf_to_WCS: the walk of nodes[leaf], reps times. */
void lim_walk(const lim_node *nodes, long leaf, long reps, double *out16) {
    for (long k = 0; k < reps; k++) {
        walk(&nodes[leaf], out16);
        LIM_BARRIER();
    }
}

/* move then query: set nodes[moved]'s local to one of two poses (4x4 rows,
 * in turn), then walk nodes[leaf]; reps times. */
void lim_move_walk(lim_node *nodes, long moved, const double *poses2, long leaf, long reps,
                   double *out16) {
    for (long k = 0; k < reps; k++) {
        memcpy(nodes[moved].m, poses2 + 16 * (k & 1), 12 * sizeof(double));
        LIM_BARRIER();
        walk(&nodes[leaf], out16);
        LIM_BARRIER();
    }
}

/* out = inv(wb) @ wa for rigid 3x4 rows (inverse by transposition). */
static void rigid_inv_mul(const double *wa, const double *wb, double *out16) {
    double inv[12], rows[12];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) inv[4 * r + c] = wb[4 * c + r];
        inv[4 * r + 3] = -(wb[r] * wb[3] + wb[4 + r] * wb[7] + wb[8 + r] * wb[11]);
    }
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 4; c++)
            rows[4 * r + c] = inv[4 * r] * wa[c] + inv[4 * r + 1] * wa[4 + c]
                              + inv[4 * r + 2] * wa[8 + c];
        rows[4 * r + 3] += inv[4 * r + 3];
    }
    store44(rows, out16);
}

/* mapCS(a, b).tf, the pose of a in b, for two nodes at the same depth: both
 * sides walk in lockstep up to their common ancestor, whose own pose
 * cancels; then inv(b side) @ (a side).  reps times. */
void lim_map(const lim_node *nodes, long ia, long ib, long reps, double *out16) {
    for (long k = 0; k < reps; k++) {
        const lim_node *pa = &nodes[ia], *pb = &nodes[ib];
        double wa[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, wb[12];
        memcpy(wb, wa, sizeof wb);
        if (pa != pb) {
            acc_t a, b;
            acc_load(&a, pa->m);
            acc_load(&b, pb->m);
            for (pa = pa->parent, pb = pb->parent; pa != pb; pa = pa->parent, pb = pb->parent) {
                ACC_HOP(&a, pa->m);
                ACC_HOP(&b, pb->m);
            }
            acc_store(&a, wa);
            acc_store(&b, wb);
        }
        rigid_inv_mul(wa, wb, out16);
        LIM_BARRIER();
    }
}

/* Every world pose of n nodes in index order (a parent before its
 * children): out[i] = out[parent[i]] @ local[i], 4x4 rows; reps times. */
void lim_refresh(const lim_node *nodes, const long *parents, long n, long reps, double *out) {
    for (long k = 0; k < reps; k++) {
        for (long i = 0; i < n; i++) {
            double *w = out + 16 * i;
            if (parents[i] < 0) {
                store44(nodes[i].m, w);
                continue;
            }
            acc_t a;
            double rows[12];
            acc_load(&a, nodes[i].m);
            ACC_HOP(&a, out + 16 * parents[i]);
            acc_store(&a, rows);
            store44(rows, w);
        }
        LIM_BARRIER();
    }
}

/* Map n float64 points (x, y, z rows) by the 3x4 rows a12; reps times. */
void lim_points_f64(const double *a12, const double *in, double *out, long n, long reps) {
    const double a0 = a12[0], a1 = a12[1], a2 = a12[2], a3 = a12[3];
    const double b0 = a12[4], b1 = a12[5], b2 = a12[6], b3 = a12[7];
    const double c0 = a12[8], c1 = a12[9], c2 = a12[10], c3 = a12[11];
    for (long k = 0; k < reps; k++) {
        for (long i = 0; i < n; i++) {
            const double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
            out[3 * i] = a0 * x + a1 * y + a2 * z + a3;
            out[3 * i + 1] = b0 * x + b1 * y + b2 * z + b3;
            out[3 * i + 2] = c0 * x + c1 * y + c2 * z + c3;
        }
        LIM_BARRIER();
    }
}

/* The same for float32 points, in float32 arithmetic. */
void lim_points_f32(const double *a12, const float *in, float *out, long n, long reps) {
    const float a0 = (float)a12[0], a1 = (float)a12[1], a2 = (float)a12[2], a3 = (float)a12[3];
    const float b0 = (float)a12[4], b1 = (float)a12[5], b2 = (float)a12[6], b3 = (float)a12[7];
    const float c0 = (float)a12[8], c1 = (float)a12[9], c2 = (float)a12[10];
    const float c3 = (float)a12[11];
    for (long k = 0; k < reps; k++) {
        for (long i = 0; i < n; i++) {
            const float x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
            out[3 * i] = a0 * x + a1 * y + a2 * z + a3;
            out[3 * i + 1] = b0 * x + b1 * y + b2 * z + b3;
            out[3 * i + 2] = c0 * x + c1 * y + c2 * z + c3;
        }
        LIM_BARRIER();
    }
}

/* memcpy of nbytes, reps times: the bandwidth floor of a point map. */
void lim_copy(const void *in, void *out, long nbytes, long reps) {
    for (long k = 0; k < reps; k++) {
        memcpy(out, in, (size_t)nbytes);
        LIM_BARRIER();
    }
}
