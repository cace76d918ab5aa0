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

/* Both sides up to the lowest common ancestor (see pos_walk.h); the outputs
   are unchanged after an error.

   The fast climb needs no look-up of the ancestor first (that look-up is a
   pointer chase of its own through every node, as long as the walk): the
   deeper side climbs alone to the other's depth, then both climb in one
   loop, a hop of each per turn (two independent chains of products, which
   the CPU overlaps), until they meet, at the ancestor.  A locked node on the
   way hands over to the general climb: the ancestor is looked up from
   there, and each side goes on up to it or to a lock (pos_walk_hop).  Each
   side's first hop is copied (pos_side_mul), so the products, and their
   bits, are those of the general climb.  The accumulators are plain locals,
   never zeroed or handed around whole, so that they stay in registers
   (spilled to the stack, every hop waited for a store and a load).  A side
   that makes no hop keeps the identity.

   mb != NULL: ma = src -> ancestor and mb = dst -> ancestor (any kind).
   mb == NULL (rigid kinds): ma = src -> dst = inv(mb) @ ma, the rigid
   inverse by transposition and the product computed here, with the
   operations and order of tf_invert_rigid and pos_compose (the same bits as
   the two steps; ma is written once, at the end). */
static inline POS_WALK_TARGET int POS_WALK_FN(pos_map_climb)(
        const pos_node* src, const pos_node* dst, Py_ssize_t da, Py_ssize_t db,
        long hop_limit, double* ma, double* mb) {
    const pos_node* lca;
    POS_WALK_ACC a, b;
    long ha = 0, hb = 0;              /* hops so far */
    int wa = 0, wb = 0;               /* the side ended in the world */
    int sa = 0, sb = 0;               /* the side made a hop */
    const double* m;
    double up[16];
    int up_world;
    int rc;
    POS_WALK_LOAD(&a, pos_walk_identity12);
    POS_WALK_LOAD(&b, pos_walk_identity12);
    while (da > db) {
        if (src->locked) goto general;
        if (ha >= hop_limit) return POS_ERR_HOP_LIMIT;
        POS_WALK_FN(pos_side_mul)(&a, &sa, src->local);
        ha += 1;
        da -= 1;
        src = src->parent;
    }
    while (db > da) {
        if (dst->locked) goto general;
        if (hb >= hop_limit) return POS_ERR_HOP_LIMIT;
        POS_WALK_FN(pos_side_mul)(&b, &sb, dst->local);
        hb += 1;
        db -= 1;
        dst = dst->parent;
    }
    /* Same depth: both sides are nodes until they meet (NULL: the world). */
    while (src != dst) {
        if (src->locked || dst->locked) goto general;
        if (ha >= hop_limit || hb >= hop_limit) return POS_ERR_HOP_LIMIT;
        POS_WALK_FN(pos_side_mul)(&a, &sa, src->local);
        POS_WALK_FN(pos_side_mul)(&b, &sb, dst->local);
        ha += 1;
        hb += 1;
        src = src->parent;
        dst = dst->parent;
    }
    lca = src;
    goto joined;
general:
    lca = pos_common_ancestor(src, da, dst, db);
    while (src != lca) {
        if ((m = pos_walk_hop(&src, lca, &ha, &wa, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
        POS_WALK_FN(pos_side_mul)(&a, &sa, m);
    }
    while (dst != lca) {
        if ((m = pos_walk_hop(&dst, lca, &hb, &wb, hop_limit)) == NULL) return POS_ERR_HOP_LIMIT;
        POS_WALK_FN(pos_side_mul)(&b, &sb, m);
    }
joined:
    if (lca == NULL) wa = wb = 1;
    if (wa != wb) {
        /* Only one side ended in the world: the ancestor's own walk to the
           world (with the same limit) joins them. */
        rc = POS_WALK_FN(pos_walk_to)(lca, NULL, hop_limit, up, &up_world);
        if (rc != POS_OK) return rc;
        if (wa) POS_WALK_FN(pos_side_mul)(&b, &sb, up);
        else POS_WALK_FN(pos_side_mul)(&a, &sa, up);
    }
    if (mb != NULL) {
        POS_WALK_STORE(ma, &a);
        POS_WALK_STORE(mb, &b);
        return POS_OK;
    }
    POS_WALK_STORE(up, &b);
    pos_invert_rigid(up, up);
    POS_WALK_LMUL(&a, up);
    POS_WALK_STORE(ma, &a);
    return POS_OK;
}

#undef POS_WALK_SUFFIX
#undef POS_WALK_TARGET
#undef POS_WALK_ACC
#undef POS_WALK_LOAD
#undef POS_WALK_LMUL
#undef POS_WALK_STORE
