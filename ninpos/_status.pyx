# cython: language_level=3
"""Status codes into exceptions, and the ``hop_limit`` and ``stamp`` arguments.

The C kernels and walks never touch Python: they return a status code
(``POS_OK`` = 0; the codes are listed in docs/design.md, "Errors and status
codes").  Every Python entry point, the C API's ``pos_raise_status``
included, turns a code into an exception here, so that one code always
becomes the same exception with the same wording:

=========================  ========================================
code                       exception
=========================  ========================================
``POS_ERR_HOP_LIMIT``      ``HopLimitExceededError`` (names the limit)
``POS_ERR_SINGULAR``       ``ValueError``
``POS_ERR_NONFINITE`` ...  ``ValueError`` naming the defect
``POS_ERR_NOMEM``          ``MemoryError``
``POS_ERR_ZERO_NORM``      ``ValueError``
``POS_ERR_EXTRAPOLATION``  ``ExtrapolationError`` (a ``LookupError``)
``POS_ERR_KIND``           ``TypeError`` (C API: mismatched traits)
``POS_ERR_ARG``            ``ValueError`` (C API: bad argument)
=========================  ========================================
"""

from cpython.long cimport PyLong_AsLongAndOverflow

import operator

import numpy as np

from ninpos._kernels cimport (
    POS_ERR_ARG,
    POS_ERR_HOP_LIMIT,
    POS_ERR_KIND,
    POS_ERR_LAST_ROW,
    POS_ERR_NOMEM,
    POS_ERR_NONFINITE,
    POS_ERR_NOT_ORTHONORMAL,
    POS_ERR_NOT_PLANAR,
    POS_ERR_REFLECTION,
    POS_ERR_SINGULAR,
    POS_ORTHO_TOL,
    tf_ortho_deviation,
)

from ninpos.traits cimport real_dtype

from ninpos.errors import ExtrapolationError, HopLimitExceededError

cdef extern from "ninpos/src/pos_status.h":
    enum:
        POS_ERR_ZERO_NORM
        POS_ERR_EXTRAPOLATION

cdef str status_message(int rc):
    """What a transform check found, as the end of a sentence."""
    if rc == POS_ERR_NONFINITE:
        return "contains NaN or inf"
    if rc == POS_ERR_LAST_ROW:
        return "last row must be exactly 0 0 0 1 (0 0 1 for a planar transform)"
    if rc == POS_ERR_NOT_ORTHONORMAL:
        return f"rotation part is not orthonormal (|R^T R - I| > {POS_ORTHO_TOL:g})"
    if rc == POS_ERR_REFLECTION:
        return "rotation part has determinant -1 (a reflection, not a rotation)"
    if rc == POS_ERR_SINGULAR:
        return "is singular (not invertible)"
    if rc == POS_ERR_NOT_PLANAR:
        return "is not planar"
    if rc == POS_ERR_HOP_LIMIT:
        return "hop limit exceeded"
    if rc == POS_ERR_ZERO_NORM:
        return "has a zero norm (quaternion or rotation axis)"
    if rc == POS_ERR_EXTRAPOLATION:
        return "needs a stamp outside the samples held"
    return f"failed with status {rc}"


cdef int raise_status(int rc, long hop_limit, str what, const double* m=NULL) except -1:
    """Raise the exception the Python API documents for status ``rc``.

    ``what`` names the call or the argument (``"mapCS"``, ``"tf of Rigid3"``);
    ``m``, when given, is the rejected matrix, so that a rotation that is not
    orthonormal is reported with its deviation and the way out.
    """
    if rc == POS_ERR_HOP_LIMIT:
        raise HopLimitExceededError(hop_limit, what)
    if rc == POS_ERR_NOT_ORTHONORMAL and m != NULL:
        raise ValueError(
            f"{what} rotation part is not orthonormal: max |R^T R - I| = "
            f"{tf_ortho_deviation(m):.3g} > {POS_ORTHO_TOL:g}; "
            f"ninpos.transforms.orthonormalize(tf) gives the nearest rigid transform")
    if POS_ERR_SINGULAR <= rc <= POS_ERR_NOT_PLANAR or rc == POS_ERR_ZERO_NORM:
        raise ValueError(f"{what} {status_message(rc)}")
    if rc == POS_ERR_EXTRAPOLATION:
        raise_extrapolation(what, None, None, None, None)
    if rc == POS_ERR_NOMEM:
        raise MemoryError(what)
    if rc == POS_ERR_KIND:
        raise TypeError(f"{what}: mismatched traits or unknown kind")
    if rc == POS_ERR_ARG:
        raise ValueError(f"{what}: bad argument (NULL pointer, negative count or "
                         f"hop_limit={hop_limit})")
    raise RuntimeError(f"{what} {status_message(rc)}")


cdef long as_hop_limit(object hop_limit) except? -1:
    """``hop_limit`` as a C long: an integer >= 0 (not a bool, not a float)."""
    cdef int overflow = 0
    cdef long v
    if type(hop_limit) is not int:
        if isinstance(hop_limit, bool):
            raise TypeError("hop_limit must be an integer, got bool")
        try:
            hop_limit = operator.index(hop_limit)
        except TypeError:
            raise TypeError(f"hop_limit must be an integer, got "
                            f"{type(hop_limit).__name__}") from None
    v = PyLong_AsLongAndOverflow(hop_limit, &overflow)
    if overflow > 0:   # name the argument, not just "C long"
        raise OverflowError(f"hop_limit={hop_limit} is too large for a C long")
    if overflow < 0 or v < 0:
        raise ValueError(f"hop_limit must be >= 0, got {hop_limit}")
    return v


cdef int raise_extrapolation(str what, object frame, object stamp, object oldest,
                             object newest) except -1:
    """Raise ``ExtrapolationError`` for ``POS_ERR_EXTRAPOLATION``: ``frame``
    (a name, or None), the ``stamp`` asked and the range ``[oldest, newest]``
    that frame holds, each None when not known."""
    if frame is None and stamp is None:
        raise ExtrapolationError(f"{what} {status_message(POS_ERR_EXTRAPOLATION)}")
    label = repr(frame) if frame is not None else "<unnamed>"
    raise ExtrapolationError(
        f"{what}: no data at stamp {stamp!r} for frame {label}, which holds samples "
        f"from {oldest!r} to {newest!r}", frame=frame, stamp=stamp, oldest=oldest,
        newest=newest)


cdef double as_stamp(object stamp, str what) except? -1.0:
    """``stamp`` as a finite C double: one real number of seconds.

    A Python float or int, or a NumPy scalar or 0-d array of a dtype that
    transforms accept (``traits.real_dtype``: integers, float32, float64).
    ``TypeError`` for a bool, another dtype, a masked array, or an array of
    stamps (a list, a tuple or an ndarray of ``ndim >= 1``: one stamp was
    expected, however many it holds); ``ValueError`` for NaN or inf.
    """
    cdef double t
    if isinstance(stamp, float) or type(stamp) is int:
        t = stamp                   # float, np.float64 (a float subclass), int
    else:
        t = _other_stamp(stamp, what)
    if not (t - t == 0.0):
        raise ValueError(f"{what} must be finite, got {t!r}")
    return t


cdef double _other_stamp(object stamp, str what) except? -1.0:
    """The checks of ``as_stamp`` for anything but a float or an int."""
    if isinstance(stamp, bool) or isinstance(stamp, np.bool_):
        raise TypeError(f"{what} must be a real number of seconds, got bool")
    if isinstance(stamp, (list, tuple)) or (isinstance(stamp, np.ndarray) and stamp.ndim >= 1):
        shape = (f"of shape {np.shape(stamp)}" if isinstance(stamp, np.ndarray)
                 else f"of length {len(stamp)}")
        raise TypeError(f"{what}: one stamp was expected, an array was given "
                        f"({type(stamp).__name__} {shape})")
    if isinstance(stamp, np.ma.MaskedArray):
        raise TypeError(f"{what} must be a real number of seconds, got a masked array")
    if isinstance(stamp, (np.ndarray, np.generic)) and not real_dtype(stamp.dtype):
        raise TypeError(f"{what} must be a real number of seconds (integer, float32 or "
                        f"float64), got dtype {stamp.dtype}")
    try:
        return stamp
    except TypeError:
        raise TypeError(f"{what} must be a real number of seconds, got "
                        f"{type(stamp).__name__}") from None


cdef double as_cache_time(object value) except? -1.0:
    """``cache_time`` as a C double: a real number of seconds >= 0 (inf
    allowed; not a bool); the one rule, for ``Coordsys.cache_time`` and
    ``Frames(cache_time=)``."""
    cdef double v
    if isinstance(value, bool):
        raise TypeError("cache_time must be a real number of seconds, got bool")
    try:
        v = value
    except TypeError:
        raise TypeError(f"cache_time must be a real number of seconds, got "
                        f"{type(value).__name__}") from None
    if not (v >= 0.0):
        raise ValueError(f"cache_time must be >= 0 (inf allowed), got {value!r}")
    return v


def _check_cache_time(value):
    """``as_cache_time`` for the Python layer."""
    return as_cache_time(value)


def _check_stamp(stamp, what="stamp"):
    """``stamp`` as a float (None stays None): the rule of ``as_stamp`` for
    the Python layer (values and clouds)."""
    if stamp is None:
        return None
    return as_stamp(stamp, what)
