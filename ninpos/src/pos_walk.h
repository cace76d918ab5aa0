/* ninpos: the walks over the node tree, one copy per accumulator.
 *
 * The walk functions are written once, in pos_walk_impl.h, over an
 * accumulator type and its load / left-multiply / store functions, and
 * compiled twice from here:
 *
 *   *_base  with pos_acc (SSE2 or scalar pairs, any CPU);
 *   *_avx   with pos_acc4, inside functions compiled for AVX, so that the
 *           per-hop product is inlined into a loop for the same target and
 *           the dispatch (in ninpos/_node.pyx) costs one branch per walk.
 *
 * Where the AVX dispatch is not compiled, the *_avx names are the *_base
 * functions.  Both copies give the same bits (see pos_acc.h).  The
 * accumulators live in registers, never in memory that might alias a node.
 * The walks return POS_OK or POS_ERR_HOP_LIMIT (pos_status.h).
 *
 *   pos_walk_to_X(n, stop, hop_limit, out, in_world)
 *       out = transform from n to its ancestor stop (NULL: the world); a
 *       locked node ends the walk at its cached world transform, and
 *       *in_world then says that out maps to the world, not to stop.
 *   pos_map_climb_X(src, dst, da, db, hop_limit, ma, mb)
 *       both sides up to the lowest common ancestor (da, db: the depths of
 *       src and dst): ma = src -> ancestor, mb = dst -> ancestor, or both to
 *       the world when either side ended there; with mb NULL (rigid kinds
 *       only), ma = src -> dst itself, inverse and product included.
 *
 * Each node whose local transform is multiplied in is one hop; a walk that
 * would need more than hop_limit hops returns POS_ERR_HOP_LIMIT.  Both walks
 * take their hops through pos_walk_hop, the one statement of that rule and
 * of what a lock does, except the map walk's first climb: while neither side
 * meets a lock it only counts hops against the limit (a lock sends it to the
 * general climb, through pos_walk_hop).  Outputs
 * are unchanged after an error.  Declared for Cython in ninpos/_node.pyx.
 */
#ifndef NINPOS_POS_WALK_H
#define NINPOS_POS_WALK_H

#include <string.h>

#include "pos_status.h"
#include "pos_acc.h"
#include "pos_node.h"

static inline void pos_walk_identity(double* m) {
    int i;
    for (i = 0; i < 16; i++) m[i] = 0.0;
    m[0] = m[5] = m[10] = m[15] = 1.0;
}

/* The top 3x4 of the identity: what a side that makes no hop holds. */
static const double pos_walk_identity12[12] = {1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                                               0.0, 0.0, 1.0, 0.0};

/* The lowest common ancestor of a and b (NULL: the world), da and db their
   depths: the deeper side climbs to the other's depth, then both climb until
   they meet.  Pointers only, no hop limit (finding the ancestor is not a
   walk).  The map walk and the Bridge's path recording both start here. */
static inline const pos_node* pos_common_ancestor(const pos_node* a, Py_ssize_t da,
                                                  const pos_node* b, Py_ssize_t db) {
    while (da > db) { a = a->parent; da -= 1; }
    while (db > da) { b = b->parent; db -= 1; }
    while (a != b) { a = a->parent; b = b->parent; }
    return a;
}

/* One hop of a walk, at *n below its end stop: returns the node's local
   transform and climbs *n to its parent, or, for a locked node, returns its
   cache, which ends the walk in the world (*in_world = 1, *n = stop: nothing
   is left to climb).  NULL when the walk would need more than hop_limit
   hops.  *hops counts the hops so far. */
static inline const double* pos_walk_hop(const pos_node** n, const pos_node* stop,
                                         long* hops, int* in_world, long hop_limit) {
    const pos_node* p = *n;
    if (p->locked) {
        *in_world = 1;
        *n = stop;
        return p->cache;
    }
    if (*hops >= hop_limit) return NULL;
    *hops += 1;
    *n = p->parent;
    return p->local;
}

#define POS_WALK_CAT2(a, b) a##_##b
#define POS_WALK_CAT(a, b) POS_WALK_CAT2(a, b)
/* POS_WALK_FN(pos_walk_to) is pos_walk_to_base or pos_walk_to_avx. */
#define POS_WALK_FN(name) POS_WALK_CAT(name, POS_WALK_SUFFIX)

#define POS_WALK_SUFFIX base
#define POS_WALK_TARGET
#define POS_WALK_ACC pos_acc
#define POS_WALK_LOAD pos_acc_load
#define POS_WALK_LMUL pos_acc_lmul
#define POS_WALK_STORE pos_acc_store
#include "pos_walk_impl.h"

#if POS_HAVE_AVX_DISPATCH
#define POS_WALK_SUFFIX avx
#define POS_WALK_TARGET POS_TARGET_AVX
#define POS_WALK_ACC pos_acc4
#define POS_WALK_LOAD pos_acc4_load
#define POS_WALK_LMUL pos_acc4_lmul
#define POS_WALK_STORE pos_acc4_store
#include "pos_walk_impl.h"
#else
#define pos_walk_to_avx pos_walk_to_base
#define pos_map_climb_avx pos_map_climb_base
#endif

#endif /* NINPOS_POS_WALK_H */
