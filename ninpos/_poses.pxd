# cython: language_level=3

cimport numpy as cnp


cdef class Tree:
    cdef readonly list order        # registry positions, parents first
    cdef readonly list parent       # per registry position: parent's position, or -1
    cdef readonly Py_ssize_t n
    cdef list nodes                 # Node (None: a WCS handle), in order: keeps them alive
    cdef cnp.ndarray ptr            # uintp (n,): &node.c in order, 0 for a WCS handle
    cdef cnp.ndarray up             # uintp (n,): node.c.parent when built (staleness check)
    cdef cnp.ndarray pidx           # intp (n,): position in order of the parent, -1: none


cdef class JointTable:
    cdef readonly Py_ssize_t nj, nq
    cdef list children                  # Node per row: keeps them alive
    cdef cnp.ndarray jtype              # intc (nj,)
    cdef cnp.ndarray origin             # float64 (nj, 16)
    cdef cnp.ndarray axis               # float64 (nj, 3), unit
    cdef cnp.ndarray qi                 # intp (nj,)
    cdef cnp.ndarray mult, offset       # float64 (nj,)
    cdef dict row_of                    # Node -> row

    cdef void _apply(self, const double* q) noexcept


# For ninpos.capi (called with the GIL held, on a Frames the caller checked).
# Number of frames (the n of poses) and, for a Model, of joint values (-1
# for a Frames that is not a Model).
cdef Py_ssize_t frames_count(object frames) except -1
cdef Py_ssize_t model_nq(object frames) noexcept
# World poses of every frame in iter order into ``out`` (frames_count * 16
# doubles); the compose pass runs without the GIL.
cdef int frames_poses_into(object frames, double* out) except -1
# model.set_q from model_nq finite doubles (checked by the caller).
cdef int model_set_q_from(object model, const double* q) except -1
