# cython: language_level=3
"""The backend node of a coordinate system and the walks over its tree.

A node stores its local transform (node -> parent, the pose of the node in its
parent) as a row-major ``double[16]``, a C pointer to its parent node (NULL when
its parent is the world), the lock flag with the cached node -> world
transform, a version stamp and the id of its traits.  The walks below touch no
Python object per hop.
"""

from libc.stdint cimport uint64_t


# The node struct is defined in C (ninpos/src/pos_node.h), so that the walk
# loops, written in C (ninpos/src/pos_walk.h, declared in _node.pyx), can
# read it; this declaration mirrors it field for field.
cdef extern from "ninpos/src/pos_node.h":
    # Defined in ninpos/src/pos_history.h (included below).
    ctypedef struct pos_history:
        double* stamps        # cap slots; samples in [start, start + n), ascending
        double* tfs           # cap transforms of 16 doubles, slot for slot
        double* keys          # cap interpolation keys of POS_KEY_WIDTH doubles
        Py_ssize_t start      # slot of the oldest sample
        Py_ssize_t n          # samples held
        Py_ssize_t cap        # slots allocated
        double cache_time     # seconds kept behind the newest sample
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
        # stamped samples of ``local``, NULL: none ever (allocated by the
        # first set_tf or cache_time, freed with the node)
        pos_history* history


# The history of a node and the stamped walk, in C (ninpos/src/pos_history.h).
cdef extern from "ninpos/src/pos_history.h":
    const double POS_HISTORY_DEFAULT_CACHE_TIME
    # doubles a sample's key takes (its quaternion, the span to the next one)
    const Py_ssize_t POS_KEY_WIDTH
    ctypedef struct pos_hop:
        const double* local   # static transform (n == 0)
        const double* stamps  # n stamps, ascending
        const double* tfs     # n transforms
        const double* keys    # n interpolation keys
        Py_ssize_t n
        Py_ssize_t cursor     # slot of the last look-up
        Py_ssize_t span_k     # the pair of samples ``span`` is of (-1: none)
        double span[3]
        double oldest         # the range the node holds
        double newest
    pos_history* pos_history_new(double cache_time) noexcept nogil
    void pos_history_free(pos_history* h) noexcept nogil
    pos_history* pos_history_copy(const pos_history* src) noexcept nogil
    void pos_history_prune(pos_history* h) noexcept nogil
    void pos_history_clear(pos_history* h) noexcept nogil
    int pos_history_insert(pos_history* h, double t, const double* tf, int kind,
                           int* where) noexcept nogil
    void pos_sample_key(int kind, const double* tf, double* key) noexcept nogil
    int pos_history_reserve_n(pos_history* h, Py_ssize_t extra) noexcept nogil
    int pos_series_appends(const pos_history* h, const double* stamps,
                           Py_ssize_t count) noexcept nogil
    void pos_history_append_reserved(pos_history* h, Py_ssize_t count, int kind) noexcept nogil
    int pos_history_insert_series(pos_history* h, const double* stamps, const double* tfs,
                                  const double* keys, Py_ssize_t count, int kind,
                                  Py_ssize_t* newest, Py_ssize_t* recorded) noexcept nogil
    Py_ssize_t pos_stamps_upper(const double* s, Py_ssize_t n, double t) noexcept nogil
    const double* pos_hop_at(pos_hop* hp, double t, int kind, double* scratch) noexcept nogil
    int pos_path_climb(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb, double t, int kind,
                       double* ma, double* mb, Py_ssize_t* failed) noexcept nogil
    int pos_path_latest(const pos_hop* hops, Py_ssize_t n, double* t, int* any) noexcept nogil
    # pos_path_climb at up to POS_HOP_BLOCK stamps at once, bit for bit
    const Py_ssize_t POS_HOP_BLOCK
    int pos_path_climb_block(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb, const double* t,
                             Py_ssize_t n, int kind, int simd, double* ma, double* mb,
                             double* scratch, Py_ssize_t* failed,
                             Py_ssize_t* failed_stamp) noexcept nogil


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
# Re-parentings anywhere (every node_attach), counted: a registry that saw
# the same count saw every parent as it is (ninpos/_registry.pyx).
cdef uint64_t node_reparents() noexcept nogil
cdef void node_touch(pos_node* n) noexcept nogil

# SIMD level of the walks and clouds: 0 portable, 1 AVX (see _node.pyx).
cdef int pos_simd_level() noexcept nogil

cdef Py_ssize_t node_depth(pos_node* n) noexcept nogil

# The lowest common ancestor of a and b given their depths (NULL: the world):
# the one climb that the map walk and the Bridge's path recording share.
cdef extern from "ninpos/src/pos_walk.h":
    const pos_node* pos_common_ancestor(const pos_node* a, Py_ssize_t da,
                                        const pos_node* b, Py_ssize_t db) noexcept nogil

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
# Histories: samples of a node's local transform (see _node.pyx).
cdef pos_history* node_history(Node n) except NULL
cdef int node_copy_history(Node dst, Node src) except -1
cdef int node_path(const pos_node* src, const pos_node* dst, long hop_limit, pos_hop* buf,
                   Py_ssize_t bufn, pos_hop** hops, Py_ssize_t* na,
                   Py_ssize_t* nb) noexcept nogil
cdef int node_tf_at(const pos_node* n, double t, double* out) noexcept nogil
cdef int node_map_at(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb, double t, int kind,
                     double* out, Py_ssize_t* failed) noexcept nogil
cdef int node_lock(pos_node* n, long hop_limit) noexcept nogil  # or POS_ERR_NOMEM
cdef void node_unlock(pos_node* n) noexcept nogil
