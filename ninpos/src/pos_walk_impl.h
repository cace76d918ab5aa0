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

/* acc = m @ acc, or acc = m for a side that has made no hop yet (the first
   matrix is copied, not composed with the identity). */
static inline POS_WALK_TARGET void POS_WALK_FN(pos_side_mul)(
        POS_WALK_ACC* acc, int* started, const double* m) {
    if (*started) {
        POS_WALK_LMUL(acc, m);
    } else {
        POS_WALK_LOAD(acc, m);
        *started = 1;
    }
}

/* out = n -> stop (see pos_walk.h). */
static inline POS_WALK_TARGET int POS_WALK_FN(pos_walk_to)(
        const pos_node* n, const pos_node* stop, long hop_limit, double* out, int* in_world) {
    long hops = 0;
    const double* m;
    POS_WALK_ACC acc;
    *in_world = stop == NULL;
    if (n == stop) {
        pos_walk_identity(out);
        return POS_OK;
    }
    if ((m = pos_walk_hop(&n, stop, &hops, in_world, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
    POS_WALK_LOAD(&acc, m);
    while (n != stop) {
        if ((m = pos_walk_hop(&n, stop, &hops, in_world, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
        POS_WALK_LMUL(&acc, m);
    }
    POS_WALK_STORE(out, &acc);
    return POS_OK;
}

/* Both sides up to the lowest common ancestor (see pos_walk.h); ma and mb
   are unchanged after an error.  Each side's first hop is copied, then the
   sides climb in one loop, one hop each per turn: two independent chains of
   products, which the CPU overlaps.  The accumulators are plain locals, so
   that they stay in registers (in a struct handed around by pointer, they
   went to memory, and every hop waited for a store and a load). */
static inline POS_WALK_TARGET int POS_WALK_FN(pos_map_climb)(
        const pos_node* src, const pos_node* dst, Py_ssize_t da, Py_ssize_t db,
        long hop_limit, double* ma, double* mb) {
    const pos_node* lca = pos_common_ancestor(src, da, dst, db);
    POS_WALK_ACC a, b;
    long ha = 0, hb = 0;              /* hops so far */
    int wa = 0, wb = 0;               /* the side ended in the world */
    int sa = src != lca, sb = dst != lca;   /* the side makes a hop */
    const double* m;
    double up[16];
    int up_world;
    int rc;
    /* Read only once the side made a hop; zeroed so that the compiler sees
       them initialized. */
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    if (sa) {
        if ((m = pos_walk_hop(&src, lca, &ha, &wa, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
        POS_WALK_LOAD(&a, m);
    }
    if (sb) {
        if ((m = pos_walk_hop(&dst, lca, &hb, &wb, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
        POS_WALK_LOAD(&b, m);
    }
    while (src != lca || dst != lca) {
        if (src != lca) {
            if ((m = pos_walk_hop(&src, lca, &ha, &wa, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
            POS_WALK_LMUL(&a, m);
        }
        if (dst != lca) {
            if ((m = pos_walk_hop(&dst, lca, &hb, &wb, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
            POS_WALK_LMUL(&b, m);
        }
    }
    if (lca == NULL) wa = wb = 1;
    if (wa != wb) {
        /* Only one side ended in the world: the ancestor's own walk to the
           world (with the same limit) joins them. */
        rc = POS_WALK_FN(pos_walk_to)(lca, NULL, hop_limit, up, &up_world);
        if (rc != POS_OK) return rc;
        if (wa) POS_WALK_FN(pos_side_mul)(&b, &sb, up);
        else POS_WALK_FN(pos_side_mul)(&a, &sa, up);
    }
    if (sa) POS_WALK_STORE(ma, &a);
    else pos_walk_identity(ma);
    if (sb) POS_WALK_STORE(mb, &b);
    else pos_walk_identity(mb);
    return POS_OK;
}

#undef POS_WALK_SUFFIX
#undef POS_WALK_TARGET
#undef POS_WALK_ACC
#undef POS_WALK_LOAD
#undef POS_WALK_LMUL
#undef POS_WALK_STORE
