# cython: language_level=3

from ninpos._coordsys cimport Coordsys
from ninpos._node cimport Node, pos_hop, pos_node


cdef class Mapping:
    # What CoordTf (a snapshot) and Bridge (live) share: the two ends, the
    # transform, and everything computed from them.
    cdef double m[16]        # src -> dst, row-major homogeneous
    cdef Node _src_node      # the ends' backends (None: the world); they keep
    cdef Node _dst_node      # the ends' trees alive
    cdef int _kind           # the ends' traits id
    cdef Coordsys _src       # linked copies of the ends, made at first use of
    cdef Coordsys _dst       # ``src``/``dst`` (at once for subclass handles)
    cdef object _stamp       # CoordTf: the time at dst's end (a float), None: the present
    cdef object _src_stamp   # CoordTf: the time at src's end (differs after time travel)
    cdef const double* current(self) except NULL   # ``m``, brought up to date
    cdef void set_ends(self, Coordsys src, Coordsys dst) noexcept
    cdef Coordsys src_handle(self)
    cdef Coordsys dst_handle(self)


cdef class CoordTf(Mapping):
    # No fields of its own: a CoordTf has Mapping's size, so that Mapping's
    # freelist serves it (Cython keeps a freelist per base class and size).
    pass


cdef CoordTf coordtf_new(Coordsys src, Coordsys dst, const double* m)


# The run of ``tf_series`` in C: planned once with the GIL held, then run
# without it, in as many pieces of the stamps as the caller likes.
ctypedef struct pos_series:
    pos_hop* hops        # na + nb hops (NULL when none), over the copies in store
    Py_ssize_t na        # hops from the source up to the common ancestor
    Py_ssize_t nb        # hops from the destination up to it
    int kind             # traits id of both ends
    double* store        # the copied statics and samples (NULL: not copied yet)

# Plan the series from src to dst (NULL: the world) at the T stamps t, with
# the GIL held (it reads the nodes' histories, which writers change under the
# GIL): the path, checks, and private copies of the samples the stamps need,
# so that series_run can neither fail half way for a missing sample nor be
# disturbed by writers.  Returns POS_OK; POS_ERR_NONFINITE (*failed: the
# stamp); POS_ERR_HOP_LIMIT (a walk needs more than hop_limit hops); POS_ERR_EXTRAPOLATION
# (*failed: the hop, *stamp: the stamp, min or max of t, it holds no data
# at; s.hops are then still views of the nodes, for the message);
# POS_ERR_NOMEM.  Whatever it returns, series_free(s) must follow.
cdef int series_plan(pos_series* s, const pos_node* src, const pos_node* dst, int kind,
                     const double* t, Py_ssize_t T, long hop_limit, Py_ssize_t* failed,
                     double* stamp) noexcept
# Run a planned series at the T stamps t (all inside [min, max] of the
# planned stamps; any order, fastest ascending) into out, 16 doubles a stamp
# (the 4x4 embedding for every kind).  Returns POS_OK, or POS_ERR_SINGULAR
# (an interpolated Affine3 transform on the destination side is singular;
# *failed: the stamp) with out partly written.  Needs no GIL.
cdef int series_run(pos_series* s, const double* t, Py_ssize_t T, double* out,
                    Py_ssize_t* failed) noexcept nogil
# Free what series_plan allocated (safe on a zeroed or failed plan).
cdef void series_free(pos_series* s) noexcept nogil

# ``stamps`` as a new C-contiguous 1-D float64 array of finite values (the
# rule of tf_series, shared by the series built on it).
cdef object _stamps_array(object stamps)
