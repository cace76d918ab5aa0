# cython: language_level=3
"""Status codes into exceptions, and the ``hop_limit`` and ``stamp`` arguments: one
place for each."""

cdef extern from "ninpos/src/pos_defaults.h":
    const long POS_OFFSET_DEFAULT_HOP_LIMIT
    const long POS_NO_HOP_LIMIT

cdef str status_message(int rc)
cdef int raise_status(int rc, long hop_limit, str what, const double* m=*) except -1
cdef long as_hop_limit(object hop_limit) except? -1
cdef double as_cache_time(object value) except? -1.0
cdef double as_stamp(object stamp, str what) except? -1.0
cdef int raise_extrapolation(str what, object frame, object stamp, object oldest,
                             object newest) except -1
