# cython: language_level=3
"""Backends of a coordinate system: how quantities and transform data embed
into 4x4 homogeneous space.

Every traits shares the same C node, which stores a row-major ``double[16]``
with last row ``0 0 0 1``:

========  ==============  ===================  ==============================
traits    quantity_type   tf_data_type         accepts
========  ==============  ===================  ==============================
Rigid3    float64 (3,)    float64 (4, 4)       rotation + translation
Affine3   float64 (3,)    float64 (4, 4)       any invertible affine map
Offset3   float64 (3,)    float64 (3,)         translations only
Rigid2    float64 (2,)    float64 (3, 3)       planar rotation + translation
========  ==============  ===================  ==============================

A planar transform ``[[c, -s, x], [s, c, y], [0, 0, 1]]`` embeds as a rotation
about z with translation ``(x, y, 0)``; a planar quantity ``(x, y)`` as
``(x, y, 0)``.  An offset ``t`` embeds as ``[I | t]``.

Rigid transforms must be orthonormal with determinant +1 within 1e-6
(entry-wise on ``R^T R - I``); affine ones must be invertible
(``|det A| > 1e-12 * prod(row norms of A)``).  Values are kept as given: no
silent re-orthonormalisation.  The last row must be exactly ``0 0 0 1``
(``0 0 1`` for Rigid2).
"""

cimport numpy as cnp
from cpython.object cimport PyObject, PyTypeObject
from cpython.ref cimport Py_INCREF
from libc.string cimport memcpy

import numpy as np

from ninpos._kernels cimport (
    POS_AFFINE3,
    POS_OFFSET3,
    POS_OK,
    POS_RIGID2,
    POS_RIGID3,
    tf_apply_point,
    tf_check,
    tf_compose,
    tf_identity,
    tf_invert,
)

from ninpos._status cimport raise_status

cnp.import_array()

__all__ = ["Traits", "Rigid3", "Affine3", "Offset3", "Rigid2"]


cdef bint is_plain_f64(object x) noexcept:
    """An exact float64 ndarray, aligned, C-contiguous, native byte order:
    one that can be read in place as is."""
    if type(x) is not np.ndarray:
        return False
    cdef cnp.ndarray a = <cnp.ndarray>x
    return (cnp.PyArray_TYPE(a) == cnp.NPY_DOUBLE and cnp.PyArray_ISCARRAY_RO(a)
            and cnp.PyArray_ISNOTSWAPPED(a))


cdef bint real_dtype(object dtype):
    """Integers (exact), float32 and float64.  float16 is too coarse for a 1e-6
    rotation check and longdouble would be rounded silently: refused, like
    bool, complex, object and strings."""
    return dtype.kind in "iu" or (dtype.kind == "f" and dtype.itemsize in (4, 8))


cpdef object as_real_f64(object x, str what):
    """``x`` as a C-contiguous float64 ndarray: the one rule for array inputs
    (as scikit-learn's ``check_array``), ``x`` itself when it is one.

    Integers convert exactly, float32 and float64 are kept; float16 (too
    coarse for the 1e-6 rotation check), longdouble (would round silently),
    bool, complex, object, strings and None raise ``TypeError``; a ragged
    nested sequence raises ``ValueError``.  Messages start with ``what``.
    Shapes are the caller's to check.
    """
    if is_plain_f64(x):
        return x
    if x is None:
        raise TypeError(f"{what} must be a real numeric array, got None")
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{what} must be a real numeric array, got {type(x).__name__}")
    cdef cnp.ndarray a
    try:
        a = np.asarray(x)
    except ValueError as exc:   # ragged nested sequences
        raise ValueError(f"{what} must be a rectangular numeric array (not ragged): "
                         f"{exc}") from None
    except TypeError as exc:
        raise TypeError(f"{what} must be a real numeric array: {exc}") from None
    if not real_dtype(a.dtype):
        raise TypeError(f"{what} must be a real numeric array, got dtype {a.dtype} "
                        "(integer, float32 or float64 expected)")
    return a.astype(np.float64, order="C", copy=False)


cdef inline bint _is_plain_shaped(object x, int ndim, cnp.npy_intp d0, cnp.npy_intp d1):
    """``is_plain_f64`` of shape ``(d0,)`` or ``(d0, d1)``."""
    if not is_plain_f64(x) or cnp.PyArray_NDIM(<cnp.ndarray>x) != ndim:
        return False
    cdef cnp.npy_intp* dims = cnp.PyArray_DIMS(<cnp.ndarray>x)
    return dims[0] == d0 and (ndim == 1 or dims[1] == d1)


cdef extern from *:   # declared by numpy/arrayobject.h (cimport numpy), typed here
    object PyArray_NewFromDescr(PyTypeObject* subtype, cnp.dtype descr, int nd,
                                cnp.npy_intp* dims, cnp.npy_intp* strides, void* data,
                                int flags, PyObject* obj)

cdef cnp.dtype _F64 = np.dtype(np.float64)


cdef object new_f64(int nd, Py_ssize_t* dims):
    """A new C-contiguous float64 array of shape ``dims`` (npy_intp is
    Py_ssize_t's size wherever NumPy builds).

    The descriptor is made once (a 4x4 result is about half of what a depth-1
    walk costs); NumPy's own strides are cheaper than given ones, which it
    would check."""
    Py_INCREF(_F64)   # NewFromDescr takes a reference to the descriptor
    return PyArray_NewFromDescr(<PyTypeObject*>cnp.ndarray, _F64, nd, <cnp.npy_intp*>dims,
                                NULL, NULL, 0, NULL)


cdef double* out_f64_data(object out, int ndim, const Py_ssize_t* dims,
                          str what) except NULL:
    """Data pointer of ``out`` if it is a writeable, C-contiguous, native-order
    float64 ndarray of shape ``dims[:ndim]``: the one rule for ``out=``.

    Not an ndarray raises ``TypeError``; another dtype or shape, read-only
    or not C-contiguous raises ``ValueError``; messages start with
    ``what``.  The checks read the array's C fields (no dtype or shape
    objects), so that filling ``out`` costs less than making a new array.
    """
    if not isinstance(out, cnp.ndarray):   # a C type check, no module lookup
        raise TypeError(f"{what} must be a numpy.ndarray, got {type(out).__name__}")
    cdef cnp.ndarray a = <cnp.ndarray>out
    cdef cnp.npy_intp* have = cnp.PyArray_DIMS(a)
    cdef bint same = cnp.PyArray_NDIM(a) == ndim
    cdef int i
    for i in range(ndim if same else 0):
        if have[i] != dims[i]:
            same = False
            break
    if not same or cnp.PyArray_TYPE(a) != cnp.NPY_DOUBLE or not cnp.PyArray_ISNOTSWAPPED(a):
        shape = tuple([dims[i] for i in range(ndim)])
        raise ValueError(f"{what} must be a float64 array of shape {shape}, "
                         f"got {a.dtype} {(<object>a).shape}")
    if not cnp.PyArray_ISWRITEABLE(a):
        raise ValueError(f"{what} is read-only")
    if not cnp.PyArray_IS_C_CONTIGUOUS(a):
        raise ValueError(f"{what} must be C-contiguous")
    return <double*>cnp.PyArray_DATA(a)


cpdef object check_out_f64(object out, tuple shape, str what="out"):
    """``out`` itself, checked by the ``out=`` rule (``out_f64_data``) for
    ``shape``: ``TypeError`` if not an ndarray, ``ValueError`` otherwise."""
    cdef Py_ssize_t dims[32]
    cdef int ndim = len(shape), i
    if ndim > 32:
        raise ValueError(f"{what}: too many dimensions ({ndim})")
    for i in range(ndim):
        dims[i] = shape[i]
    out_f64_data(out, ndim, dims, what)
    return out


cdef inline double* _check_out(object out, int ndim, Py_ssize_t d0, Py_ssize_t d1,
                               str what) except NULL:
    cdef Py_ssize_t dims[2]
    dims[0] = d0
    dims[1] = d1
    return out_f64_data(out, ndim, dims, what)


cdef class Traits:
    """A backend: quantity and transform-data types over the shared 4x4 node.

    Use the module's instances (``Rigid3``, ``Affine3``, ``Offset3``,
    ``Rigid2``); a tree holds one traits.

    Attributes
    ----------
    name : str
    quantity_shape : tuple
        Shape of ``quantity_type`` (a point or vector).
    tf_shape : tuple
        Shape of ``tf_data_type``.
    """

    def __init__(self, *args, **kwargs):
        raise TypeError("Traits cannot be created; use ninpos.traits.Rigid3, Affine3, "
                        "Offset3 or Rigid2")

    def __repr__(self):
        return f"ninpos.traits.{self.name}"

    def __reduce__(self):
        # The instances are singletons: pickle them by name.
        return self.name

    # -- conversion to and from the node's double[16] -------------------------------

    cdef int tf_to_c(self, object tf, double* out, str what) except -1:
        """Validate ``tf`` and write its 4x4 embedding into ``out``."""
        cdef cnp.ndarray a
        cdef tuple shape
        if _is_plain_shaped(tf, self.tf_ndim, self.tf_dim0, self.tf_dim1):
            # Fast path (building trees, moving frames): an aligned, C-contiguous
            # float64 ndarray of the right shape is read in place, skipping
            # asarray/astype and the shape tuple; tf_check below still runs.
            a = <cnp.ndarray>tf
        else:
            a = as_real_f64(tf, what)
            shape = (<object>a).shape
            if shape != self.tf_shape:
                raise ValueError(f"{what} of {self.name} must have shape {self.tf_shape}, "
                                 f"got {shape}")
        cdef const double* d = <const double*>cnp.PyArray_DATA(a)
        cdef double m[16]
        if self.kind == POS_RIGID3 or self.kind == POS_AFFINE3:
            memcpy(m, d, 16 * sizeof(double))
        elif self.kind == POS_OFFSET3:
            tf_identity(m)
            m[3] = d[0]
            m[7] = d[1]
            m[11] = d[2]
        else:  # Rigid2: [[a b x] [c d y] [0 0 1]] -> rotation about z
            tf_identity(m)
            m[0] = d[0]
            m[1] = d[1]
            m[3] = d[2]
            m[4] = d[3]
            m[5] = d[4]
            m[7] = d[5]
            m[12] = d[6]
            m[13] = d[7]
            m[15] = d[8]
        cdef int rc = tf_check(m, self.kind)
        if rc != POS_OK:
            raise_status(rc, 0, f"{what} of {self.name}", m)
        memcpy(out, m, 16 * sizeof(double))
        return 0

    cdef object tf_from_c(self, const double* m, object out):
        """``m`` as this traits' tf_data_type: a new array, or written into ``out``."""
        cdef Py_ssize_t dims[2]
        cdef double* d
        if self.kind == POS_RIGID3 or self.kind == POS_AFFINE3:
            if out is None:
                dims[0] = 4
                dims[1] = 4
                out = new_f64(2, dims)
                d = <double*>cnp.PyArray_DATA(<cnp.ndarray>out)
            else:
                d = _check_out(out, 2, 4, 4, "out")
            memcpy(d, m, 16 * sizeof(double))
        elif self.kind == POS_OFFSET3:
            if out is None:
                dims[0] = 3
                out = new_f64(1, dims)
                d = <double*>cnp.PyArray_DATA(<cnp.ndarray>out)
            else:
                d = _check_out(out, 1, 3, 1, "out")
            d[0] = m[3]
            d[1] = m[7]
            d[2] = m[11]
        else:
            if out is None:
                dims[0] = 3
                dims[1] = 3
                out = new_f64(2, dims)
                d = <double*>cnp.PyArray_DATA(<cnp.ndarray>out)
            else:
                d = _check_out(out, 2, 3, 3, "out")
            d[0] = m[0]
            d[1] = m[1]
            d[2] = m[3]
            d[3] = m[4]
            d[4] = m[5]
            d[5] = m[7]
            d[6] = 0.0
            d[7] = 0.0
            d[8] = 1.0
        return out

    cdef int q_to_c(self, object q, double* out, str what) except -1:
        """A quantity (any real array-like of quantity_shape) into ``out[3]``.

        NaN is allowed in quantities (sensors produce it); it propagates.
        """
        cdef cnp.ndarray a = as_real_f64(q, what)
        if (<object>a).shape != self.quantity_shape:
            raise ValueError(f"{what} of {self.name} must have shape {self.quantity_shape}, "
                             f"got {(<object>a).shape}")
        cdef const double* d = <const double*>cnp.PyArray_DATA(a)
        out[0] = d[0]
        out[1] = d[1]
        out[2] = d[2] if self.qdim == 3 else 0.0
        return 0

    cdef object q_from_c(self, const double* p):
        cdef Py_ssize_t dims[1]
        dims[0] = self.qdim
        cdef cnp.ndarray a = new_f64(1, dims)
        memcpy(cnp.PyArray_DATA(a), p, self.qdim * sizeof(double))
        return a

    # -- the Python interface ------------------------------------------------------

    def identity(self):
        """The identity transform, as tf_data_type."""
        cdef double m[16]
        tf_identity(m)
        return self.tf_from_c(m, None)

    def zero(self):
        """The default-constructed quantity: zeros of quantity_shape."""
        return np.zeros(self.quantity_shape)

    def validate(self, tf):
        """Checked float64 copy of ``tf``.

        Raises
        ------
        TypeError
            ``tf`` is not a real numeric array.
        ValueError
            Wrong shape, non-finite entry, bad last row, not a rotation
            (rigid traits) or singular (Affine3).
        """
        cdef double m[16]
        self.tf_to_c(tf, m, "tf")
        return self.tf_from_c(m, None)

    def invert_tf(self, tf):
        """Inverse of a valid transform (``ValueError`` if singular)."""
        cdef double m[16]
        self.tf_to_c(tf, m, "tf")
        if tf_invert(m, m, self.kind) != POS_OK:
            raise ValueError(f"tf of {self.name} is singular (not invertible)")
        return self.tf_from_c(m, None)

    def compose(self, a, b):
        """``a`` after ``b``: the transform ``a @ b`` (apply ``b`` first)."""
        cdef double ma[16]
        cdef double mb[16]
        self.tf_to_c(a, ma, "a")
        self.tf_to_c(b, mb, "b")
        tf_compose(ma, ma, mb)
        return self.tf_from_c(ma, None)

    def validate_quantity(self, q):
        """Checked float64 copy of a quantity of ``quantity_shape`` (NaN allowed)."""
        cdef double p[3]
        self.q_to_c(q, p, "q")
        return self.q_from_c(p)

    def apply(self, tf, q):
        """Map the point ``q`` through ``tf``: ``R q + t``."""
        cdef double m[16]
        cdef double p[3]
        self.tf_to_c(tf, m, "tf")
        self.q_to_c(q, p, "q")
        tf_apply_point(p, m, p)
        return self.q_from_c(p)


cdef Traits _make(str name, int kind, tuple qshape, tuple tfshape):
    cdef Traits t = Traits.__new__(Traits)
    t.name = name
    t.kind = kind
    t.quantity_shape = qshape
    t.tf_shape = tfshape
    t.qdim = qshape[0]
    t.tf_ndim = len(tfshape)
    t.tf_dim0 = tfshape[0]
    t.tf_dim1 = tfshape[1] if len(tfshape) > 1 else 1
    return t


Rigid3 = _make("Rigid3", POS_RIGID3, (3,), (4, 4))
Affine3 = _make("Affine3", POS_AFFINE3, (3,), (4, 4))
Offset3 = _make("Offset3", POS_OFFSET3, (3,), (3,))
Rigid2 = _make("Rigid2", POS_RIGID2, (2,), (3, 3))

cdef tuple _BY_KIND = (Rigid3, Affine3, Offset3, Rigid2)


cdef Traits traits_of_kind(int kind):
    return <Traits>_BY_KIND[kind]


cpdef int check_same_traits(int kind_a, int kind_b, str what) except -1:
    """``TypeError`` unless the kinds ``kind_a`` and ``kind_b`` are one
    traits: the one check (and message) of maps, bridges, re-parenting,
    compositions and value algebra."""
    if kind_a != kind_b:
        raise TypeError(f"{what}: mismatched traits {traits_of_kind(kind_a).name} and "
                        f"{traits_of_kind(kind_b).name} (one tree holds one traits)")
    return 0
