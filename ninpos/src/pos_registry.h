/* ninpos: the C side of a registry of named frames (ninpos._registry).
 *
 * A registry keeps one pos_slot per frame it ever registered, in
 * registration order (dead slots are compacted away now and then, keeping
 * that order).  The slots hold the structure: each frame's node, its parent
 * slot, and its children as a doubly linked list, so that adding,
 * re-parenting and removing a frame are O(1) and listing a frame's children
 * is O(children).  A model's moving joints are pos_joint rows.  The pass
 * over a registry (world poses of every frame) reads a plan: the positions
 * in parents-first order (pos_plan), rebuilt only when the structure
 * changed.  Declared for Cython in ninpos/_registry.pxd.
 */
#ifndef NINPOS_POS_REGISTRY_H
#define NINPOS_POS_REGISTRY_H

#include <Python.h>   /* Py_ssize_t */

#include "pos_acc.h"
#include "pos_node.h"

/* pos_slot.flags */
enum {
    POS_SLOT_LIVE = 1,         /* a registered frame (else a dead slot) */
    POS_SLOT_UNCONNECTED = 2   /* made by Frames.set as an unknown parent */
};

typedef struct pos_slot {
    pos_node* node;            /* the frame's node; NULL: a WCS handle (the
                                  root of a plain Frames) or a dead slot */
    const pos_node* up;        /* node->parent as last recorded: a frame
                                  re-parented behind the registry's back (a
                                  direct Coordsys.set_parent) differs */
    Py_ssize_t parent;         /* parent slot; -1: the root, or a frame whose
                                  parent node is not registered */
    Py_ssize_t first_kid;      /* children: first slot, -1: none */
    Py_ssize_t next_kid;       /* next sibling slot, -1: last */
    Py_ssize_t prev_kid;       /* previous sibling slot, -1: first */
    Py_ssize_t jrow;           /* row of the joint that moves it, -1: none */
    int flags;                 /* POS_SLOT_LIVE | POS_SLOT_UNCONNECTED */
} pos_slot;

/* One position of the pass, parents before children. */
typedef struct pos_plan {
    pos_node* node;            /* the slot's node and its recorded parent, */
    const pos_node* up;        /*   copied so that a pass reads one array */
    Py_ssize_t slot;           /* the slot at this position */
    Py_ssize_t ppos;           /* position of the parent whose world pose it
                                  composes with; -1: a root of the pass (its
                                  parent is the world, a WCS handle, or a node
                                  outside the registry, walked in full) */
} pos_plan;

/* pos_joint.type: how joint values become a motion (in the joint frame). */
enum {
    POS_JOINT_REVOLUTE = 0,    /* revolute and continuous: about the axis */
    POS_JOINT_PRISMATIC = 1,   /* along the axis */
    POS_JOINT_FREE = 2,        /* 7 values x y z qx qy qz qw: [R(q) | t]
                                  (Pinocchio's JointModelFreeFlyer) */
    POS_JOINT_PLANAR = 3,      /* 3 values x y theta: [Rz(theta) | (x, y, 0)]
                                  (Pinocchio's JointModelPlanar) */
    POS_JOINT_BALL = 4         /* 4 values qx qy qz qw: [R(q) | 0] */
};

typedef struct pos_joint {
    double origin[16];         /* joint frame in the parent link */
    double axis[3];            /* unit axis in the joint frame (revolute,
                                  prismatic) */
    double mult;               /* value = mult * q[qi] + offset: 1 and 0 for */
    double offset;             /*   an actuated joint, a mimic's otherwise
                                  (revolute, prismatic only) */
    Py_ssize_t qi;             /* the first entry of q it reads */
    Py_ssize_t nqv;            /* how many entries it reads from qi: 1, or 7
                                  (free), 3 (planar), 4 (ball); quaternions
                                  are normalised when read */
    Py_ssize_t vi;             /* its first velocity coordinate: the first
                                  Jacobian column it fills (a mimic: its
                                  driver's) */
    Py_ssize_t nvv;            /* velocity coordinates from vi: 1, or 6
                                  (free: v, w in the joint's own frame), 3
                                  (planar: vx, vy, wz; ball: w), as
                                  Pinocchio's */
    Py_ssize_t slot;           /* registry slot of the child link it moves */
    int type;                  /* POS_JOINT_* */
    int actuated;              /* 1: q[qi .. qi + nqv] are this joint's own
                                  values (not a mimic's): the present q
                                  follows its link */
} pos_joint;

/* Nodes live wherever Python allocated them: the pass over a registry asks
   for a node's lines a few nodes ahead, so the misses overlap. */
#if defined(__GNUC__) || defined(__clang__)
#define POS_PREFETCH_NODE(p) do { const char* q_ = (const char*)(p); \
    __builtin_prefetch(q_); __builtin_prefetch(q_ + 64); \
    __builtin_prefetch(q_ + 128); } while (0)
#else
#define POS_PREFETCH_NODE(p) ((void)0)
#endif

/* The registry's kernels are SSE2 (the x86-64 baseline).  After AVX code
   (the library's AVX walks, libm's FMA sincos, NumPy's kernels) leaves the
   upper halves of the ymm registers dirty, every legacy SSE instruction
   waits on them: measured, the pass over Talos's 60 links took 2.3 us
   instead of 0.7.  pos_zeroupper() (vzeroupper, on CPUs with AVX) at the
   entry of each pass and after each sincos clears that state. */
#if POS_HAVE_AVX_DISPATCH
#include <immintrin.h>
static inline POS_TARGET_AVX void pos_zeroupper_avx(void) { _mm256_zeroupper(); }
static int pos_zeroupper_level = -1;
static inline void pos_zeroupper(void) {
    if (pos_zeroupper_level < 0) pos_zeroupper_level = pos_cpu_simd();
    if (pos_zeroupper_level) pos_zeroupper_avx();
}
#else
static inline void pos_zeroupper(void) {}
#endif

#endif /* NINPOS_POS_REGISTRY_H */
