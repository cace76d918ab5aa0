# cython: language_level=3

from ninpos._node cimport Node
from ninpos.traits cimport Traits


cdef class Coordsys:
    cdef Node node                  # None: a WCS handle (no backend)
    cdef int _kind                  # traits id of a WCS handle
    cdef unsigned int _with_stack   # lock states found by nested ``with`` blocks


cdef Traits coordsys_traits(Coordsys cs)
cdef Coordsys coordsys_from_node(Node node, int kind)
cdef Coordsys as_coordsys(object x, str what, int kind)
cdef long as_hop_limit(object hop_limit) except? -1
cdef int raise_status(int rc, long hop_limit, str what) except -1
cdef int coordsys_walk(Coordsys cs, long hop_limit, double* out) except -1
cdef int coordsys_map(Coordsys src, Coordsys dst, long hop_limit, double* out) except -1
