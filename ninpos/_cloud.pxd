# cython: language_level=3

cimport numpy as cnp

ctypedef fused floating:
    float
    double

cdef int cloud_map_contig3(const floating* s, floating* o, Py_ssize_t n, const double* m,
                           bint vector) noexcept nogil
cdef int cloud_kernel(const floating[:, :] src, floating[:, :] out, const double* m,
                      int d, bint vector) noexcept nogil
cdef cnp.ndarray cloud_input(object x, int qdim, str what)
cdef cnp.ndarray cloud_map(const double* m, int kind, cnp.ndarray src, bint vector,
                           object out)
