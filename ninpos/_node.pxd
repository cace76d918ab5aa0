# cython: language_level=3
"""The backend node of a coordinate system and the walks over its tree.

A node stores its local transform (node -> parent, the pose of the node in its
parent) as a row-major ``double[16]``, a C pointer to its parent node (NULL when
its parent is the world), the lock flag with the cached node -> world
transform, a version stamp and the id of its traits.  The walks below touch no
Python object per hop.
"""

from libc.stdint cimport uint64_t

from ninpos._kernels cimport pos_acc  # noqa: F401  (its C block comes first)


# The node struct is defined in C (verbatim, like the kernels), so that the
# walk loops below, written in C to be compiled once per accumulator, can read
# it; the Cython declaration after it mirrors it field for field.
cdef extern from *:
    """
    #include <stdint.h>
    #include <string.h>
    typedef struct pos_node {
        double local[16];        /* node -> parent */
        double* cache;           /* node -> world, valid while locked */
        struct pos_node* parent; /* NULL: the parent is the world */
        uint64_t version;
        uint64_t depth_stamp;
        Py_ssize_t depth;
        int locked;
        int kind;
    } pos_node;

    /* Status codes of the walks: the values of POS_OK and POS_ERR_HOP_LIMIT
       in _kernels.pxd (checked when _node is imported). */
    #define POS_WALK_OK 0
    #define POS_WALK_ERR_HOP_LIMIT 1

    static inline void pos_walk_identity(double* m) {
        int i;
        for (i = 0; i < 16; i++) m[i] = 0.0;
        m[0] = m[5] = m[10] = m[15] = 1.0;
    }

    /* The walks (see node_walk_to and node_map in _node.pyx for what they
       compute), written once as bodies over an accumulator POS_A_T with
       POS_A_LOAD / POS_A_LMUL / POS_A_STORE, and compiled once per
       accumulator: *_base with pos_acc (SSE2 or scalar, any CPU) and *_avx
       with pos_acc4 inside functions compiled for AVX, so the per-hop product
       is inlined into a loop for the same target and the dispatch costs one
       branch per walk.  The accumulators live in registers, never in memory
       that might alias a node. */
    #define POS_WALK_TO_BODY                                                  \
        long hops;                                                            \
        POS_A_T acc;                                                          \
        *in_world = stop == NULL;                                             \
        if (n == stop) {                                                      \
            pos_walk_identity(out);                                           \
            return POS_WALK_OK;                                               \
        }                                                                     \
        /* The first step copies instead of composing with the identity. */  \
        if (n->locked) {                                                      \
            memcpy(out, n->cache, 16 * sizeof(double));                       \
            *in_world = 1;                                                    \
            return POS_WALK_OK;                                               \
        }                                                                     \
        if (hop_limit < 1) return POS_WALK_ERR_HOP_LIMIT;                     \
        POS_A_LOAD(&acc, n->local);                                           \
        hops = 1;                                                             \
        n = n->parent;                                                        \
        while (n != stop) {                                                   \
            if (n->locked) {                                                  \
                POS_A_LMUL(&acc, n->cache);                                   \
                *in_world = 1;                                                \
                break;                                                        \
            }                                                                 \
            if (hops >= hop_limit) return POS_WALK_ERR_HOP_LIMIT;             \
            hops += 1;                                                        \
            POS_A_LMUL(&acc, n->local);                                       \
            n = n->parent;                                                    \
        }                                                                     \
        POS_A_STORE(out, &acc);                                               \
        return POS_WALK_OK;

    /* One node climbed by one side of the map walk: multiply in its local
       transform, or its cache if locked (which ends the side in the world). */
    #define POS_CLIMB_BODY                                                    \
        if (s->in_world) return POS_WALK_OK;                                  \
        if (n->locked) {                                                      \
            POS_A_LMUL(&s->acc, n->cache);                                    \
            s->in_world = 1;                                                  \
            return POS_WALK_OK;                                               \
        }                                                                     \
        if (s->hops >= hop_limit) return POS_WALK_ERR_HOP_LIMIT;              \
        s->hops += 1;                                                         \
        POS_A_LMUL(&s->acc, n->local);                                        \
        return POS_WALK_OK;

    /* Both sides up to the lowest common ancestor (da, db: the depths of src
       and dst); ma = src -> ancestor, mb = dst -> ancestor, or both to the
       world when either side ended there.  ma and mb are unchanged after an
       error. */
    #define POS_MAP_BODY(SIDE_T, CLIMB, WALK_TO)                              \
        SIDE_T a, b;                                                          \
        double up[16];                                                        \
        int up_world;                                                         \
        int rc;                                                               \
        pos_walk_identity(up);                                                \
        POS_A_LOAD(&a.acc, up);                                               \
        POS_A_LOAD(&b.acc, up);                                               \
        a.hops = b.hops = 0;                                                  \
        a.in_world = b.in_world = 0;                                          \
        while (da > db) {                                                     \
            rc = CLIMB(&a, src, hop_limit);                                   \
            if (rc != POS_WALK_OK) return rc;                                 \
            src = src->parent;                                                \
            da -= 1;                                                          \
        }                                                                     \
        while (db > da) {                                                     \
            rc = CLIMB(&b, dst, hop_limit);                                   \
            if (rc != POS_WALK_OK) return rc;                                 \
            dst = dst->parent;                                                \
            db -= 1;                                                          \
        }                                                                     \
        while (src != dst) {                                                  \
            rc = CLIMB(&a, src, hop_limit);                                   \
            if (rc == POS_WALK_OK) rc = CLIMB(&b, dst, hop_limit);            \
            if (rc != POS_WALK_OK) return rc;                                 \
            src = src->parent;                                                \
            dst = dst->parent;                                                \
        }                                                                     \
        if (src == NULL) a.in_world = b.in_world = 1;                         \
        if (a.in_world != b.in_world) {                                       \
            rc = WALK_TO(src, NULL, hop_limit, up, &up_world);                \
            if (rc != POS_WALK_OK) return rc;                                 \
            if (a.in_world) POS_A_LMUL(&b.acc, up);                           \
            else POS_A_LMUL(&a.acc, up);                                      \
        }                                                                     \
        POS_A_STORE(ma, &a.acc);                                              \
        POS_A_STORE(mb, &b.acc);                                              \
        return POS_WALK_OK;

    #define POS_A_T pos_acc
    #define POS_A_LOAD pos_acc_load
    #define POS_A_LMUL pos_acc_lmul
    #define POS_A_STORE pos_acc_store
    typedef struct { pos_acc acc; long hops; int in_world; } pos_side_base;
    static inline int pos_walk_to_base(const pos_node* n, const pos_node* stop, long hop_limit,
                                double* out, int* in_world) {
        POS_WALK_TO_BODY
    }
    static inline int pos_climb_base(pos_side_base* s, const pos_node* n, long hop_limit) {
        POS_CLIMB_BODY
    }
    static inline int pos_map_climb_base(const pos_node* src, const pos_node* dst, Py_ssize_t da,
                                  Py_ssize_t db, long hop_limit, double* ma, double* mb) {
        POS_MAP_BODY(pos_side_base, pos_climb_base, pos_walk_to_base)
    }
    #undef POS_A_T
    #undef POS_A_LOAD
    #undef POS_A_LMUL
    #undef POS_A_STORE

    #if POS_HAVE_AVX_DISPATCH
    #define POS_A_T pos_acc4
    #define POS_A_LOAD pos_acc4_load
    #define POS_A_LMUL pos_acc4_lmul
    #define POS_A_STORE pos_acc4_store
    typedef struct { pos_acc4 acc; long hops; int in_world; } pos_side_avx;
    static inline POS_TARGET_AVX int pos_walk_to_avx(const pos_node* n, const pos_node* stop,
                                              long hop_limit, double* out, int* in_world) {
        POS_WALK_TO_BODY
    }
    static inline POS_TARGET_AVX int pos_climb_avx(pos_side_avx* s, const pos_node* n,
                                                   long hop_limit) {
        POS_CLIMB_BODY
    }
    static inline POS_TARGET_AVX int pos_map_climb_avx(const pos_node* src, const pos_node* dst,
                                                Py_ssize_t da, Py_ssize_t db, long hop_limit,
                                                double* ma, double* mb) {
        POS_MAP_BODY(pos_side_avx, pos_climb_avx, pos_walk_to_avx)
    }
    #undef POS_A_T
    #undef POS_A_LOAD
    #undef POS_A_LMUL
    #undef POS_A_STORE
    #else
    #define pos_walk_to_avx pos_walk_to_base
    #define pos_map_climb_avx pos_map_climb_base
    #endif
    """
    ctypedef struct pos_node:
        double local[16]      # node -> parent
        # node -> world, valid while ``locked`` (a double[16] allocated by the
        # first lock and freed with the node)
        double* cache
        pos_node* parent      # NULL: the parent is the world
        uint64_t version      # epoch stamp of the last mutation of this node
        uint64_t depth_stamp  # topology epoch at which ``depth`` was cached
        Py_ssize_t depth      # nodes from here up to the world, see node_depth
        int locked            # the cached flag: walks stop here while set
        int kind              # traits id (POS_RIGID3, ...)

    const int POS_WALK_OK
    const int POS_WALK_ERR_HOP_LIMIT
    int pos_walk_to_base(const pos_node* n, const pos_node* stop, long hop_limit,
                         double* out, bint* in_world) noexcept nogil
    int pos_walk_to_avx(const pos_node* n, const pos_node* stop, long hop_limit,
                        double* out, bint* in_world) noexcept nogil
    int pos_map_climb_base(const pos_node* src, const pos_node* dst, Py_ssize_t da,
                           Py_ssize_t db, long hop_limit, double* ma, double* mb) noexcept nogil
    int pos_map_climb_avx(const pos_node* src, const pos_node* dst, Py_ssize_t da,
                          Py_ssize_t db, long hop_limit, double* ma, double* mb) noexcept nogil


cdef class Node:
    """Owner of one ``pos_node``; keeps its parent node alive."""
    cdef pos_node c
    cdef Node parent      # invariant: c.parent == &parent.c (or NULL and None)
    cdef object name      # str or None


# The epoch counts mutations of every node: a node's ``version`` is the epoch
# value at its last mutation, so "nothing on this path changed since stamp s"
# is "every node's version <= s", and "nothing anywhere changed" is
# "pos_epoch() == s".
cdef uint64_t pos_epoch() noexcept nogil
cdef void node_touch(pos_node* n) noexcept nogil

# SIMD level of the walks and clouds: 0 portable, 1 AVX (see _node.pyx).
cdef int pos_simd_level() noexcept nogil

cdef Py_ssize_t node_depth(pos_node* n) noexcept nogil
cdef int node_walk_to(const pos_node* n, const pos_node* stop, long hop_limit,
                      double* out, bint* in_world) noexcept nogil
cdef int node_walk(const pos_node* n, long hop_limit, double* out) noexcept nogil
cdef int node_map(pos_node* src, pos_node* dst, int kind, long hop_limit,
                  double* out) noexcept nogil

cdef Node node_new(Node parent, int kind, const double* local, object name)
cdef Node node_clone(Node src)
cdef void node_attach(Node n, Node parent) noexcept
cdef int node_set_local(Node n, const double* local) except -1
cdef int node_set_parent(Node n, Node parent, bint keep_world) except -1
cdef int node_lock(pos_node* n, long hop_limit) noexcept nogil  # or POS_ERR_NOMEM
cdef void node_unlock(pos_node* n) noexcept nogil
