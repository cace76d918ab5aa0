# cython: language_level=3

cdef class Traits:
    cdef readonly str name
    cdef readonly int kind
    cdef readonly tuple quantity_shape
    cdef readonly tuple tf_shape
    cdef int qdim
    cdef int tf_ndim                 # tf_shape, unpacked for the fast path of tf_to_c
    cdef Py_ssize_t tf_dim0, tf_dim1

    cdef int tf_to_c(self, object tf, double* out, str what) except -1
    cdef object tf_from_c(self, const double* m, object out)
    cdef int q_to_c(self, object q, double* out, str what) except -1
    cdef object q_from_c(self, const double* p)

cdef Traits traits_of_kind(int kind)
