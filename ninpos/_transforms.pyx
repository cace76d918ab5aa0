# cython: language_level=3, autotestdict=False
"""Compiled transform helpers; the public module is ``ninpos.transforms``.

Each helper parses its arguments once (a fast path reads a float64 ndarray,
a list or a tuple of 3 or 4 numbers without NumPy calls), checks shapes and
values, then runs one C loop (``ninpos/src/pos_rotations.h``) over the stack
without the GIL.  A failing item stops the loop; the half-filled output is
dropped and a ``ValueError`` names the argument (and the item of a stack).
"""

cimport numpy as cnp
from cpython.float cimport PyFloat_AS_DOUBLE, PyFloat_Check
from cpython.list cimport PyList_GET_ITEM, PyList_GET_SIZE
from cpython.tuple cimport PyTuple_GET_ITEM, PyTuple_GET_SIZE
from libc.math cimport M_PI
from libc.string cimport memcpy, memset

import warnings

import numpy as np

from ninpos._kernels cimport POS_RIGID3, tf_check, tf_compose, tf_invert_affine, tf_invert_rigid
from ninpos._node cimport pos_simd_level
from ninpos._status cimport raise_status
from ninpos.traits cimport as_real_f64, is_plain_f64, new_f64

cnp.import_array()

cdef extern from "ninpos/src/pos_rotations.h" nogil:
    int POS_STATUS_OK "POS_OK"
    double POS_ROT_TOL
    void pos_translation(double* out16, const double* t3)
    void pos_about_axis(double* out16, const double* unit_axis3, double angle)
    void pos_about_axis_n(double* o, const double* unit_axis3, const double* angles,
                          Py_ssize_t astep, const double* t, Py_ssize_t tstep, long count,
                          int stream, int simd)
    int pos_unit_axis(double* out3, const double* a3)
    void pos_quat_to_tf(double* out16, const double* q)
    int pos_quat_normalize(double* out4, const double* q, int scalar_first)
    int pos_quat_any_to_tf(double* out16, const double* q, int scalar_first)
    void pos_rotvec_to_tf(double* out16, const double* v)
    void pos_rotvec_to_tf_n(double* o, const double* v, Py_ssize_t vstep, const double* t,
                            Py_ssize_t tstep, long count, int stream, int simd)
    void pos_euler_to_tf(double* out16, const double* angles, const int* axes, int n,
                         int intrinsic, double scale)
    void pos_euler_to_tf_n(double* o, const double* angles, Py_ssize_t astep,
                           const double* t, Py_ssize_t tstep, long count, const int* axes,
                           int n, int intrinsic, double scale, int stream, int simd)
    int pos_check_finite(const double* p, long n)
    int pos_check_last_row(const double* m, int dim)
    int pos_rotation_error(const double* m, int stride, double* err, double* det)
    void pos_nearest_rotation_quat(double* q, const double* m, int stride)
    void pos_tf_to_quat(double* q, const double* m16)
    void pos_quat_to_rotvec(double* v, const double* q)
    int pos_quat_to_euler(double* angles, const double* q, const int* axes, int intrinsic)
    Py_ssize_t POS_STREAM_MIN
    void pos_store16(double* dst, const double* src, int stream)
    void pos_stream_end()

# sin and cos of many angles at once, the same bits on every SIMD level
cdef extern from "ninpos/src/pos_sincos.h" nogil:
    double POS_SINCOS_MAX
    void pos_sincos(double x, double* s, double* c)
    void pos_sincos_n_simd(const double* x, double* s, double* c, long n, int simd)


# What one loop builds (``_build``) or reads (``_read``).
cdef enum:
    B_TRANSLATION = 0
    B_ROTVEC = 1
    B_QUAT = 2
    B_EULER = 3
    B_MATRIX = 4
    B_AXIS = 5
    B_TF = 6            # a (4, 4) rigid transform, copied after the checks

    R_QUAT = 0
    R_ROTVEC = 1
    R_EULER = 2
    R_ORTHONORMALIZE = 3

cdef double DEG = M_PI / 180.0
cdef double RAD = 180.0 / M_PI


# --------------------------------------------------------------------------- #
# Arguments
# --------------------------------------------------------------------------- #

cdef inline bint _read_small(object x, int k, double* out):
    """Read a float64 ndarray of shape (k,), or a list or tuple of ``k``
    Python floats or ints, into ``out`` (False for anything else)."""
    cdef Py_ssize_t i
    cdef object item
    cdef const double* p
    if is_plain_f64(x):
        if cnp.PyArray_NDIM(<cnp.ndarray>x) != 1 or cnp.PyArray_DIMS(<cnp.ndarray>x)[0] != k:
            return False
        p = <const double*>cnp.PyArray_DATA(<cnp.ndarray>x)
        for i in range(k):
            out[i] = p[i]
        return True
    if type(x) is list:
        if PyList_GET_SIZE(x) != k:
            return False
        for i in range(k):
            item = <object>PyList_GET_ITEM(x, i)
            if PyFloat_Check(item):         # float and numpy.float64
                out[i] = PyFloat_AS_DOUBLE(item)
            elif type(item) is int:
                out[i] = <double>item
            else:
                return False
        return True
    if type(x) is tuple:
        if PyTuple_GET_SIZE(x) != k:
            return False
        for i in range(k):
            item = <object>PyTuple_GET_ITEM(x, i)
            if PyFloat_Check(item):
                out[i] = PyFloat_AS_DOUBLE(item)
            elif type(item) is int:
                out[i] = <double>item
            else:
                return False
        return True
    return False


cdef inline bint _set1(double* out, object x):
    out[0] = PyFloat_AS_DOUBLE(x)
    return True


cdef inline str _item(str name, Py_ssize_t n, Py_ssize_t i):
    return name if n < 0 else f"{name}[{i}]"


cdef int _finite(cnp.ndarray a, str name) except -1:
    cdef const double* p = <const double*>cnp.PyArray_DATA(a)
    cdef long size = <long>cnp.PyArray_SIZE(a)
    cdef int rc
    with nogil:
        rc = pos_check_finite(p, size)
    if rc != POS_STATUS_OK:
        raise ValueError(f"{name} contains NaN or inf")
    return 0


cdef object _vecs(object x, int k, str name, double* small, const double** data,
                  Py_ssize_t* n):
    """Parse ``x`` as one k-vector or an (N, k) stack of finite values.

    Sets ``data`` and ``n`` (-1 for a single vector) and returns the array
    that owns ``data`` (None when the values were copied into ``small``).
    """
    cdef cnp.ndarray a
    cdef cnp.npy_intp* dims
    if _read_small(x, k, small):
        if pos_check_finite(small, k) != POS_STATUS_OK:
            raise ValueError(f"{name} contains NaN or inf")
        data[0] = small
        n[0] = -1
        return None
    a = as_real_f64(x, name)
    dims = cnp.PyArray_DIMS(a)
    if cnp.PyArray_NDIM(a) == 1 and dims[0] == k:
        n[0] = -1
    elif cnp.PyArray_NDIM(a) == 2 and dims[1] == k:
        n[0] = dims[0]
    else:
        raise ValueError(f"{name} must have shape ({k},) or (N, {k}), "
                         f"got shape {(<object>a).shape}")
    _finite(a, name)
    data[0] = <const double*>cnp.PyArray_DATA(a)
    return a


cdef Py_ssize_t _broadcast(Py_ssize_t n, Py_ssize_t m, str a, str b) except -2:
    """Number of results for n items of ``a`` and m of ``b`` (-1: single)."""
    if n == -1 or n == m:
        return m
    if m == -1:
        return n
    if n == 1:
        return m
    if m == 1:
        return n
    raise ValueError(f"{a} holds {n} items and {b} holds {m}: the stacks do not broadcast "
                     "(give one of them, or stacks of the same length)")


cdef cnp.ndarray _tfs_out(Py_ssize_t n):
    cdef Py_ssize_t dims[3]
    if n < 0:
        dims[0] = 4
        dims[1] = 4
        return new_f64(2, dims)
    dims[0] = n
    dims[1] = 4
    dims[2] = 4
    return new_f64(3, dims)


cdef int _parse_seq(object seq, bint reader, int* axes, bint* intrinsic) except -1:
    """Validate an Euler sequence like SciPy; return its length."""
    if not isinstance(seq, str):
        raise TypeError(f"seq must be a str, got {type(seq).__name__}")
    cdef str s = <str>seq
    cdef Py_ssize_t n = len(s), i
    if reader and n != 3:
        raise ValueError(f"Expected 3 axes, got {s}.")
    if not 1 <= n <= 3:
        raise ValueError("Expected axis specification to be a non-empty string of up to 3 "
                         f"characters, got {s}")
    cdef int upper = 0, lower = 0, c
    for i in range(n):
        c = <int>s[i]
        if 120 <= c <= 122:        # 'x', 'y', 'z'
            lower += 1
            axes[i] = c - 120
        elif 88 <= c <= 90:        # 'X', 'Y', 'Z'
            upper += 1
            axes[i] = c - 88
        else:
            lower = upper = -10
            break
    if lower != n and upper != n:
        raise ValueError("Expected axes from `seq` to be from ['x', 'y', 'z'] or "
                         f"['X', 'Y', 'Z'], got {s}")
    for i in range(n - 1):
        if axes[i] == axes[i + 1]:
            raise ValueError(f"Expected consecutive axes to be different, got {s}")
    intrinsic[0] = upper == n
    return <int>n


ctypedef struct build_t:
    int kind
    const double* r         # rotation data (rotvec, quaternion, angles, matrix)
    Py_ssize_t rstep        # doubles between items, 0 to repeat one
    const double* t         # translations, or NULL
    Py_ssize_t tstep
    int scalar_first
    int axes[3]
    int naxes
    int intrinsic
    double scale
    double axis[3]          # unit axis of B_AXIS


cdef inline void _put_t(double* o, const double* t) noexcept nogil:
    if t != NULL:
        o[3] = t[0]
        o[7] = t[1]
        o[11] = t[2]


cdef Py_ssize_t _build_loop(double* out, Py_ssize_t count, build_t* b) noexcept nogil:
    """Fill ``count`` transforms; return the index of a failing item or -1.

    One loop per kind, with the parameters in locals, so that the compiler
    sees a plain loop over independent items.  Each transform is built in
    ``m`` and stored (streamed past the caches for large stacks)."""
    cdef Py_ssize_t i, _i
    cdef const double* r = b.r
    cdef const double* t = b.t
    cdef Py_ssize_t rs = b.rstep, ts = b.tstep
    cdef double* o = out
    cdef double m[16]
    cdef double err, det, scale = b.scale
    cdef int j, sf = b.scalar_first, naxes = b.naxes, intrinsic = b.intrinsic
    cdef int stream = count >= POS_STREAM_MIN
    cdef int simd = pos_simd_level()
    cdef int axes[3]
    cdef double axis[3]
    for j in range(3):
        axes[j] = b.axes[j]
        axis[j] = b.axis[j]
    if b.kind == B_TRANSLATION:
        for _i in range(count):
            pos_translation(m, t)
            pos_store16(o, m, stream)
            o += 16
            t += ts
    elif b.kind == B_ROTVEC:
        pos_rotvec_to_tf_n(o, r, rs, t, ts, count, stream, simd)
    elif b.kind == B_QUAT:
        for i in range(count):
            if pos_quat_any_to_tf(m, r, sf) != POS_STATUS_OK:
                pos_stream_end()
                return i
            _put_t(m, t)
            pos_store16(o, m, stream)
            o += 16
            r += rs
            t += ts
    elif b.kind == B_EULER:
        pos_euler_to_tf_n(o, r, rs, t, ts, count, axes, naxes, intrinsic, scale, stream, simd)
    elif b.kind == B_AXIS:
        pos_about_axis_n(o, axis, r, rs, t, ts, count, stream, simd)
    elif b.kind == B_MATRIX:
        for i in range(count):
            if pos_rotation_error(r, 3, &err, &det) != POS_STATUS_OK:
                pos_stream_end()
                return i
            for j in range(3):
                m[4 * j] = r[3 * j]
                m[4 * j + 1] = r[3 * j + 1]
                m[4 * j + 2] = r[3 * j + 2]
                m[4 * j + 3] = 0.0
            m[12] = 0.0
            m[13] = 0.0
            m[14] = 0.0
            m[15] = 1.0
            _put_t(m, t)
            pos_store16(o, m, stream)
            o += 16
            r += rs
            t += ts
    elif b.kind == B_TF:
        for i in range(count):
            if (pos_check_last_row(r, 4) != POS_STATUS_OK
                    or pos_rotation_error(r, 4, &err, &det) != POS_STATUS_OK):
                pos_stream_end()
                return i
            memcpy(m, r, 12 * sizeof(double))
            m[12] = 0.0
            m[13] = 0.0
            m[14] = 0.0
            m[15] = 1.0
            pos_store16(o, m, stream)
            o += 16
            r += rs
    pos_stream_end()
    return -1


cdef str _rotation_problem(const double* m, int stride):
    cdef double err, det
    pos_rotation_error(m, stride, &err, &det)
    if not err <= POS_ROT_TOL:
        return (f"not orthonormal (max |R^T R - I| = {err:.3g} > {POS_ROT_TOL:g}); "
                "transforms.orthonormalize gives the nearest rotation")
    return f"determinant is {det:.6g}: a reflection, not a rotation"


cdef str _last_row_problem(const double* m, int dim):
    cdef list expected = [0.0] * (dim - 1) + [1.0]
    cdef list got = [m[dim * (dim - 1) + j] for j in range(dim)]
    return f"last row must be {expected}, got {got}"


cdef object _build(build_t* b, Py_ssize_t nr, object t, str rname):
    """Run one build: ``nr`` rotations (-1: one) broadcast against ``t``."""
    cdef double tsmall[3]
    cdef const double* tdata = NULL
    cdef Py_ssize_t nt = -1, count, bad
    cdef object _owner = None       # keeps tdata alive
    if t is not None:
        _owner = _vecs(t, 3, "t", tsmall, &tdata, &nt)
    count = _broadcast(nr, nt, rname, "t")
    if nr <= 1:
        b.rstep = 0
    if nt <= 1:
        b.tstep = 0
    else:
        b.tstep = 3
    b.t = tdata
    cdef cnp.ndarray out = _tfs_out(count)
    cdef double* o = <double*>cnp.PyArray_DATA(out)
    cdef Py_ssize_t total = 1 if count < 0 else count
    with nogil:
        bad = _build_loop(o, total, b)
    if bad >= 0:
        _build_error(b, bad if nr > 1 else 0, nr, rname)
    return out


cdef int _build_error(build_t* b, Py_ssize_t i, Py_ssize_t n, str rname) except -1:
    cdef const double* r = b.r + i * b.rstep
    cdef str item = _item(rname, n, i)
    if b.kind == B_QUAT:
        raise ValueError(f"{item} has zero norm; it does not represent a rotation")
    if b.kind == B_MATRIX:
        raise ValueError(f"{item} is not a rotation: {_rotation_problem(r, 3)}")
    if b.kind == B_TF:
        if pos_check_last_row(r, 4) != POS_STATUS_OK:
            raise ValueError(f"{item} is not homogeneous: {_last_row_problem(r, 4)}")
        raise ValueError(f"rotation part of {item} is not a rotation: "
                         f"{_rotation_problem(r, 4)}")
    raise ValueError(f"{item} is invalid")


cdef object _matrix_of(object obj):
    """``obj.as_matrix()`` for a rotation object (SciPy ``Rotation`` or
    ``RigidTransform``), else None."""
    if type(obj) is np.ndarray or type(obj) is list or type(obj) is tuple:
        return None
    meth = getattr(obj, "as_matrix", None)
    if meth is None or not callable(meth):
        return None
    return meth()


cdef object _rotations(object R, bint from_object, str shown, object t):
    """Transforms from (3, 3) / (N, 3, 3) rotation matrices ``R``, or also
    (4, 4) / (N, 4, 4) rigid transforms when ``R`` came from ``as_matrix()``
    (named ``shown``), checked, with translations ``t``."""
    cdef cnp.ndarray a = as_real_f64(R, shown)
    cdef cnp.npy_intp* dims = cnp.PyArray_DIMS(a)
    cdef int nd = cnp.PyArray_NDIM(a)
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    cdef int d = dims[nd - 1] if nd >= 2 else 0
    if not (nd in (2, 3) and dims[nd - 2] == d and (d == 3 or (d == 4 and from_object))):
        expected = ("(3, 3), (N, 3, 3), (4, 4) or (N, 4, 4)" if from_object
                    else "(3, 3) or (N, 3, 3)")
        raise ValueError(f"{shown} must have shape {expected}, got shape {(<object>a).shape}")
    _finite(a, shown)
    b.kind = B_MATRIX if d == 3 else B_TF
    b.r = <const double*>cnp.PyArray_DATA(a)
    b.rstep = d * d
    return _build(&b, dims[0] if nd == 3 else -1, t, shown)


# --------------------------------------------------------------------------- #
# Builders
# --------------------------------------------------------------------------- #

def translation(t):
    """Pure translation transforms.

    Parameters
    ----------
    t : array_like, shape (3,) or (N, 3)
        Translation (child origin expressed in the parent frame), or a stack.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        ``[[I, t], [0, 0, 0, 1]]`` as float64.

    Raises
    ------
    TypeError
        If ``t`` is None or not numeric.
    ValueError
        If ``t`` has the wrong shape or contains NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import translation
    >>> T = translation([1, 2, 3])
    >>> T
    array([[1., 0., 0., 1.],
           [0., 1., 0., 2.],
           [0., 0., 1., 3.],
           [0., 0., 0., 1.]])
    >>> T @ [0, 0, 0, 1]
    array([1., 2., 3., 1.])
    >>> translation(np.zeros((5, 3))).shape
    (5, 4, 4)
    """
    cdef double small[3]
    cdef cnp.ndarray out
    if _read_small(t, 3, small) and pos_check_finite(small, 3) == POS_STATUS_OK:
        out = _tfs_out(-1)
        pos_translation(<double*>cnp.PyArray_DATA(out), small)
        return out
    if t is None:
        raise TypeError("t must be a numeric array, got None")
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    b.kind = B_TRANSLATION
    b.r = NULL
    b.rstep = 0
    return _build(&b, -1, t, "t")


def from_rotation(R, t=None):
    """Transforms from rotation matrices and optional translations.

    Parameters
    ----------
    R : array_like, shape (3, 3) or (N, 3, 3), or object with ``as_matrix()``
        Rotation matrix or stack of them, or e.g. a SciPy ``Rotation`` (of one
        or N rotations). Each must be orthonormal with determinant +1 to
        within 1e-6; values are kept as given (no re-orthonormalisation: see
        :func:`orthonormalize`).
    t : array_like, shape (3,) or (N, 3), optional
        Translation(s), broadcast against the rotations. Defaults to zero.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        ``[[R, t], [0, 0, 0, 1]]`` as float64.

    Raises
    ------
    TypeError
        If an argument is None (``R`` only) or not numeric.
    ValueError
        If ``R`` is not a rotation, an argument has the wrong shape or
        contains NaN or inf, or the stacks do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_rotation
    >>> Rz = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]   # +90 degrees about z
    >>> T = from_rotation(Rz, [1, 0, 0])
    >>> T @ [1, 0, 0, 1]     # child x axis tip, seen from the parent
    array([1., 1., 0., 1.])
    >>> from_rotation(Rz, [[0, 0, 0], [0, 0, 1]]).shape
    (2, 4, 4)
    >>> from_rotation(np.diag([1, 1, -1]))
    Traceback (most recent call last):
    ...
    ValueError: R is not a rotation: determinant is -1: a reflection, not a rotation
    """
    m = _matrix_of(R)
    if m is None:
        return _rotations(R, False, "R", t)
    # Rotations only: a RigidTransform's own translation would clash with t
    # (from_scipy reads those).
    return _rotations(m, False, "R.as_matrix()", t)


def from_scipy(obj):
    """Transforms from a SciPy ``Rotation`` or ``RigidTransform``.

    Parameters
    ----------
    obj : Rotation or RigidTransform
        One or N rotations or rigid transforms (any object whose
        ``as_matrix()`` returns (3, 3), (N, 3, 3), (4, 4) or (N, 4, 4)).

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Homogeneous transforms, float64.

    Raises
    ------
    TypeError
        If ``obj`` has no ``as_matrix()`` method.
    ValueError
        If its matrices have another shape or are not rigid.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from ninpos.transforms import from_scipy
    >>> np.round(from_scipy(Rotation.from_rotvec([0, 0, np.pi / 2])), 6) + 0.0
    array([[ 0., -1.,  0.,  0.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  1.,  0.],
           [ 0.,  0.,  0.,  1.]])
    >>> from_scipy(Rotation.random(3, random_state=0)).shape
    (3, 4, 4)
    """
    m = _matrix_of(obj)
    if m is None:
        raise TypeError("obj must be a SciPy Rotation or RigidTransform (an object with "
                        f"as_matrix()), got {type(obj).__name__}; from_rotation takes "
                        "matrices")
    return _rotations(m, True, "obj.as_matrix()", None)


def from_quaternion(q, t=None, *, scalar_first=False):
    """Transforms from quaternions and optional translations.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternion(s), ``(x, y, z, w)`` by default or ``(w, x, y, z)`` if
        ``scalar_first``. Each is normalised first, as SciPy does.
    t : array_like, shape (3,) or (N, 3), optional
        Translation(s), broadcast against the rotations. Defaults to zero.
    scalar_first : bool, optional
        Whether the scalar part comes first. Default False.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Homogeneous transforms, float64.

    Raises
    ------
    TypeError
        If ``q`` is None or an argument is not numeric.
    ValueError
        If a quaternion has zero norm, an argument has the wrong shape or
        contains NaN or inf, or the stacks do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_quaternion
    >>> s = np.sqrt(0.5)
    >>> T = from_quaternion([0, 0, s, s], t=[0, 0, 1])   # +90 degrees about z
    >>> np.round(T, 6) + 0.0
    array([[ 0., -1.,  0.,  0.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  1.,  1.],
           [ 0.,  0.,  0.,  1.]])
    >>> bool(np.allclose(from_quaternion([2, 0, 0, 2]),
    ...                  from_quaternion([2, 2, 0, 0], scalar_first=True)))
    True
    """
    cdef double small[4]
    cdef double u[4]
    cdef const double* data
    cdef Py_ssize_t n
    cdef cnp.ndarray out
    cdef int sf = 1 if scalar_first else 0
    if t is None and _read_small(q, 4, small):
        if pos_quat_normalize(u, small, sf) == POS_STATUS_OK:
            out = _tfs_out(-1)
            pos_quat_to_tf(<double*>cnp.PyArray_DATA(out), u)
            return out
    _owner = _vecs(q, 4, "q", small, &data, &n)   # keeps data alive
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    b.kind = B_QUAT
    b.r = data
    b.rstep = 4
    b.scalar_first = sf
    return _build(&b, n, t, "q")


def from_rotvec(v, t=None):
    """Transforms from rotation vectors and optional translations.

    Parameters
    ----------
    v : array_like, shape (3,) or (N, 3)
        Rotation vector(s): rotation axis times angle in radians.
    t : array_like, shape (3,) or (N, 3), optional
        Translation(s), broadcast against the rotations. Defaults to zero.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Homogeneous transforms, float64.

    Raises
    ------
    TypeError
        If ``v`` is None or an argument is not numeric.
    ValueError
        If an argument has the wrong shape or contains NaN or inf, or the
        stacks do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_rotvec
    >>> T = from_rotvec([np.pi / 2, 0, 0])        # +90 degrees about x
    >>> np.round(T[:3, :3], 6) + 0.0
    array([[ 1.,  0.,  0.],
           [ 0.,  0., -1.],
           [ 0.,  1.,  0.]])
    >>> from_rotvec(np.zeros((5, 3))).shape
    (5, 4, 4)
    """
    cdef double small[3]
    cdef const double* data
    cdef Py_ssize_t n
    cdef cnp.ndarray out
    if t is None and is_plain_f64(v) and cnp.PyArray_NDIM(<cnp.ndarray>v) == 1 \
            and cnp.PyArray_DIMS(<cnp.ndarray>v)[0] == 3:
        data = <const double*>cnp.PyArray_DATA(<cnp.ndarray>v)
        if pos_check_finite(data, 3) == POS_STATUS_OK:
            out = _tfs_out(-1)
            pos_rotvec_to_tf(<double*>cnp.PyArray_DATA(out), data)
            return out
    _owner = _vecs(v, 3, "v", small, &data, &n)   # keeps data alive
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    b.kind = B_ROTVEC
    b.r = data
    b.rstep = 3
    return _build(&b, n, t, "v")


def from_euler(seq, angles, t=None, *, degrees=False):
    """Transforms from Euler angles and optional translations.

    Parameters
    ----------
    seq : str
        Axis sequence of 1 to 3 letters: lower case ``'xyz'`` for extrinsic,
        upper case ``'XYZ'`` for intrinsic rotations; adjacent axes must
        differ (``'zxz'`` is fine, ``'xxy'`` is not).
    angles : float or array_like, shape (k,) or (N, k) for k = len(seq)
        Angles, one per axis, or a stack. For a one-letter sequence a scalar
        or a ``(1,)`` array is one rotation, and an ``(N,)`` array with
        N >= 2 or an ``(N, 1)`` array is a stack; this does not depend on the
        installed SciPy.
    t : array_like, shape (3,) or (N, 3), optional
        Translation(s), broadcast against the rotations. Defaults to zero.
    degrees : bool, optional
        Whether ``angles`` are in degrees. Default False (radians).

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Homogeneous transforms, float64.

    Raises
    ------
    TypeError
        If ``seq`` is not a string or an argument is None or not numeric.
    ValueError
        If ``seq`` is invalid, the number of angles does not match it, an
        argument has the wrong shape or contains NaN or inf, or the stacks
        do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_euler
    >>> T = from_euler("ZYX", [90, 0, 0], t=[1, 2, 3], degrees=True)
    >>> np.round(T, 6) + 0.0
    array([[ 0., -1.,  0.,  1.],
           [ 1.,  0.,  0.,  2.],
           [ 0.,  0.,  1.,  3.],
           [ 0.,  0.,  0.,  1.]])
    >>> from_euler("z", [0, 90, 180], degrees=True).shape     # a stack of 3
    (3, 4, 4)
    >>> from_euler("xxy", [0, 0, 0])
    Traceback (most recent call last):
    ...
    ValueError: Expected consecutive axes to be different, got xxy
    """
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    cdef bint intrinsic
    cdef int k = _parse_seq(seq, False, b.axes, &intrinsic)
    cdef double small[3]
    cdef cnp.ndarray out
    cdef Py_ssize_t n
    cdef cnp.ndarray a
    cdef cnp.npy_intp* dims
    cdef int nd
    b.kind = B_EULER
    b.naxes = k
    b.intrinsic = intrinsic
    b.scale = DEG if degrees else 1.0
    if ((k == 1 and PyFloat_Check(angles) and _set1(small, angles))
            or _read_small(angles, k, small)):
        if pos_check_finite(small, k) != POS_STATUS_OK:
            raise ValueError("angles contains NaN or inf")
        if t is None:
            out = _tfs_out(-1)
            pos_euler_to_tf(<double*>cnp.PyArray_DATA(out), small, b.axes, k, intrinsic,
                            b.scale)
            return out
        b.r = small
        n = -1
    else:
        a = as_real_f64(angles, "angles")
        dims = cnp.PyArray_DIMS(a)
        nd = cnp.PyArray_NDIM(a)
        if k == 1 and (nd == 0 or (nd == 1 and dims[0] == 1)):
            n = -1
        elif k == 1 and nd == 1:
            n = dims[0]
        elif nd == 1 and dims[0] == k:
            n = -1
        elif nd == 2 and dims[1] == k:
            n = dims[0]
        else:
            expected = ("(), (1,), (N,) or (N, 1)" if k == 1 else f"({k},) or (N, {k})")
            raise ValueError(f"angles must have shape {expected} for seq {seq!r}, "
                             f"got shape {(<object>a).shape}")
        _finite(a, "angles")
        b.r = <const double*>cnp.PyArray_DATA(a)
    b.rstep = k
    return _build(&b, n, t, "angles")


def about_axis(axis, angle, t=None):
    """Rotations by ``angle`` about ``axis``: the motion of a revolute joint.

    Parameters
    ----------
    axis : array_like, shape (3,)
        Rotation axis (normalised here; right-handed rotation).
    angle : float or array_like, shape (N,)
        Angle in radians, or a stack of angles (one transform each).
    t : array_like, shape (3,) or (N, 3), optional
        Translation(s), broadcast against the rotations. Defaults to zero.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Homogeneous transforms, float64; equal to
        ``from_rotvec(angle * axis / |axis|, t)`` to rounding.

    Raises
    ------
    TypeError
        If an argument is None (``t`` excepted) or not numeric.
    ValueError
        If ``axis`` is zero, an argument has the wrong shape or contains NaN
        or inf, or the stacks do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import about_axis
    >>> np.round(about_axis([0, 0, 2], np.pi / 2, t=[1, 0, 0]), 6) + 0.0
    array([[ 0., -1.,  0.,  1.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  1.,  0.],
           [ 0.,  0.,  0.,  1.]])
    >>> about_axis([1, 0, 0], np.linspace(0, np.pi, 7)).shape
    (7, 4, 4)
    """
    cdef build_t b
    memset(&b, 0, sizeof(build_t))
    cdef double small[3]
    cdef double ang
    cdef const double* data
    cdef Py_ssize_t n
    cdef cnp.ndarray a
    cdef cnp.ndarray out
    owner = _vecs(axis, 3, "axis", small, &data, &n)
    if n != -1:
        raise ValueError(f"axis must have shape (3,), got shape {owner.shape}")
    if pos_unit_axis(b.axis, data) != POS_STATUS_OK:
        raise ValueError("axis has zero norm; it does not define a rotation axis")
    b.kind = B_AXIS
    b.scale = 1.0
    if PyFloat_Check(angle) or type(angle) is int:
        ang = angle
        if pos_check_finite(&ang, 1) != POS_STATUS_OK:
            raise ValueError("angle contains NaN or inf")
        if t is None:
            out = _tfs_out(-1)
            pos_about_axis(<double*>cnp.PyArray_DATA(out), b.axis, ang)
            return out
        b.r = &ang
        n = -1
    else:
        a = as_real_f64(angle, "angle")
        if cnp.PyArray_NDIM(a) == 0:
            n = -1
        elif cnp.PyArray_NDIM(a) == 1:
            n = cnp.PyArray_DIMS(a)[0]
        else:
            raise ValueError("angle must be a float or have shape (N,), "
                             f"got shape {(<object>a).shape}")
        _finite(a, "angle")
        b.r = <const double*>cnp.PyArray_DATA(a)
    b.rstep = 1
    return _build(&b, n, t, "angle")


# --------------------------------------------------------------------------- #
# Readers
# --------------------------------------------------------------------------- #

cdef cnp.ndarray _tf_input(object tf, str name, bint planar_ok, Py_ssize_t* n, int* dim):
    """Parse ``tf`` as one or N homogeneous matrices (finite, last row
    checked); a rotation object is read through :func:`from_scipy`."""
    cdef object m = _matrix_of(tf)
    cdef cnp.ndarray a
    if m is not None:
        a = _rotations(m, True, f"{name}.as_matrix()", None)
    else:
        a = as_real_f64(tf, name)
    cdef cnp.npy_intp* dims = cnp.PyArray_DIMS(a)
    cdef int nd = cnp.PyArray_NDIM(a)
    cdef int d = dims[nd - 1] if nd >= 2 else 0
    if not (nd in (2, 3) and dims[nd - 2] == d and (d == 4 or (d == 3 and planar_ok))):
        expected = ("(4, 4), (N, 4, 4), (3, 3) or (N, 3, 3)" if planar_ok
                    else "(4, 4) or (N, 4, 4)")
        raise ValueError(f"{name} must have shape {expected}, got shape {(<object>a).shape}")
    n[0] = dims[0] if nd == 3 else -1
    dim[0] = d
    _finite(a, name)
    cdef const double* p = <const double*>cnp.PyArray_DATA(a)
    cdef Py_ssize_t count = 1 if n[0] < 0 else n[0], i, bad = -1
    with nogil:
        for i in range(count):
            if pos_check_last_row(p + d * d * i, d) != POS_STATUS_OK:
                bad = i
                break
    if bad >= 0:
        raise ValueError(f"{_item(name, n[0], bad)} is not homogeneous: "
                         f"{_last_row_problem(p + d * d * bad, d)}")
    return a


cdef Py_ssize_t _read_loop(double* out, const double* m, Py_ssize_t count, int kind,
                           int* axes, int intrinsic, int scalar_first, double scale,
                           int* locked) noexcept nogil:
    """Read ``count`` (4, 4) transforms; return a failing index or -1."""
    cdef Py_ssize_t i
    cdef double q[4]
    cdef double err, det
    cdef double* o
    for i in range(count):
        if kind != R_ORTHONORMALIZE and pos_rotation_error(m, 4, &err, &det) != POS_STATUS_OK:
            return i
        if kind == R_QUAT:
            pos_tf_to_quat(q, m)
            o = out + 4 * i
            if scalar_first:
                o[0] = q[3]
                o[1] = q[0]
                o[2] = q[1]
                o[3] = q[2]
            else:
                o[0] = q[0]
                o[1] = q[1]
                o[2] = q[2]
                o[3] = q[3]
        elif kind == R_ROTVEC:
            pos_tf_to_quat(q, m)
            pos_quat_to_rotvec(out + 3 * i, q)
        elif kind == R_EULER:
            pos_tf_to_quat(q, m)
            o = out + 3 * i
            if pos_quat_to_euler(o, q, axes, intrinsic):
                locked[0] = 1
            if scale != 1.0:
                o[0] *= scale
                o[1] *= scale
                o[2] *= scale
        elif kind == R_ORTHONORMALIZE:
            o = out + 16 * i
            pos_nearest_rotation_quat(q, m, 4)
            pos_quat_to_tf(o, q)
            o[3] = m[3]
            o[7] = m[7]
            o[11] = m[11]
        m += 16
    return -1


cdef object _read(object tf, int kind, int width, int* axes, int intrinsic,
                  int scalar_first, double scale):
    """One reader over (4, 4) or (N, 4, 4): results of ``width`` doubles each
    (16 for a transform)."""
    cdef Py_ssize_t n, bad
    cdef int dim, locked = 0
    cdef cnp.ndarray a = _tf_input(tf, "tf", False, &n, &dim)
    cdef Py_ssize_t dims[3]
    cdef cnp.ndarray out
    if width == 16:
        out = _tfs_out(n)
    elif n < 0:
        dims[0] = width
        out = new_f64(1, dims)
    else:
        dims[0] = n
        dims[1] = width
        out = new_f64(2, dims)
    cdef const double* m = <const double*>cnp.PyArray_DATA(a)
    cdef double* o = <double*>cnp.PyArray_DATA(out)
    with nogil:
        bad = _read_loop(o, m, 1 if n < 0 else n, kind, axes, intrinsic, scalar_first, scale,
                         &locked)
    if bad >= 0:
        raise ValueError(f"rotation part of {_item('tf', n, bad)} is not a rotation: "
                         f"{_rotation_problem(m + 16 * bad, 4)}")
    if locked:
        warnings.warn("Gimbal lock detected. Setting third angle to zero since it is not "
                      "possible to uniquely determine all angles.", UserWarning, stacklevel=1)
    return out


def as_quaternion(tf, *, scalar_first=False):
    """Quaternions of the rotation parts of transforms.

    The sign is the one ``Rotation.from_matrix(R).as_quat()`` returns (SciPy's
    default, ``canonical=False``): the largest of ``|x|, |y|, |z|, |w|`` is
    made positive. Use ``-q`` for the other, equivalent quaternion.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4), or object with ``as_matrix()``
        Homogeneous transform(s) whose rotation block is a rotation to within
        1e-6, or a rotation object (treated as its rotation matrices).
    scalar_first : bool, optional
        Return ``(w, x, y, z)`` instead of ``(x, y, z, w)``. Default False.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternion(s), float64.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, is not homogeneous, contains NaN or inf
        or its rotation part is not a rotation.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import as_quaternion, from_rotvec
    >>> T = from_rotvec([0, 0, np.pi / 2])
    >>> np.round(as_quaternion(T), 6) + 0.0
    array([0.      , 0.      , 0.707107, 0.707107])
    >>> as_quaternion(np.eye(4), scalar_first=True)
    array([1., 0., 0., 0.])
    """
    return _read(tf, R_QUAT, 4, NULL, 0, 1 if scalar_first else 0, 1.0)


def as_rotvec(tf):
    """Rotation vectors of the rotation parts of transforms.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4), or object with ``as_matrix()``
        Homogeneous transform(s), or a rotation object.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Axis times angle in radians, with the angle in ``[0, pi]``, float64.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, is not homogeneous, contains NaN or inf
        or its rotation part is not a rotation.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import as_rotvec, from_euler
    >>> np.round(as_rotvec(from_euler("y", 30, degrees=True)), 6) + 0.0
    array([0.      , 0.523599, 0.      ])
    """
    return _read(tf, R_ROTVEC, 3, NULL, 0, 0, 1.0)


def as_euler(tf, seq, *, degrees=False):
    """Euler angles of the rotation parts of transforms.

    Uses SciPy's algorithm and returns the same angles as
    ``Rotation.from_matrix(R).as_euler(seq)``: the first and third angles lie
    in ``[-pi, pi]``; the second in ``[0, pi]`` for symmetric sequences such
    as ``'zxz'`` and in ``[-pi/2, pi/2]`` otherwise.

    At gimbal lock (second angle within 1e-7 rad of its singular value) only
    the sum or difference of the first and third angles is defined; like
    SciPy, one ``UserWarning`` is emitted per call (for a whole stack) and
    the third angle is set to zero.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4), or object with ``as_matrix()``
        Homogeneous transform(s), or a rotation object.
    seq : str
        Three-letter axis sequence, lower case extrinsic or upper case
        intrinsic, e.g. ``'xyz'``, ``'ZYX'``, ``'zxz'``.
    degrees : bool, optional
        Return degrees instead of radians. Default False.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Angles in the order of ``seq``, float64.

    Raises
    ------
    TypeError
        If ``seq`` is not a string or ``tf`` is None or not numeric.
    ValueError
        If ``seq`` is invalid, or ``tf`` has the wrong shape, is not
        homogeneous, contains NaN or inf or its rotation part is not a
        rotation.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import as_euler, from_euler
    >>> T = from_euler("ZYX", [30, 20, 10], degrees=True)
    >>> np.round(as_euler(T, "ZYX", degrees=True), 6) + 0.0
    array([30., 20., 10.])
    >>> np.round(as_euler(T, "xyz", degrees=True), 3) + 0.0
    array([10., 20., 30.])
    """
    cdef int axes[3]
    cdef bint intrinsic
    _parse_seq(seq, True, axes, &intrinsic)
    return _read(tf, R_EULER, 3, axes, intrinsic, 0, RAD if degrees else 1.0)


def orthonormalize(tf):
    """Rigid transforms with the nearest rotations to the given linear parts.

    The rotation is the one nearest in the Frobenius norm to the (3, 3)
    block of ``tf`` (its polar factor ``U V^T`` from the SVD, with the sign
    of the last singular direction flipped when the block is a reflection);
    the translation is kept. For matrices that drifted or were printed with
    few decimals.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4)
        Homogeneous matrices (last row ``0 0 0 1`` to within 1e-6).

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        Rigid transforms, float64.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, is not homogeneous or contains NaN or
        inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import orthonormalize
    >>> printed = [[0.866, -0.5, 0, 1], [0.5, 0.866, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]]
    >>> T = orthonormalize(printed)
    >>> bool(np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-15))
    True
    >>> np.round(T, 4) + 0.0
    array([[ 0.866, -0.5  ,  0.   ,  1.   ],
           [ 0.5  ,  0.866,  0.   ,  2.   ],
           [ 0.   ,  0.   ,  1.   ,  3.   ],
           [ 0.   ,  0.   ,  0.   ,  1.   ]])
    """
    return _read(tf, R_ORTHONORMALIZE, 16, NULL, 0, 0, 1.0)


def rotation_part(tf):
    """Copies of the rotation (linear) blocks of homogeneous matrices.

    The block is returned as stored; it is not checked for orthonormality.

    Parameters
    ----------
    tf : array_like, shape (4, 4), (N, 4, 4), (3, 3) or (N, 3, 3), or object with ``as_matrix()``
        Spatial ``(4, 4)`` or planar ``(3, 3)`` homogeneous matrices, or a
        rotation object.

    Returns
    -------
    ndarray, shape (3, 3), (N, 3, 3), (2, 2) or (N, 2, 2)
        New float64 array.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, a last row other than ``[0, ..., 0, 1]``
        or contains NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import rotation_part, translation
    >>> rotation_part(translation([1, 2, 3]))
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    >>> rotation_part([[0, -1, 5], [1, 0, 6], [0, 0, 1]])    # planar
    array([[ 0., -1.],
           [ 1.,  0.]])
    """
    cdef Py_ssize_t n
    cdef int d
    a = _tf_input(tf, "tf", True, &n, &d)
    return np.array(a[..., : d - 1, : d - 1], dtype=np.float64, order="C")


def translation_part(tf):
    """Copies of the translation columns of homogeneous matrices.

    Parameters
    ----------
    tf : array_like, shape (4, 4), (N, 4, 4), (3, 3) or (N, 3, 3), or object with ``as_matrix()``
        Spatial ``(4, 4)`` or planar ``(3, 3)`` homogeneous matrices, or a
        rotation object (whose translation is zero).

    Returns
    -------
    ndarray, shape (3,), (N, 3), (2,) or (N, 2)
        New float64 array.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, a last row other than ``[0, ..., 0, 1]``
        or contains NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import translation, translation_part
    >>> translation_part(translation([1, 2, 3]))
    array([1., 2., 3.])
    >>> translation_part([[0, -1, 5], [1, 0, 6], [0, 0, 1]])    # planar
    array([5., 6.])
    """
    cdef Py_ssize_t n
    cdef int d
    a = _tf_input(tf, "tf", True, &n, &d)
    return np.array(a[..., : d - 1, d - 1], dtype=np.float64, order="C")


# --------------------------------------------------------------------------- #
# Algebra
# --------------------------------------------------------------------------- #

def compose(*tfs):
    """Product of transforms, ``tfs[0] @ tfs[1] @ ...``, for singles and stacks.

    Parameters
    ----------
    *tfs : array_like, shape (4, 4) or (N, 4, 4)
        One or more homogeneous matrices (rigid or affine, last row
        ``0 0 0 1`` to within 1e-6) or stacks; stacks broadcast against each
        other and against single transforms.

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        The products, float64, with last row exactly ``0 0 0 1``.

    Raises
    ------
    TypeError
        If no transform is given, or one is None or not numeric.
    ValueError
        If a transform has the wrong shape, is not homogeneous or contains
        NaN or inf, or the stacks do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import about_axis, compose, translation
    >>> T = compose(translation([1, 0, 0]), about_axis([0, 0, 1], np.pi / 2))
    >>> np.round(T @ [1, 0, 0, 1], 6) + 0.0
    array([1., 1., 0., 1.])
    >>> compose(np.eye(4), translation(np.zeros((3, 3)))).shape
    (3, 4, 4)
    """
    if not tfs:
        raise TypeError("compose() needs at least one transform")
    cdef list arrays = []
    cdef Py_ssize_t count = -1, n, i, j, k = len(tfs)
    cdef int d
    cdef str name
    for j in range(k):
        name = f"tfs[{j}]"
        arrays.append(_tf_input(tfs[j], name, False, &n, &d))
        count = _broadcast(count, n, "tfs[0]" if j == 1 else f"tfs[0..{j - 1}]", name)
    cdef cnp.ndarray out = _tfs_out(count)
    cdef double* o = <double*>cnp.PyArray_DATA(out)
    cdef Py_ssize_t total = 1 if count < 0 else count
    cdef const double* p
    cdef Py_ssize_t step
    cdef cnp.ndarray a
    for j in range(k):
        a = <cnp.ndarray>arrays[j]
        p = <const double*>cnp.PyArray_DATA(a)
        step = 16 if cnp.PyArray_NDIM(a) == 3 and cnp.PyArray_DIMS(a)[0] > 1 else 0
        with nogil:
            if j == 0:
                for i in range(total):
                    memcpy(o + 16 * i, p + step * i, 12 * sizeof(double))
                    o[16 * i + 12] = 0.0
                    o[16 * i + 13] = 0.0
                    o[16 * i + 14] = 0.0
                    o[16 * i + 15] = 1.0
            else:
                for i in range(total):
                    tf_compose(o + 16 * i, o + 16 * i, p + step * i)
    return out


def invert(tf):
    """Inverses of transforms, for singles and stacks.

    A transform whose rotation part is a rotation to within 1e-6 (rigid) is
    inverted by transposition, ``[R^T | -R^T t]``; any other (affine) by the
    general inverse of its linear part.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4)
        Homogeneous matrices (last row ``0 0 0 1`` to within 1e-6).

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        The inverses, float64, with last row exactly ``0 0 0 1``.

    Raises
    ------
    TypeError
        If ``tf`` is None or not numeric.
    ValueError
        If ``tf`` has the wrong shape, is not homogeneous, contains NaN or
        inf, or is singular.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import about_axis, compose, invert
    >>> T = about_axis([0, 0, 1], 0.3, t=[1, 2, 3])
    >>> bool(np.allclose(compose(T, invert(T)), np.eye(4), atol=1e-15))
    True
    >>> invert(np.diag([1.0, 1.0, 0.0, 1.0]))
    Traceback (most recent call last):
    ...
    ValueError: tf is singular; it has no inverse
    """
    cdef Py_ssize_t n, i, bad = -1
    cdef int d
    cdef cnp.ndarray a = _tf_input(tf, "tf", False, &n, &d)
    cdef cnp.ndarray out = _tfs_out(n)
    cdef const double* p = <const double*>cnp.PyArray_DATA(a)
    cdef double* o = <double*>cnp.PyArray_DATA(out)
    cdef double m[16]
    cdef Py_ssize_t total = 1 if n < 0 else n
    with nogil:
        for i in range(total):
            memcpy(m, p + 16 * i, 12 * sizeof(double))
            m[12] = 0.0
            m[13] = 0.0
            m[14] = 0.0
            m[15] = 1.0
            if tf_check(m, POS_RIGID3) == 0:
                tf_invert_rigid(o + 16 * i, m)
            elif tf_invert_affine(o + 16 * i, m) != 0:
                bad = i
                break
    if bad >= 0:
        raise ValueError(f"{_item('tf', n, bad)} is singular; it has no inverse")
    return out


def _rigid_stack(tf, str what):
    """``tf``, a ``(4, 4)`` or ``(N, 4, 4)`` real array, as a checked float64
    ``(N, 4, 4)`` stack of rigid transforms (interop and ``interpolate``).

    The dtype rule of every array input (``traits.as_real_f64``); each item
    checked in one C loop by the nodes' rule (``tf_check`` for Rigid3:
    finite, last row ``0 0 0 1``, rotation part within 1e-6); the first bad
    one is named in the ``ValueError``.
    """
    cdef cnp.ndarray a = as_real_f64(tf, what)
    cdef int nd = cnp.PyArray_NDIM(a)
    cdef cnp.npy_intp* dims = cnp.PyArray_DIMS(a)
    if nd not in (2, 3) or dims[nd - 2] != 4 or dims[nd - 1] != 4:
        raise ValueError(f"{what} must have shape (4, 4) or (N, 4, 4), got "
                         f"{(<object>a).shape}")
    cdef const double* p = <const double*>cnp.PyArray_DATA(a)
    cdef Py_ssize_t count = dims[0] if nd == 3 else 1, i, bad = -1
    cdef int rc = 0
    with nogil:
        for i in range(count):
            rc = tf_check(p + 16 * i, POS_RIGID3)
            if rc != 0:
                bad = i
                break
    if bad >= 0:
        raise_status(rc, 0, f"{_item(what, count if nd == 3 else -1, bad)} is not a rigid "
                     f"transform:", p + 16 * bad)
    return a.reshape(count, 4, 4)


# --------------------------------------------------------------------------- #
# Private: the sine and cosine kernel, for the tests
# --------------------------------------------------------------------------- #

def _sincos(x):
    """``(sin(x), cos(x))`` by ``ninpos/src/pos_sincos.h`` on the current SIMD
    level (``ninpos._node._set_simd``), for a 1-D array of float64.

    The kernel of the builders and of the slerp (docs/design.md, "Sine and
    cosine"); private, for the tests.
    """
    cdef cnp.ndarray a = np.ascontiguousarray(x, dtype=np.float64)
    if cnp.PyArray_NDIM(a) != 1:
        raise ValueError(f"x must be 1-D, got shape {(<object>a).shape}")
    cdef Py_ssize_t dims[1]
    dims[0] = cnp.PyArray_DIMS(a)[0]
    cdef cnp.ndarray s = new_f64(1, dims)
    cdef cnp.ndarray c = new_f64(1, dims)
    cdef int simd = pos_simd_level()
    with nogil:
        pos_sincos_n_simd(<const double*>cnp.PyArray_DATA(a), <double*>cnp.PyArray_DATA(s),
                          <double*>cnp.PyArray_DATA(c), <long>dims[0], simd)
    return s, c
