# cython: language_level=3
"""Mapping point clouds: one transform applied to N quantities in C, without the GIL.

A cloud is an ``(N, d)`` array of float32 or float64, ``d`` = 3 (Rigid3,
Affine3, Offset3) or 2 (Rigid2), in any memory layout (C or Fortran order,
sliced with a step, negative strides).  ``cloud_kernel`` maps it through the
row-major homogeneous ``double[16]`` ``m``::

    point:   p' = R p + t        vector:  v' = R v      (R the linear part)

The last row of ``m`` (always ``0 0 0 1``) is never read, and a Rigid2
cloud uses only the top-left 2x2 block and ``(tx, ty)`` of its planar
embedding.  The arithmetic is done in the cloud's own dtype: a float32 cloud
uses the transform rounded to float32 once, so that the loop runs four lanes
to a 16-byte vector instead of converting every coordinate to double and
back (3x faster; results stay within a few float32 ulps of the float64 ones).

``cloud_kernel`` copies ``m`` into C locals, so that the compiler keeps the
twelve coefficients in registers (writes through ``out`` could otherwise alias
them), reads each point fully before writing it (``out`` may be ``src``
itself: in place), and allocates nothing: no temporary of size N.

Contiguous ``(N, 3)`` clouds run a hand-vectorised AVX kernel when the CPU
has AVX (run-time dispatch, no -march flag: the level is ``_node``'s, chosen
at import and forced to the portable loop with ``NINPOS_SIMD=portable`` or
``ninpos._node._set_simd("portable")``); it gives the same bits as the
portable loop for both dtypes (same operations in the same order, no FMA).

``cloud_input`` and ``cloud_map`` are the Python boundary: they check dtype,
shape and ``out`` once, then run the kernel inside ``with nogil:``, so other
Python threads keep running while a large cloud is mapped.  A cloud of more
than ``2**20`` rows is mapped in chunks of that many, with a check for
signals under the GIL between two: Ctrl-C interrupts a map of 1e8 points
within milliseconds (``KeyboardInterrupt``; ``out``, or the input in place,
is then partly written, and no tree is changed).  Each row is mapped by the
same arithmetic whatever chunk it falls in, so chunking changes no bit.

Input dtypes: float32 and float64 in native byte order are used as they are
(no copy).  Integer arrays (and nested sequences) are converted to float64
(a copy).  float16, long double, complex, bool, object and non-native byte
order raise ``TypeError``: silently widening them would hide a conversion
the caller should choose.
"""

cimport cython
cimport numpy as cnp
from cpython.exc cimport PyErr_CheckSignals
from libc.string cimport memcpy

import numpy as np

from ninpos._kernels cimport POS_RIGID2
from ninpos._node cimport pos_simd_level
from ninpos.traits cimport real_dtype

cnp.import_array()


# Contiguous (N, 3) clouds on CPUs with AVX (chosen per call from the level
# _node picked at import; see there for NINPOS_SIMD): the kernels are C, in
# ninpos/src/pos_cloud.h, and give the bits of the portable loop below.
cdef extern from "ninpos/src/pos_cloud.h":
    void pos_cloud3_d_avx(const double* s, double* o, Py_ssize_t n,
                          const double* c) noexcept nogil
    void pos_cloud3_f_avx(const float* s, float* o, Py_ssize_t n,
                          const float* c) noexcept nogil

__all__ = ["check_cloud_array", "map_array"]

cdef enum:
    # Rows mapped between two checks for Ctrl-C: a few milliseconds of work,
    # a multiple of every vector width (the bits do not depend on it).
    _CHUNK = 1 << 20


@cython.boundscheck(False)
@cython.wraparound(False)
cdef int cloud_map_contig3(const floating* s, floating* o, Py_ssize_t n, const double* m,
                           bint vector) noexcept nogil:
    """Map ``n`` contiguous 3-vectors ``s`` into ``o`` (may be the same memory).

    The kernel of every C-contiguous (N, 3) cloud, and of the C API's point
    maps: the AVX loop when the CPU has it, else a plain loop the compiler
    vectorises; both give the same bits.  Returns 0.
    """
    cdef Py_ssize_t i
    # The transform in locals, in the cloud's dtype (see the module docstring).
    cdef floating r00 = <floating>m[0], r01 = <floating>m[1], r02 = <floating>m[2]
    cdef floating r10 = <floating>m[4], r11 = <floating>m[5], r12 = <floating>m[6]
    cdef floating r20 = <floating>m[8], r21 = <floating>m[9], r22 = <floating>m[10]
    cdef floating t0 = <floating>m[3], t1 = <floating>m[7], t2 = <floating>m[11]
    cdef floating x, y, z
    cdef floating c[12]
    if vector:
        t0 = t1 = t2 = 0.0
    if pos_simd_level() >= 1:
        c[0], c[1], c[2], c[3] = r00, r01, r02, t0
        c[4], c[5], c[6], c[7] = r10, r11, r12, t1
        c[8], c[9], c[10], c[11] = r20, r21, r22, t2
        if floating is double:
            pos_cloud3_d_avx(s, o, n, c)
        else:
            pos_cloud3_f_avx(s, o, n, c)
        return 0
    for i in range(n):
        x = s[3 * i]
        y = s[3 * i + 1]
        z = s[3 * i + 2]
        o[3 * i] = <floating>(r00 * x + r01 * y + r02 * z + t0)
        o[3 * i + 1] = <floating>(r10 * x + r11 * y + r12 * z + t1)
        o[3 * i + 2] = <floating>(r20 * x + r21 * y + r22 * z + t2)
    return 0


cdef int cloud_kernel(const floating[:, :] src, floating[:, :] out, const double* m,
                      int d, bint vector) noexcept nogil:
    """Map every row of ``src`` into ``out`` (same shape; may be the same memory).

    Shapes are the caller's to check: ``src`` and ``out`` are ``(n, d)``.
    Returns 0.
    """
    cdef Py_ssize_t n = src.shape[0], i
    if n == 0:
        return 0
    # The transform in locals, in the cloud's dtype (see the module docstring).
    cdef floating r00 = <floating>m[0], r01 = <floating>m[1], r02 = <floating>m[2]
    cdef floating r10 = <floating>m[4], r11 = <floating>m[5], r12 = <floating>m[6]
    cdef floating r20 = <floating>m[8], r21 = <floating>m[9], r22 = <floating>m[10]
    cdef floating t0 = <floating>m[3], t1 = <floating>m[7], t2 = <floating>m[11]
    cdef floating x, y, z
    if vector:
        t0 = t1 = t2 = 0.0
    cdef Py_ssize_t isz = sizeof(floating)
    cdef Py_ssize_t ss0 = src.strides[0], ss1 = src.strides[1]
    cdef Py_ssize_t os0 = out.strides[0], os1 = out.strides[1]
    cdef const floating* s = &src[0, 0]
    cdef floating* o = &out[0, 0]
    cdef const char* sb = <const char*>s
    cdef char* ob = <char*>o

    if d == 3:
        if ss1 == isz and os1 == isz and ss0 == 3 * isz and os0 == 3 * isz:
            return cloud_map_contig3(s, o, n, m, vector)
        else:
            # Any strides, in bytes (negative strides and non-multiples of
            # the item size included).
            for i in range(n):
                x = (<const floating*>(sb + i * ss0))[0]
                y = (<const floating*>(sb + i * ss0 + ss1))[0]
                z = (<const floating*>(sb + i * ss0 + 2 * ss1))[0]
                (<floating*>(ob + i * os0))[0] = <floating>(r00 * x + r01 * y + r02 * z + t0)
                (<floating*>(ob + i * os0 + os1))[0] = <floating>(
                    r10 * x + r11 * y + r12 * z + t1)
                (<floating*>(ob + i * os0 + 2 * os1))[0] = <floating>(
                    r20 * x + r21 * y + r22 * z + t2)
    else:
        # Planar: the rotation about z and (tx, ty) of the embedding.
        if ss1 == isz and os1 == isz and ss0 == 2 * isz and os0 == 2 * isz:
            for i in range(n):
                x = s[2 * i]
                y = s[2 * i + 1]
                o[2 * i] = <floating>(r00 * x + r01 * y + t0)
                o[2 * i + 1] = <floating>(r10 * x + r11 * y + t1)
        else:
            for i in range(n):
                x = (<const floating*>(sb + i * ss0))[0]
                y = (<const floating*>(sb + i * ss0 + ss1))[0]
                (<floating*>(ob + i * os0))[0] = <floating>(r00 * x + r01 * y + t0)
                (<floating*>(ob + i * os0 + os1))[0] = <floating>(r10 * x + r11 * y + t1)
    return 0


cdef int _map_chunks(const floating[:, :] src, floating[:, :] out, const double* m, int d,
                     bint vector) except -1:
    """``cloud_kernel`` over the rows of ``src``, without the GIL, ``_CHUNK``
    rows at a time, checking for signals (Ctrl-C) with the GIL between two:
    a large map can be interrupted (``KeyboardInterrupt``, ``out`` partly
    written).  A cloud of one chunk or less is one kernel call, as before."""
    cdef Py_ssize_t n = src.shape[0], lo = 0, hi
    if n <= _CHUNK:
        with nogil:
            cloud_kernel(src, out, m, d, vector)
        return 0
    while lo < n:
        hi = min(lo + _CHUNK, n)
        with nogil:
            cloud_kernel(src[lo:hi], out[lo:hi], m, d, vector)
        lo = hi
        if lo < n:
            PyErr_CheckSignals()     # raises what a signal handler raised
    return 0


cdef cnp.ndarray cloud_input(object x, int qdim, str what):
    """``x`` as an ``(N, qdim)`` float32/float64 array, without a copy when it is one.

    Raises ``TypeError`` for a dtype that is not accepted (see the module
    docstring) and ``ValueError`` for a wrong shape.
    """
    cdef cnp.ndarray a
    if isinstance(x, np.ndarray):
        a = <cnp.ndarray>x
    else:
        try:
            a = np.asarray(x)
        except ValueError as exc:   # ragged nested sequences: as traits.as_real_f64
            raise ValueError(f"{what} must be a rectangular numeric array: {exc}") from None
        except TypeError as exc:
            raise TypeError(f"{what} must be a real numeric (N, {qdim}) array: {exc}") from None
    dt = a.dtype
    if not real_dtype(dt):      # the dtypes of every array input (traits.as_real_f64)
        raise TypeError(f"{what} must be a real numeric array, got dtype {dt} (integer, "
                        f"float32 or float64 expected)")
    if dt.kind == "f":
        if not dt.isnative:
            raise TypeError(f"{what} has non-native byte order (dtype {dt.str}); convert it "
                            f"with .astype({dt.newbyteorder('=').name})")
    else:
        a = a.astype(np.float64)    # documented: integers become float64 (a copy)
    if a.ndim != 2 or a.shape[1] != qdim:
        raise ValueError(f"{what} must have shape (N, {qdim}), got {(<object>a).shape}")
    return a


cdef int _check_out(cnp.ndarray src, object out) except -1:
    if not isinstance(out, np.ndarray):
        raise TypeError(f"out must be a numpy.ndarray, got {type(out).__name__}")
    cdef cnp.ndarray o = <cnp.ndarray>out
    if o.dtype != src.dtype:
        raise ValueError(f"out must have the dtype of the input ({src.dtype}), got {o.dtype}")
    if not o.dtype.isnative:
        raise ValueError(f"out has non-native byte order (dtype {o.dtype.str})")
    if (<object>o).shape != (<object>src).shape:
        raise ValueError(f"out must have the shape of the input {(<object>src).shape}, "
                         f"got {(<object>o).shape}")
    if not cnp.PyArray_ISWRITEABLE(o):
        raise ValueError("out is read-only")
    if o is src or src.shape[0] == 0:
        return 0
    # In place (the very same elements) is fine: each point is read before it
    # is written.  Any other overlap would read points already overwritten.
    if (cnp.PyArray_DATA(o) == cnp.PyArray_DATA(src)
            and o.strides[0] == src.strides[0] and o.strides[1] == src.strides[1]):
        return 0
    if np.may_share_memory(o, src):
        try:
            overlap = np.shares_memory(o, src, max_work=100_000)
        except np.exceptions.TooHardError:
            overlap = True
        if overlap:
            raise ValueError("out overlaps the input without being the input itself; "
                             "pass the input array for an in-place map, or a separate array")
    return 0


cdef cnp.ndarray cloud_map(const double* m, int kind, cnp.ndarray src, bint vector,
                           object out):
    """Map the checked cloud array ``src`` (see ``cloud_input``) into ``out`` (None:
    a new C-ordered array of its shape and dtype) and return ``out``.

    In chunks (``_map_chunks``): Ctrl-C raises ``KeyboardInterrupt`` within a
    chunk's time, leaving ``out`` partly written.  ``m`` is copied first, so
    that every chunk uses the same transform whatever runs between chunks
    (a signal handler, another thread updating a ``Bridge``)."""
    cdef int d = 2 if kind == POS_RIGID2 else 3
    cdef double mc[16]
    memcpy(mc, m, 16 * sizeof(double))
    cdef cnp.ndarray o
    if out is None:
        o = np.empty_like(src, order="C")
    else:
        _check_out(src, out)
        o = <cnp.ndarray>out
    cdef const double[:, :] s64
    cdef double[:, :] o64
    cdef const float[:, :] s32
    cdef float[:, :] o32
    if src.dtype.itemsize == 8:
        s64 = src
        o64 = o
        _map_chunks(s64, o64, mc, d, vector)
    else:
        s32 = src
        o32 = o
        _map_chunks(s32, o32, mc, d, vector)
    return o


def check_cloud_array(x, int qdim, str what="array"):
    """``x`` as an ``(N, qdim)`` float32 or float64 array (no copy when it already
    is one; integers are converted to float64)."""
    return cloud_input(x, qdim, what)


def map_array(tf16, array, *, int kind=0, bint vector=False, out=None):
    """Map an ``(N, d)`` array through a row-major 4x4 ``tf16`` (testing aid; the
    public way is ``mapCS(a, b)(array)``).  No validation of ``tf16``."""
    cdef double m[16]
    cdef cnp.ndarray t = np.ascontiguousarray(tf16, dtype=np.float64).reshape(16)
    cdef int i
    for i in range(16):
        m[i] = t[i]
    cdef int d = 2 if kind == POS_RIGID2 else 3
    return cloud_map(m, kind, cloud_input(array, d, "array"), vector, out)
