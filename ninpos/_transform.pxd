# cython: language_level=3

from ninpos._coordsys cimport Coordsys


cdef class Mapping:
    # What CoordTf (a snapshot) and Bridge (live) share: the two ends, the
    # transform, and everything computed from them.
    cdef double m[16]        # src -> dst, row-major homogeneous
    cdef Coordsys _src       # linked copies of the two ends
    cdef Coordsys _dst
    cdef const double* current(self) except NULL   # ``m``, brought up to date


cdef class CoordTf(Mapping):
    pass


cdef CoordTf coordtf_new(Coordsys src, Coordsys dst, const double* m)
cdef object map_through(const double* m, Coordsys src, Coordsys dst, object x, bint vector,
                        object out=*)
