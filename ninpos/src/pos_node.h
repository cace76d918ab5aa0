/* ninpos: the backend node of a coordinate system.
 *
 * A node stores its local transform (node -> parent, the pose of the node in
 * its parent) as a row-major double[16], a C pointer to its parent node (NULL
 * when its parent is the world), the lock flag with the cached node -> world
 * transform, a version stamp, the id of its traits and its history of
 * stamped samples (ninpos/src/pos_history.h).  Owned by
 * ninpos._node.Node (which keeps the parent node alive); declared field for
 * field for Cython in ninpos/_node.pxd.  Downstream code that must not depend
 * on this layout uses the opaque handle of ninpos/capi.pxd instead.
 */
#ifndef NINPOS_POS_NODE_H
#define NINPOS_POS_NODE_H

#include <Python.h>   /* Py_ssize_t (already included by every Cython module) */
#include <stdint.h>

/* Samples of the local transform over time (defined in pos_history.h). */
typedef struct pos_history pos_history;

typedef struct pos_node {
    double local[16];        /* node -> parent */
    double* cache;           /* node -> world, valid while locked (a double[16]
                                allocated by the first lock, freed with the node) */
    struct pos_node* parent; /* NULL: the parent is the world */
    uint64_t version;        /* epoch stamp of the last mutation of this node */
    uint64_t depth_stamp;    /* topology epoch at which depth was cached */
    Py_ssize_t depth;        /* nodes from here up to the world (node_depth) */
    int locked;              /* the cached flag: walks stop here while set */
    int kind;                /* traits id (enum pos_kind: POS_RIGID3, ...) */
    pos_history* history;    /* stamped samples of local, NULL: none ever
                                (allocated by the first set_tf or cache_time,
                                freed with the node) */
} pos_node;

#endif /* NINPOS_POS_NODE_H */
