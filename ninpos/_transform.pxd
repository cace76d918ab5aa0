# cython: language_level=3

from ninpos._coordsys cimport Coordsys
from ninpos._node cimport Node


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

# ``stamps`` as a new C-contiguous 1-D float64 array of finite values (the
# rule of tf_series, shared by the series built on it).
cdef object _stamps_array(object stamps)
