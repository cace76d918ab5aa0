# cython: language_level=3
"""The registry of a ``Frames`` (and ``Model``) in C: see ninpos/_registry.pyx."""

from cpython.pythread cimport PyThread_type_lock
from libc.stdint cimport uint64_t

from ninpos._coordsys cimport Coordsys
from ninpos._node cimport Node, pos_node


cdef extern from "ninpos/src/pos_registry.h":
    enum:
        POS_SLOT_LIVE
        POS_SLOT_UNCONNECTED
        POS_JOINT_REVOLUTE
        POS_JOINT_PRISMATIC
        POS_JOINT_FREE
        POS_JOINT_PLANAR
        POS_JOINT_BALL
    ctypedef struct pos_slot:
        pos_node* node          # NULL: a WCS handle, or a dead slot
        const pos_node* up      # node.parent as last recorded
        Py_ssize_t parent       # parent slot, -1: none registered
        Py_ssize_t first_kid    # children list (slots), -1: none
        Py_ssize_t next_kid
        Py_ssize_t prev_kid
        Py_ssize_t jrow         # row of the joint that moves it, -1: none
        int flags               # POS_SLOT_LIVE | POS_SLOT_UNCONNECTED
    ctypedef struct pos_plan:
        pos_node* node          # the slot's node and its recorded parent,
        const pos_node* up      # (copied so that a pass reads one array)
        Py_ssize_t slot         # the slot at this position
        Py_ssize_t ppos         # parent position composed with, -1: a root of the pass
    ctypedef struct pos_joint:
        double origin[16]       # joint frame in the parent link
        double axis[3]          # unit axis
        double mult             # value = mult * q[qi] + offset
        double offset
        Py_ssize_t qi           # first entry of q read
        Py_ssize_t nqv          # entries read from qi (1; free 7, planar 3, ball 4)
        Py_ssize_t vi           # first velocity coordinate (Jacobian column)
        Py_ssize_t nvv          # velocity coordinates from vi (1; free 6, planar 3, ball 3)
        Py_ssize_t slot         # slot of the child link moved
        int type                # POS_JOINT_*
        int actuated            # 1: q[qi] is its own value (not a mimic's)
    void pos_zeroupper() noexcept nogil


# Frames of a Jacobian (Registry.jacobian_c; Model.jacobian's ``frame``
# "world", "local", "aligned"; ninpos.capi's POS_JACOBIAN_* codes).
cdef enum:
    JAC_WORLD = 0      # Pinocchio's WORLD: the spatial velocity, world axes
    JAC_LOCAL = 1      # LOCAL: the frame's velocity in its own axes
    JAC_ALIGNED = 2    # LOCAL_WORLD_ALIGNED: the frame's velocity, world axes


cdef class Registry:
    # -- the structure (one pos_slot per slot, registration order) --
    cdef pos_slot* slots
    cdef Py_ssize_t nslots          # slots in use (live and dead)
    cdef Py_ssize_t cap             # slots allocated
    cdef Py_ssize_t nlive           # live slots: the number of frames
    cdef Py_ssize_t ninv            # live slots whose parent slot is after them
    cdef list handles               # per slot: its Coordsys (None: dead)
    cdef list slot_names            # per slot: its name (None: dead)
    cdef dict slot_of               # name -> slot
    cdef dict slot_of_node          # Node (None: the WCS root) -> slot
    cdef uint64_t version           # bumped by every change of structure
    cdef uint64_t seen_reparents    # node_reparents() when the parents were last checked
    # parent node of the root (None: the world): new unconnected frames of a
    # model hang from it
    cdef Node outside
    # -- the plan: positions parents first, valid while plan_version == version --
    cdef pos_plan* plan             # position -> slot and parent position
    cdef Py_ssize_t* pos_of         # slot -> position (-1: dead)
    cdef Py_ssize_t plan_cap
    cdef uint64_t plan_version
    # -- a model's joints (nj == 0 for a plain Frames) --
    cdef pos_joint* joints          # nj rows, fixed after construction
    cdef Py_ssize_t nj
    cdef Py_ssize_t nq              # entries of q
    cdef Py_ssize_t nv              # velocity coordinates: Jacobian columns
    cdef double* q                  # the present joint values (nq; NULL: not a model)
    cdef PyThread_type_lock lock    # held by every call for its critical section

    # (methods: see ninpos/_registry.pyx; ninpos.capi calls poses_c and set_q_c)
    cdef int _lock(self) except -1
    cdef void _unlock(self) noexcept
    cdef int _grow(self, Py_ssize_t need) except -1
    cdef void _link(self, Py_ssize_t s, Py_ssize_t p) noexcept
    cdef void _unlink(self, Py_ssize_t s) noexcept
    cdef Py_ssize_t _append(self, str name, Coordsys cs, Py_ssize_t parent,
                            bint unconnected) except -1
    cdef Py_ssize_t _slot(self, object name, str what) except -1
    cdef int _rescan(self) except -1
    cdef int _sync(self) except -1
    cdef int _compact(self) except -1
    cdef int _ensure_plan(self) except -1
    cdef int _topological(self) except -1
    cdef Coordsys _new_handle(self, str name, int kind, const double* m, double cache_time)
    cdef int _attach(self, Coordsys cs, Py_ssize_t p) except -1
    cdef void _own_attach(self, Node node, Node up) noexcept
    cdef bint _moves(self, Py_ssize_t s, Py_ssize_t p) noexcept
    cdef int _check_no_cycle(self, Py_ssize_t s, Py_ssize_t p) except -1
    cdef int _move(self, Py_ssize_t s, Py_ssize_t p, const double* m,
                   const double* stamp) except -1
    cdef list _kid_names(self, Py_ssize_t s)
    cdef int _kind(self) except -1
    cdef int _pass(self, double* out, const unsigned char* need, const double* stamp,
                   long hop_limit, long* hops) noexcept
    cdef int _need(self, list names, unsigned char* need, Py_ssize_t* sel,
                   bint present) except -1
    cdef int _run(self, double* out, Py_ssize_t n, list names, Py_ssize_t* sel,
                  const double* stamp, long hop_limit) except -2
    cdef int _raise_no_data(self, const unsigned char* need, double t, long hop_limit) except -1
    cdef Py_ssize_t _locals(self, const double* q, const unsigned char* rows,
                            double* out) noexcept nogil
    cdef int set_q_c(self, const double* q, Py_ssize_t nq) except -1
    cdef int _refuse_row(self, Py_ssize_t bad, str where) except -1
    cdef int _apply(self, const double* q, const unsigned char* rows,
                    const double* stamp) except -1
    cdef int poses_c(self, double* out, Py_ssize_t n) except -1
    cdef Py_ssize_t _jac_copy(self, Py_ssize_t k, Py_ssize_t m, Py_ssize_t* path, double* F,
                              pos_joint* rows) except -1
    cdef Py_ssize_t _jac_depth(self, Py_ssize_t k) noexcept
    cdef int _refuse_path_row(self, const pos_joint* r, str where) except -1
    cdef int jacobian_c(self, object name, Py_ssize_t k, const double* Q, Py_ssize_t B,
                        int frame, double* out) except -1
