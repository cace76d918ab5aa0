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
cpdef int check_same_traits(int kind_a, int kind_b, str what) except -1   # TypeError


# What every module that reads or makes float64 arrays shares (the transform
# helpers too): one rule each.  No numpy cimport here, so that a consumer of
# these declarations needs no NumPy headers.
cdef bint is_plain_f64(object x) noexcept   # read in place as is
cdef bint real_dtype(object dtype)          # converts to float64 without loss or doubt
cdef object new_f64(int nd, Py_ssize_t* dims)   # a new C-contiguous float64 array
# x as a C-contiguous float64 array; TypeError (dtype, None, str) or
# ValueError (ragged), messages naming ``what``.
cpdef object as_real_f64(object x, str what)
# out= arrays: writeable C-contiguous native float64 of shape dims[:ndim];
# TypeError if not an ndarray, ValueError otherwise.
cdef double* out_f64_data(object out, int ndim, const Py_ssize_t* dims,
                          str what) except NULL
cpdef object check_out_f64(object out, tuple shape, str what=*)   # returns out
