/* ninpos: body of the walks, included only from pos_walk.h (once per
 * accumulator; no include guard on purpose).  Parameters, all #undef'd at the
 * end:
 *
 *   POS_WALK_SUFFIX   suffix of the function names (base, avx)
 *   POS_WALK_TARGET   function attribute (empty, or POS_TARGET_AVX)
 *   POS_WALK_ACC      accumulator type (pos_acc, pos_acc4)
 *   POS_WALK_LOAD     (acc*, const double* m)   acc = m
 *   POS_WALK_LMUL     (acc*, const double* a)   acc = a @ acc
 *   POS_WALK_STORE    (double* out, const acc*) out = acc, last row 0 0 0 1
 */
#ifndef NINPOS_POS_WALK_H
#error "include ninpos/src/pos_walk.h, not pos_walk_impl.h"
#endif

/* One side of the map walk. */
typedef struct {
    POS_WALK_ACC acc;   /* the product so far, valid once ``started`` */
    long hops;
    int in_world;
    int started;        /* 0: no hop yet (the side is the identity) */
} POS_WALK_FN(pos_side);

/* s = m @ s; the first matrix is copied, not composed with the identity. */
static inline POS_WALK_TARGET void POS_WALK_FN(pos_side_mul)(
        POS_WALK_FN(pos_side)* s, const double* m) {
    if (s->started) {
        POS_WALK_LMUL(&s->acc, m);
    } else {
        POS_WALK_LOAD(&s->acc, m);
        s->started = 1;
    }
}

/* out = the side's product (the identity when it made no hop). */
static inline POS_WALK_TARGET void POS_WALK_FN(pos_side_store)(
        double* out, const POS_WALK_FN(pos_side)* s) {
    if (s->started) POS_WALK_STORE(out, &s->acc);
    else pos_walk_identity(out);
}

static inline POS_WALK_TARGET int POS_WALK_FN(pos_walk_to)(
        const pos_node* n, const pos_node* stop, long hop_limit, double* out, int* in_world) {
    long hops;
    POS_WALK_ACC acc;
    *in_world = stop == NULL;
    if (n == stop) {
        pos_walk_identity(out);
        return POS_OK;
    }
    /* The first step copies instead of composing with the identity. */
    if (n->locked) {
        memcpy(out, n->cache, 16 * sizeof(double));
        *in_world = 1;
        return POS_OK;
    }
    if (hop_limit < 1) return POS_ERR_HOP_LIMIT;
    POS_WALK_LOAD(&acc, n->local);
    hops = 1;
    n = n->parent;
    while (n != stop) {
        if (n->locked) {
            POS_WALK_LMUL(&acc, n->cache);
            *in_world = 1;
            break;
        }
        if (hops >= hop_limit) return POS_ERR_HOP_LIMIT;
        hops += 1;
        POS_WALK_LMUL(&acc, n->local);
        n = n->parent;
    }
    POS_WALK_STORE(out, &acc);
    return POS_OK;
}

/* One node climbed by one side of the map walk: multiply in its local
   transform, or its cache if locked (which ends the side in the world). */
static inline POS_WALK_TARGET int POS_WALK_FN(pos_climb)(
        POS_WALK_FN(pos_side)* s, const pos_node* n, long hop_limit) {
    if (s->in_world) return POS_OK;
    if (n->locked) {
        POS_WALK_FN(pos_side_mul)(s, n->cache);
        s->in_world = 1;
        return POS_OK;
    }
    if (s->hops >= hop_limit) return POS_ERR_HOP_LIMIT;
    s->hops += 1;
    POS_WALK_FN(pos_side_mul)(s, n->local);
    return POS_OK;
}

/* Both sides up to the lowest common ancestor (see pos_walk.h); ma and mb
   are unchanged after an error.  The sides climb in one loop, one hop each
   per turn: two independent chains of products, which the CPU overlaps. */
static inline POS_WALK_TARGET int POS_WALK_FN(pos_map_climb)(
        const pos_node* src, const pos_node* dst, Py_ssize_t da, Py_ssize_t db,
        long hop_limit, double* ma, double* mb) {
    const pos_node* lca = pos_common_ancestor(src, da, dst, db);
    POS_WALK_FN(pos_side) a, b;
    double up[16];
    int up_world;
    int rc;
    /* All zero: no hop yet, and an accumulator the compiler can see is
       initialized (it is read only once ``started``). */
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    while (src != lca || dst != lca) {
        if (src != lca) {
            rc = POS_WALK_FN(pos_climb)(&a, src, hop_limit);
            if (rc != POS_OK) return rc;
            src = src->parent;
        }
        if (dst != lca) {
            rc = POS_WALK_FN(pos_climb)(&b, dst, hop_limit);
            if (rc != POS_OK) return rc;
            dst = dst->parent;
        }
    }
    if (lca == NULL) a.in_world = b.in_world = 1;
    if (a.in_world != b.in_world) {
        /* Only one side ended in the world: the ancestor's own walk to the
           world (with the same limit) joins them. */
        rc = POS_WALK_FN(pos_walk_to)(lca, NULL, hop_limit, up, &up_world);
        if (rc != POS_OK) return rc;
        /* Not ``mul(a.in_world ? &b : &a, up)``: a pointer to either side
           would keep both sides in memory instead of in registers. */
        if (a.in_world) POS_WALK_FN(pos_side_mul)(&b, up);
        else POS_WALK_FN(pos_side_mul)(&a, up);
    }
    POS_WALK_FN(pos_side_store)(ma, &a);
    POS_WALK_FN(pos_side_store)(mb, &b);
    return POS_OK;
}

#undef POS_WALK_SUFFIX
#undef POS_WALK_TARGET
#undef POS_WALK_ACC
#undef POS_WALK_LOAD
#undef POS_WALK_LMUL
#undef POS_WALK_STORE
