# cython: language_level=3

from ninpos._node cimport Node, pos_hop
from ninpos.traits cimport Traits


cdef class Coordsys:
    cdef Node node                  # None: a WCS handle (no backend)
    cdef int _kind                  # traits id of a WCS handle
    cdef unsigned int _with_stack   # lock states found by nested ``with`` blocks


cdef Traits coordsys_traits(Coordsys cs)
cdef Coordsys coordsys_from_node(Node node, int kind)
cdef Coordsys coordsys_linked(Coordsys cs)
cdef Coordsys as_coordsys(object x, str what, int kind)
cdef Coordsys as_end(object x, object other, str what)
cdef int coordsys_walk(Coordsys cs, long hop_limit, double* out) except -1
cdef int coordsys_map(Coordsys src, Coordsys dst, long hop_limit, double* out) except -1
cdef object coordsys_map_at(Coordsys src, Coordsys dst, long hop_limit, object stamp,
                            str what, double* out)
cdef object tfs_from_c(int kind, const double* m, Py_ssize_t n, object out)
cdef int coordsys_check_kinds(Coordsys src, Coordsys dst) except -1
cdef int hop_extrapolation(Coordsys src, Coordsys dst, Py_ssize_t na, Py_ssize_t i,
                           const pos_hop* hops, double stamp, str what) except -1
