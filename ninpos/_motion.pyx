# cython: language_level=3
"""Motion from the stamped samples of a path: the twists of ``Frames``.

``twist_series(a, b, stamps, dt)`` is the finite difference of two
``tf_series`` passes, at ``t1 = t - dt/2`` and ``t2 = t + dt/2``: with
``p1, R1`` and ``p2, R2`` the transforms from ``a`` to ``b`` at those times,
``v = (p2 - p1) / dt`` and ``w = log(R2 R1^T) / dt``, both in ``b``'s axes.
The rotation log is ``pos_tf_to_quat`` (Shepperd's method) then
``pos_quat_to_rotvec`` (a Taylor series near 0, ``atan2`` to pi), accurate
over the whole range.  The window stays inside the data of the path (the
stamps where every history on it has samples), shifted at either end.
"""

cimport numpy as cnp
from cpython.mem cimport PyMem_RawFree
from libc.math cimport atan2, sqrt

from ninpos._coordsys cimport Coordsys, as_end, coordsys_check_kinds, hop_extrapolation
from ninpos._kernels cimport POS_OK, POS_RIGID3
from ninpos._node cimport node_path, pos_hop, pos_node
from ninpos._status cimport POS_OFFSET_DEFAULT_HOP_LIMIT, raise_status
from ninpos._transform cimport _stamps_array

import numpy as np

from ninpos._transform import tf_series
from ninpos.errors import ExtrapolationError

cnp.import_array()

cdef extern from "ninpos/src/pos_rotations.h":
    void pos_tf_to_quat(double* q, const double* m16) noexcept nogil
    void pos_quat_to_rotvec(double* v, const double* q) noexcept nogil


cdef enum:
    _CHUNK = 8192       # ascending stamps of twist_series per pair of passes


cdef inline double* _f64(cnp.ndarray a) noexcept:
    return <double*>cnp.PyArray_DATA(a)


def twist_series(a, b, stamps, double dt, str what="twist_series"):
    """The twists ``(T, 6)`` (``v`` then ``w``) of ``a`` in ``b`` at each of
    ``stamps``, over windows of ``dt`` seconds (``dt > 0``, checked by the
    caller); see the module docstring.

    Raises ``ExtrapolationError`` when a stamp is outside the data of the
    path or the data spans less than ``dt``, ``TypeError`` for frames that
    are not Rigid3, ``ValueError`` for bad stamps."""
    cdef Coordsys src = as_end(a, b, "a")
    cdef Coordsys dst = as_end(b, a, "b")
    coordsys_check_kinds(src, dst)
    if src._kind != POS_RIGID3:
        raise TypeError(f"{what}: twists are of Rigid3 frames, got {src.traits.name}")
    cdef cnp.ndarray ts = _stamps_array(stamps)
    cdef Py_ssize_t T = ts.shape[0], k
    cdef double lo = -np.inf, hi = np.inf
    cdef bint have = _data_range(src, dst, ts, dt, &lo, &hi, what)
    cdef cnp.ndarray t1 = np.empty(T)
    cdef cnp.ndarray t2 = np.empty(T)
    cdef double* pt = _f64(ts)
    cdef double* p1 = _f64(t1)
    cdef double* p2 = _f64(t2)
    with nogil:
        for k in range(T):
            p1[k] = pt[k] - 0.5 * dt
            if have:        # shifted inside [lo, hi], keeping dt
                if p1[k] < lo:
                    p1[k] = lo
                if p1[k] > hi - dt:
                    p1[k] = hi - dt
            p2[k] = p1[k] + dt
            if have and p2[k] > hi:
                p2[k] = hi
    # Ascending stamps go in chunks whose transforms stay in the cache (two
    # passes over one big array each cost their page faults and misses);
    # other orders in one chunk, since each chunk copies the samples of its
    # whole time range.
    cdef Py_ssize_t C = T, c0, c1
    for k in range(T - 1):
        if pt[k + 1] < pt[k]:
            break
    else:
        C = min(T, _CHUNK)
    cdef cnp.ndarray out = np.empty((T, 6))
    cdef cnp.ndarray m1 = np.empty((max(C, 1), 4, 4))
    cdef cnp.ndarray m2 = np.empty((max(C, 1), 4, 4))
    cdef double* po = _f64(out)
    cdef const double* a1 = _f64(m1)
    cdef const double* a2 = _f64(m2)
    c0 = 0
    while c0 < T:
        c1 = min(T, c0 + C)
        tf_series(src, dst, t1[c0:c1], out=m1[:c1 - c0])
        tf_series(src, dst, t2[c0:c1], out=m2[:c1 - c0])
        with nogil:
            _twists(po + 6 * c0, a1, a2, p1 + c0, p2 + c0, c1 - c0)
        c0 = c1
    return out


cdef bint _data_range(Coordsys src, Coordsys dst, cnp.ndarray ts, double dt, double* lo,
                      double* hi, str what) except -1:
    """``[lo, hi]``: where every history on the path has samples; False
    when none has any (a static path).  ``ExtrapolationError`` when a stamp
    is outside it or it is shorter than ``dt``."""
    cdef pos_node* pa = &src.node.c if src.node is not None else NULL
    cdef pos_node* pb = &dst.node.c if dst.node is not None else NULL
    cdef pos_hop buf[32]
    cdef pos_hop* hops = buf
    cdef Py_ssize_t na = 0, nb = 0, i, ilo = -1, ihi = -1
    cdef int rc = node_path(pa, pb, POS_OFFSET_DEFAULT_HOP_LIMIT, buf, 32, &hops, &na, &nb)
    if rc != POS_OK:
        raise_status(rc, POS_OFFSET_DEFAULT_HOP_LIMIT, what)
    try:
        for i in range(na + nb):
            if hops[i].n == 0:
                continue
            if ilo < 0 or hops[i].oldest > lo[0]:
                lo[0] = hops[i].oldest
                ilo = i
            if ihi < 0 or hops[i].newest < hi[0]:
                hi[0] = hops[i].newest
                ihi = i
        if ilo < 0:
            return False
        if not hi[0] - lo[0] >= dt:
            raise ExtrapolationError(
                f"{what}: the data of the path spans {max(hi[0] - lo[0], 0.0)!r} s (from "
                f"{lo[0]!r} to {hi[0]!r}), less than dt={dt!r}", oldest=lo[0], newest=hi[0])
        if ts.shape[0]:
            if ts.min() < lo[0]:
                hop_extrapolation(src, dst, na, ilo, hops, ts.min(), what)
            if ts.max() > hi[0]:
                hop_extrapolation(src, dst, na, ihi, hops, ts.max(), what)
        return True
    finally:
        if hops != buf:
            PyMem_RawFree(hops)


cdef inline double _asin_ratio(double z) noexcept nogil:
    """``asin(s) / s`` for ``z = s^2 <= 1/64``: its Maclaurin series
    ``sum C(2n, n) / (4^n (2n + 1)) z^n`` to ``n = 8`` (the next term is
    below 6e-19 there), in Estrin's order (short dependency chains): what
    a rotation's angle over the sine of it is for small angles, without
    atan2's cost."""
    cdef double z2 = z * z
    cdef double z4 = z2 * z2
    return ((1.0 + z * (1.0 / 6.0)) + z2 * ((3.0 / 40.0) + z * (5.0 / 112.0))
            + z4 * (((35.0 / 1152.0) + z * (63.0 / 2816.0))
                    + z2 * ((231.0 / 13312.0) + z * (143.0 / 10240.0)))
            + z4 * z4 * (6435.0 / 557056.0))


cdef inline void _rotation_log(double* w, const double* r, double* q) noexcept nogil:
    """``w`` = the rotation vector of the rotation block of ``r`` (4x4).

    Below 2 pi / 3 from its skew part: with ``c = (tr R - 1) / 2 = cos t``
    and ``s = vee(R - R^T) / 2`` (``|s| = sin t``, along the axis),
    ``w = t / sin t * s``, ``t = atan2(|s|, c)`` (below 0.126 rad the
    series of ``asin(|s|) / |s|``, ``_asin_ratio``), which stays accurate
    there since ``sin t`` is away from 0 but for t -> 0, where ``s`` itself
    is exact.  Nearer pi,
    ``s`` vanishes while the axis does not: Shepperd's quaternion
    (``pos_tf_to_quat``) and its rotation vector, as transforms.as_rotvec."""
    cdef double c = 0.5 * (r[0] + r[5] + r[10] - 1.0)
    cdef double s0, s1, s2, sn, t, k
    if c > -0.5:
        s0 = 0.5 * (r[9] - r[6])
        s1 = 0.5 * (r[2] - r[8])
        s2 = 0.5 * (r[4] - r[1])
        sn = sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if sn < 0.125:          # t < 0.126: t / sin t = asin(sn) / sn, a series
            k = _asin_ratio(sn * sn)
        else:
            t = atan2(sn, c)
            k = t / sn
        w[0] = k * s0
        w[1] = k * s1
        w[2] = k * s2
        return
    pos_tf_to_quat(q, r)
    pos_quat_to_rotvec(w, q)


cdef void _twists(double* out, const double* m1, const double* m2, const double* t1,
                  const double* t2, Py_ssize_t T) noexcept nogil:
    """``out[k]`` = ((p2 - p1) / d, log(R2 R1^T) / d), ``d = t2 - t1``, for
    the 4x4 transforms ``m1[k]``, ``m2[k]``."""
    cdef double r[16]
    cdef double q[4]
    cdef double w[3]
    cdef const double* a
    cdef const double* b
    cdef double* o
    cdef double inv
    cdef Py_ssize_t k
    cdef int i, j
    for k in range(T):
        a = m1 + 16 * k
        b = m2 + 16 * k
        o = out + 6 * k
        inv = 1.0 / (t2[k] - t1[k])
        for i in range(3):
            o[i] = (b[4 * i + 3] - a[4 * i + 3]) * inv
            for j in range(3):      # (R2 R1^T)[i, j] = row i of R2 . row j of R1
                r[4 * i + j] = (b[4 * i] * a[4 * j] + b[4 * i + 1] * a[4 * j + 1]
                                + b[4 * i + 2] * a[4 * j + 2])
        _rotation_log(w, r, q)
        o[3] = w[0] * inv
        o[4] = w[1] * inv
        o[5] = w[2] * inv
