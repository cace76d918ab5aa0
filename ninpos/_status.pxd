# cython: language_level=3
"""Status codes into exceptions, and the ``hop_limit`` argument: one place for both."""

cdef extern from "ninpos/src/pos_defaults.h":
    const long POS_OFFSET_DEFAULT_HOP_LIMIT

cdef str status_message(int rc)
cdef int raise_status(int rc, long hop_limit, str what, const double* m=*) except -1
cdef long as_hop_limit(object hop_limit) except? -1
