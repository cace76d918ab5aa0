# cython: language_level=3
"""Kernels on homogeneous transforms stored as row-major ``double[16]``.

Layout (row-major, ``m[4*i + j]`` is row i, column j)::

    [ R00 R01 R02 | t0 ]      p_dst = R @ p_src + t
    [ R10 R11 R12 | t1 ]
    [ R20 R21 R22 | t2 ]
    [  0   0   0  |  1 ]

Every transform that reaches a node has been validated to have the last row
exactly ``0 0 0 1`` (planar and translation-only transforms are embedded in
this form too), so the kernels never read or compute that row: composition
costs 36 multiplies instead of 64.

All functions here are ``inline`` and pure arithmetic, ``noexcept nogil``;
those that can fail return a status code (``POS_OK`` = 0) and never touch
Python.  The Python boundary turns the codes into exceptions.

The C parts (status codes, kinds, tolerances, accumulators) are the headers
``ninpos/src/pos_status.h`` and ``ninpos/src/pos_acc.h``: an extension that
cimports this file compiles with ``include_dirs=[ninpos.get_include()]``.
"""

from libc.math cimport fabs, isfinite, sqrt
from libc.string cimport memcpy

# Status codes, kinds and tolerances: C enums and macros of
# ninpos/src/pos_status.h (values and meaning are written there).  The one
# Cython declaration of the codes: every module cimports them from here (the
# opaque C API, ninpos/capi.pxd, redeclares them with a NINPOS_ prefix for
# code that may not cimport, and ninpos.capi checks the two agree).
cdef extern from "ninpos/src/pos_status.h":
    enum:
        POS_OK
        POS_ERR_HOP_LIMIT
        POS_ERR_SINGULAR
        POS_ERR_NONFINITE
        POS_ERR_LAST_ROW
        POS_ERR_NOT_ORTHONORMAL
        POS_ERR_REFLECTION
        POS_ERR_NOT_PLANAR
        POS_ERR_NOMEM
        POS_ERR_ZERO_NORM
        POS_ERR_EXTRAPOLATION
        POS_ERR_KIND
        POS_ERR_ARG
    # Kinds of transform (the traits ids stored in each node).
    enum:
        POS_RIGID3
        POS_AFFINE3
        POS_OFFSET3
        POS_RIGID2
    const double POS_ORTHO_TOL
    const double POS_SINGULAR_RTOL


# The 3x4 accumulators of the walks and the composition kernel, in C
# (ninpos/src/pos_acc.h): the portable pair (SSE2 on x86-64, scalars
# elsewhere) and the AVX accumulator chosen at run time by ``pos_cpu_simd()``
# (0 portable, 1 AVX), all bit-identical.  ``pos_acc4`` is used only inside
# the C walks and clouds, so it is not declared here.
# The rotation check (max |R^T R - I| and det R, row stride given), shared
# with the transform helpers.
cdef extern from "ninpos/src/pos_rotations.h":
    int pos_rotation_error(const double* m, int stride, double* err,
                           double* det) noexcept nogil

cdef extern from "ninpos/src/pos_acc.h":
    const bint POS_HAVE_SSE2
    const bint POS_HAVE_AVX_DISPATCH
    ctypedef struct pos_acc:
        pass
    void pos_acc_load(pos_acc* s, const double* m) noexcept nogil
    void pos_acc_store(double* out, const pos_acc* s) noexcept nogil
    void pos_acc_lmul(pos_acc* s, const double* a) noexcept nogil
    void pos_compose(double* out, const double* a, const double* b) noexcept nogil
    void pos_invert_rigid(double* out, const double* m) noexcept nogil
    int pos_cpu_simd() noexcept nogil


cdef inline void tf_identity(double* m) noexcept nogil:
    cdef int i
    for i in range(16):
        m[i] = 0.0
    m[0] = 1.0
    m[5] = 1.0
    m[10] = 1.0
    m[15] = 1.0


cdef inline void tf_copy(double* dst, const double* src) noexcept nogil:
    memcpy(dst, src, 16 * sizeof(double))


cdef inline void tf_compose(double* out, const double* a, const double* b) noexcept nogil:
    """``out = a @ b`` (``a`` after ``b``); ``out`` may alias ``a`` or ``b``."""
    pos_compose(out, a, b)


cdef inline void tf_invert_rigid(double* out, const double* m) noexcept nogil:
    """Inverse of ``[R | t]`` with R orthonormal: ``[R^T | -R^T t]``; may alias."""
    pos_invert_rigid(out, m)
    out[12] = 0.0
    out[13] = 0.0
    out[14] = 0.0
    out[15] = 1.0


cdef inline double tf_det3(const double* m) noexcept nogil:
    """Determinant of the linear (upper-left 3x3) part."""
    return (m[0] * (m[5] * m[10] - m[6] * m[9])
            - m[1] * (m[4] * m[10] - m[6] * m[8])
            + m[2] * (m[4] * m[9] - m[5] * m[8]))


cdef inline double tf_row_norm_product(const double* m) noexcept nogil:
    cdef double p = 1.0
    cdef int i
    for i in range(3):
        p *= sqrt(m[4 * i] * m[4 * i] + m[4 * i + 1] * m[4 * i + 1]
                  + m[4 * i + 2] * m[4 * i + 2])
    return p


cdef inline int tf_invert_affine(double* out, const double* m) noexcept nogil:
    """General inverse of ``[A | t]``: ``[A^-1 | -A^-1 t]``; may alias.

    Returns ``POS_ERR_SINGULAR`` (and leaves ``out`` untouched) when A is
    singular to working precision, never a silent NaN.
    """
    cdef double det = tf_det3(m)
    if not isfinite(det) or fabs(det) <= POS_SINGULAR_RTOL * tf_row_norm_product(m):
        return POS_ERR_SINGULAR
    cdef double r[12]
    cdef double inv = 1.0 / det
    # adjugate / det
    r[0] = (m[5] * m[10] - m[6] * m[9]) * inv
    r[1] = (m[2] * m[9] - m[1] * m[10]) * inv
    r[2] = (m[1] * m[6] - m[2] * m[5]) * inv
    r[4] = (m[6] * m[8] - m[4] * m[10]) * inv
    r[5] = (m[0] * m[10] - m[2] * m[8]) * inv
    r[6] = (m[2] * m[4] - m[0] * m[6]) * inv
    r[8] = (m[4] * m[9] - m[5] * m[8]) * inv
    r[9] = (m[1] * m[8] - m[0] * m[9]) * inv
    r[10] = (m[0] * m[5] - m[1] * m[4]) * inv
    cdef int i
    for i in range(3):
        r[4 * i + 3] = 0.0 - (r[4 * i] * m[3] + r[4 * i + 1] * m[7] + r[4 * i + 2] * m[11])
    for i in range(12):
        if not isfinite(r[i]):
            return POS_ERR_SINGULAR
    memcpy(out, r, 12 * sizeof(double))
    out[12] = 0.0
    out[13] = 0.0
    out[14] = 0.0
    out[15] = 1.0
    return POS_OK


cdef inline int tf_invert(double* out, const double* m, int kind) noexcept nogil:
    """Inverse for a transform of the given kind (rigid kinds transpose)."""
    if kind == POS_AFFINE3:
        return tf_invert_affine(out, m)
    tf_invert_rigid(out, m)
    return POS_OK


cdef inline void tf_apply_point(double* out, const double* m, const double* p) noexcept nogil:
    """``out = R p + t``; ``out`` may alias ``p``."""
    cdef double x = p[0], y = p[1], z = p[2]
    out[0] = m[0] * x + m[1] * y + m[2] * z + m[3]
    out[1] = m[4] * x + m[5] * y + m[6] * z + m[7]
    out[2] = m[8] * x + m[9] * y + m[10] * z + m[11]


cdef inline void tf_apply_vector(double* out, const double* m, const double* v) noexcept nogil:
    """``out = R v`` (free vectors are rotated, never translated); may alias."""
    cdef double x = v[0], y = v[1], z = v[2]
    out[0] = m[0] * x + m[1] * y + m[2] * z
    out[1] = m[4] * x + m[5] * y + m[6] * z
    out[2] = m[8] * x + m[9] * y + m[10] * z


cdef inline int tf_check(const double* m, int kind) noexcept nogil:
    """Status of ``m`` as a transform of ``kind`` (``POS_OK`` if acceptable)."""
    cdef int i
    cdef double s
    for i in range(16):
        if not isfinite(m[i]):
            return POS_ERR_NONFINITE
    if m[12] != 0.0 or m[13] != 0.0 or m[14] != 0.0 or m[15] != 1.0:
        return POS_ERR_LAST_ROW
    if kind == POS_AFFINE3:
        s = tf_det3(m)
        if fabs(s) <= POS_SINGULAR_RTOL * tf_row_norm_product(m):
            return POS_ERR_SINGULAR
        return POS_OK
    if kind == POS_RIGID2:
        if (m[2] != 0.0 or m[6] != 0.0 or m[8] != 0.0 or m[9] != 0.0
                or m[10] != 1.0 or m[11] != 0.0):
            return POS_ERR_NOT_PLANAR
    # R^T R = I within the tolerance (columns orthonormal), then det > 0: the
    # rotation kernels' one check (pos_rotation_error), its status as is.
    cdef double err, det
    return pos_rotation_error(m, 4, &err, &det)


cdef inline double tf_ortho_deviation(const double* m) noexcept nogil:
    """``max |R^T R - I|`` over the entries, R the rotation part (what
    ``tf_check`` compares with ``POS_ORTHO_TOL``)."""
    cdef double err, det
    pos_rotation_error(m, 4, &err, &det)
    return err
