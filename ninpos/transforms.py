"""Build and read homogeneous transforms.

A rigid transform is stored as a float64 ``(4, 4)`` homogeneous matrix::

    T = [ R  | t ]      R: (3, 3) rotation matrix (orthonormal, det +1)
        [ 0 0 0 | 1 ]   t: (3,)  translation

Convention: a transform maps coordinates of a *child* frame into its *parent*
frame, ``p_parent = T @ p_child`` for homogeneous points ``[x, y, z, 1]``, i.e.
``p_parent = R @ p_child + t``. ``t`` is the child origin expressed in the
parent frame and the columns of ``R`` are the child axes expressed in the parent
frame.

Rotation conventions follow :class:`scipy.spatial.transform.Rotation` exactly:

* Quaternions are scalar-last ``(x, y, z, w)`` unless ``scalar_first=True``,
  in which case they are ``(w, x, y, z)``. Non-unit quaternions are normalised;
  a zero quaternion is an error.
* Rotation vectors are ``angle * axis`` with the angle in radians.
* Euler sequences are strings of axis letters: lower case (``'xyz'``) means
  extrinsic rotations about the fixed parent axes, upper case (``'ZYX'``)
  intrinsic rotations about the moving axes. Readers use SciPy's algorithm
  (Bernardes & Viollet 2022), including its gimbal-lock handling and its angle
  ranges.

Wherever a rotation is accepted, any object with an ``as_matrix()`` method
returning a ``(3, 3)`` matrix (for example a single SciPy ``Rotation``) may be
passed instead of an array. The readers (``as_*``, :func:`rotation_part` and
:func:`translation_part`) treat such an object as a pure-rotation transform.

All functions operate on a single transform and return new float64 arrays,
never views into their inputs. NaN or infinite input raises ``ValueError``.
"""

from __future__ import annotations

import math
import re
import warnings
from typing import Any

import numpy as np

__all__ = [
    "as_euler",
    "as_quaternion",
    "as_rotvec",
    "from_euler",
    "from_quaternion",
    "from_rotation",
    "from_rotvec",
    "rotation_part",
    "translation",
    "translation_part",
]

_ROTATION_ATOL = 1e-6
_GIMBAL_EPS = 1e-7
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


# --------------------------------------------------------------------------- #
# Input validation
# --------------------------------------------------------------------------- #


def _as_float(value: Any, name: str) -> np.ndarray:
    """Convert ``value`` to a new float64 array, rejecting non-numeric input."""
    if value is None:
        raise TypeError(f"{name} must be a numeric array, got None")
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except ValueError as exc:  # ragged nested sequences
        raise ValueError(f"{name} must be a rectangular numeric array: {exc}") from None
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    out = np.array(arr, dtype=np.float64, copy=True)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} contains NaN or inf")
    return out


def _as_shaped(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = _as_float(value, name)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    return arr


def _translation_arg(t: Any) -> np.ndarray:
    if t is None:
        return np.zeros(3)
    return _as_shaped(t, "t", (3,))


def _check_rotation(mat: np.ndarray, name: str) -> None:
    """Raise ValueError unless ``mat`` is orthonormal with determinant +1."""
    err = float(np.max(np.abs(mat.T @ mat - np.eye(3))))
    if err > _ROTATION_ATOL:
        raise ValueError(
            f"{name} is not a rotation: not orthonormal "
            f"(max |R^T R - I| = {err:.3g} > {_ROTATION_ATOL:g})"
        )
    det = float(np.linalg.det(mat))
    if abs(det - 1.0) > _ROTATION_ATOL:
        raise ValueError(f"{name} is not a rotation: determinant is {det:.6g}, expected +1")


def _rotation_arg(R: Any, name: str) -> np.ndarray:
    """Validated (3, 3) rotation matrix from an array or an ``as_matrix()`` object."""
    if callable(getattr(R, "as_matrix", None)):
        mat = _as_shaped(R.as_matrix(), f"{name}.as_matrix()", (3, 3))
    else:
        mat = _as_shaped(R, name, (3, 3))
    _check_rotation(mat, name)
    return mat


def _homogeneous_arg(tf: Any, name: str, *, planar: bool) -> np.ndarray:
    """Validated homogeneous matrix: (4, 4), or (3, 3) too if ``planar``."""
    if callable(getattr(tf, "as_matrix", None)):
        return from_rotation(_rotation_arg(tf, name))
    arr = _as_float(tf, name)
    allowed = [(4, 4), (3, 3)] if planar else [(4, 4)]
    if arr.shape not in allowed:
        expected = " or ".join(str(s) for s in allowed)
        raise ValueError(f"{name} must have shape {expected}, got shape {arr.shape}")
    n = arr.shape[0]
    bottom = np.zeros(n)
    bottom[-1] = 1.0
    if not np.allclose(arr[-1], bottom, rtol=0.0, atol=_ROTATION_ATOL):
        raise ValueError(
            f"{name} is not homogeneous: last row must be {bottom.tolist()}, "
            f"got {arr[-1].tolist()}"
        )
    return arr


def _transform_rotation(tf: Any) -> np.ndarray:
    """Validated (3, 3) rotation block of a (4, 4) transform."""
    arr = _homogeneous_arg(tf, "tf", planar=False)
    rot = arr[:3, :3].copy()
    _check_rotation(rot, "rotation part of tf")
    return rot


def _check_seq(seq: Any, *, reader: bool) -> tuple[list[int], bool]:
    """Validate an Euler sequence like SciPy; return (axis indices, intrinsic)."""
    if not isinstance(seq, str):
        raise TypeError(f"seq must be a str, got {type(seq).__name__}")
    n = len(seq)
    if reader and n != 3:
        raise ValueError(f"Expected 3 axes, got {seq}.")
    if not 1 <= n <= 3:
        raise ValueError(
            "Expected axis specification to be a non-empty string of up to 3 "
            f"characters, got {seq}"
        )
    intrinsic = re.fullmatch(r"[XYZ]{1,3}", seq) is not None
    extrinsic = re.fullmatch(r"[xyz]{1,3}", seq) is not None
    if not (intrinsic or extrinsic):
        raise ValueError(
            f"Expected axes from `seq` to be from ['x', 'y', 'z'] or ['X', 'Y', 'Z'], got {seq}"
        )
    if any(seq[i] == seq[i + 1] for i in range(n - 1)):
        raise ValueError(f"Expected consecutive axes to be different, got {seq}")
    return [_AXIS_INDEX[c] for c in seq.lower()], intrinsic


# --------------------------------------------------------------------------- #
# Quaternion kernels (scalar-last), ported from SciPy's Rotation. The order of
# floating-point operations follows SciPy's compiled backend, so results agree
# to the last bit in the common cases.
# --------------------------------------------------------------------------- #


def _norm(vec: np.ndarray) -> float:
    total = 0.0
    for value in vec:
        total += value * value
    return math.sqrt(total)


def _compose_quat(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    cross = np.cross(p[:3], q[:3])
    return np.array(
        [
            p[3] * q[0] + q[3] * p[0] + cross[0],
            p[3] * q[1] + q[3] * p[1] + cross[1],
            p[3] * q[2] + q[3] * p[2] + cross[2],
            p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2],
        ]
    )


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array(
        [
            [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
        ]
    )


def _matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation matrix with SciPy's sign choice (not canonical)."""
    # SciPy projects matrices that are not orthogonal to 1e-12 onto SO(3).
    if not np.all(np.isclose(m @ m.T, np.eye(3), atol=1e-12)):
        u, _, vt = np.linalg.svd(m)
        m = u @ vt
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    choice = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], trace]))
    if choice == 3:
        q = [m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], 1 + trace]
    else:
        i = choice
        j = (i + 1) % 3
        k = (j + 1) % 3
        q = [0.0] * 4
        q[i] = 1 - trace + 2 * m[i, i]
        q[j] = m[j, i] + m[i, j]
        q[k] = m[k, i] + m[i, k]
        q[3] = m[k, j] - m[j, k]
    qa = np.array(q)
    return qa / _norm(qa)


def _quat_canonical(q: np.ndarray) -> np.ndarray:
    for idx in (3, 0, 1, 2):
        if q[idx] != 0:
            return -q if q[idx] < 0 else q.copy()
    return q.copy()


def _quat_to_euler(q: np.ndarray, axes: list[int], intrinsic: bool) -> np.ndarray:
    """SciPy's quaternion-to-Euler algorithm (Bernardes & Viollet 2022)."""
    extrinsic = not intrinsic
    i, j, k = axes if extrinsic else axes[::-1]
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2
    if symmetric:
        a, b, c, d = q[3], q[i], q[j], q[k] * sign
    else:
        a = q[3] - q[j]
        b = q[i] + q[k] * sign
        c = q[j] + q[3]
        d = q[k] * sign - q[i]

    # math.atan2 and np.hypot are the C library's functions, as used by SciPy
    # (math.hypot and np.arctan2 can differ from them in the last bit).
    half_sum = math.atan2(b, a)
    half_diff = math.atan2(d, c)
    angles = np.zeros(3)
    angles[1] = 2 * math.atan2(float(np.hypot(c, d)), float(np.hypot(a, b)))
    first, third = (0, 2) if extrinsic else (2, 0)

    near_zero = abs(angles[1]) <= _GIMBAL_EPS
    near_pi = abs(angles[1] - math.pi) <= _GIMBAL_EPS
    regular = not (near_zero or near_pi)
    if not regular:
        warnings.warn(
            "Gimbal lock detected. Setting third angle to zero since it is not "
            "possible to uniquely determine all angles.",
            UserWarning,
            stacklevel=3,
        )
        angles[0] = 2 * half_sum if near_zero else 2 * half_diff * (-1 if extrinsic else 1)
        third_angle = angles[third]
    else:
        angles[first] = half_sum - half_diff
        third_angle = half_sum + half_diff
    if not symmetric:
        third_angle *= sign
        angles[1] -= math.pi / 2
    angles[third] = third_angle
    # Wrap into [-pi, pi] the way SciPy's compiled backend does (pi stays pi).
    angles[angles < -np.pi] += 2 * np.pi
    angles[angles > np.pi] -= 2 * np.pi
    return angles


# --------------------------------------------------------------------------- #
# Builders
# --------------------------------------------------------------------------- #


def translation(t: Any) -> np.ndarray:
    """Pure translation transform.

    Parameters
    ----------
    t : array_like, shape (3,)
        Translation (child origin expressed in the parent frame).

    Returns
    -------
    ndarray, shape (4, 4)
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
    """
    tf = np.eye(4)
    tf[:3, 3] = _as_shaped(t, "t", (3,))
    return tf


def from_rotation(R: Any, t: Any = None) -> np.ndarray:
    """Transform from a rotation matrix and an optional translation.

    Parameters
    ----------
    R : array_like, shape (3, 3), or object with ``as_matrix()``
        Rotation matrix, or e.g. a single SciPy ``Rotation``. It must be
        orthonormal with determinant +1 to within 1e-6; its values are kept as
        given (no re-orthonormalisation).
    t : array_like, shape (3,), optional
        Translation. Defaults to zero.

    Returns
    -------
    ndarray, shape (4, 4)
        ``[[R, t], [0, 0, 0, 1]]`` as float64.

    Raises
    ------
    TypeError
        If an argument is None (``R`` only) or not numeric.
    ValueError
        If ``R`` is not a rotation, or an argument has the wrong shape or
        contains NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_rotation
    >>> Rz = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]   # +90 degrees about z
    >>> T = from_rotation(Rz, [1, 0, 0])
    >>> T @ [1, 0, 0, 1]     # child x axis tip, seen from the parent
    array([1., 1., 0., 1.])
    >>> from_rotation(np.diag([1, 1, -1]))
    Traceback (most recent call last):
    ...
    ValueError: R is not a rotation: determinant is -1, expected +1
    """
    tf = np.eye(4)
    tf[:3, :3] = _rotation_arg(R, "R")
    tf[:3, 3] = _translation_arg(t)
    return tf


def from_quaternion(q: Any, t: Any = None, *, scalar_first: bool = False) -> np.ndarray:
    """Transform from a quaternion and an optional translation.

    Parameters
    ----------
    q : array_like, shape (4,)
        Quaternion, ``(x, y, z, w)`` by default or ``(w, x, y, z)`` if
        ``scalar_first``. It is normalised first, as SciPy does.
    t : array_like, shape (3,), optional
        Translation. Defaults to zero.
    scalar_first : bool, optional
        Whether the scalar part comes first. Default False.

    Returns
    -------
    ndarray, shape (4, 4)
        Homogeneous transform, float64.

    Raises
    ------
    TypeError
        If ``q`` is None or an argument is not numeric.
    ValueError
        If ``q`` has zero norm, or an argument has the wrong shape or contains
        NaN or inf.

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
    quat = _as_shaped(q, "q", (4,))
    if scalar_first:
        quat = np.roll(quat, -1)
    norm = _norm(quat)
    if norm == 0:
        raise ValueError("q has zero norm; it does not represent a rotation")
    tf = np.eye(4)
    tf[:3, :3] = _quat_to_matrix(quat / norm)
    tf[:3, 3] = _translation_arg(t)
    return tf


def from_rotvec(v: Any, t: Any = None) -> np.ndarray:
    """Transform from a rotation vector and an optional translation.

    Parameters
    ----------
    v : array_like, shape (3,)
        Rotation vector: rotation axis times angle in radians.
    t : array_like, shape (3,), optional
        Translation. Defaults to zero.

    Returns
    -------
    ndarray, shape (4, 4)
        Homogeneous transform, float64.

    Raises
    ------
    TypeError
        If ``v`` is None or an argument is not numeric.
    ValueError
        If an argument has the wrong shape or contains NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos.transforms import from_rotvec
    >>> T = from_rotvec([np.pi / 2, 0, 0])        # +90 degrees about x
    >>> np.round(T[:3, :3], 6) + 0.0
    array([[ 1.,  0.,  0.],
           [ 0.,  0., -1.],
           [ 0.,  1.,  0.]])
    """
    rotvec = _as_shaped(v, "v", (3,))
    angle = _norm(rotvec)
    if angle <= 1e-3:  # Taylor series of sin(angle / 2) / angle, as in SciPy
        angle2 = angle * angle
        scale = 0.5 - angle2 / 48 + angle2 * angle2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    quat = np.append(rotvec * scale, math.cos(angle / 2))
    tf = np.eye(4)
    tf[:3, :3] = _quat_to_matrix(quat)
    tf[:3, 3] = _translation_arg(t)
    return tf


def from_euler(seq: str, angles: Any, t: Any = None, *, degrees: bool = False) -> np.ndarray:
    """Transform from Euler angles and an optional translation.

    Parameters
    ----------
    seq : str
        Axis sequence of 1 to 3 letters: lower case ``'xyz'`` for extrinsic,
        upper case ``'XYZ'`` for intrinsic rotations; adjacent axes must
        differ (``'zxz'`` is fine, ``'xxy'`` is not).
    angles : array_like, shape (len(seq),)
        Angles, one per axis (a scalar is accepted for a single axis).
    t : array_like, shape (3,), optional
        Translation. Defaults to zero.
    degrees : bool, optional
        Whether ``angles`` are in degrees. Default False (radians).

    Returns
    -------
    ndarray, shape (4, 4)
        Homogeneous transform, float64.

    Raises
    ------
    TypeError
        If ``seq`` is not a string or an argument is None or not numeric.
    ValueError
        If ``seq`` is invalid, the number of angles does not match it, or an
        argument has the wrong shape or contains NaN or inf.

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
    >>> from_euler("xxy", [0, 0, 0])
    Traceback (most recent call last):
    ...
    ValueError: Expected consecutive axes to be different, got xxy
    """
    axes, intrinsic = _check_seq(seq, reader=False)
    ang = _as_float(angles, "angles")
    if ang.ndim == 0 and len(axes) == 1:
        ang = ang.reshape(1)
    if ang.shape != (len(axes),):
        raise ValueError(
            f"angles must have shape ({len(axes)},) for seq {seq!r}, got shape {ang.shape}"
        )
    if degrees:
        ang = np.deg2rad(ang)
    quat = None
    for axis, angle in zip(axes, ang, strict=True):
        elem = np.zeros(4)
        elem[3] = math.cos(angle / 2.0)
        elem[axis] = math.sin(angle / 2.0)
        if quat is None:
            quat = elem
        else:
            quat = _compose_quat(quat, elem) if intrinsic else _compose_quat(elem, quat)
    assert quat is not None  # for mypy: _check_seq refuses an empty sequence
    tf = np.eye(4)
    tf[:3, :3] = _quat_to_matrix(quat)
    tf[:3, 3] = _translation_arg(t)
    return tf


# --------------------------------------------------------------------------- #
# Readers
# --------------------------------------------------------------------------- #


def as_quaternion(tf: Any, *, scalar_first: bool = False) -> np.ndarray:
    """Quaternion of the rotation part of a transform.

    The sign is the one ``Rotation.from_matrix(R).as_quat()`` returns (SciPy's
    default, ``canonical=False``): the largest of ``|x|, |y|, |z|, |w|`` is
    made positive. Use ``-q`` for the other, equivalent quaternion.

    Parameters
    ----------
    tf : array_like, shape (4, 4), or object with ``as_matrix()``
        Homogeneous transform whose rotation block is a rotation to within
        1e-6, or a rotation object (treated as its rotation matrix).
    scalar_first : bool, optional
        Return ``(w, x, y, z)`` instead of ``(x, y, z, w)``. Default False.

    Returns
    -------
    ndarray, shape (4,)
        Unit quaternion, float64.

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
    quat = _matrix_to_quat(_transform_rotation(tf))
    return np.roll(quat, 1) if scalar_first else quat


def as_rotvec(tf: Any) -> np.ndarray:
    """Rotation vector of the rotation part of a transform.

    Parameters
    ----------
    tf : array_like, shape (4, 4), or object with ``as_matrix()``
        Homogeneous transform, or a rotation object.

    Returns
    -------
    ndarray, shape (3,)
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
    quat = _quat_canonical(_matrix_to_quat(_transform_rotation(tf)))
    ax_norm = _norm(quat[:3])
    angle = 2 * math.atan2(ax_norm, quat[3])
    if angle <= 1e-3:  # Taylor series of angle / sin(angle / 2), as in SciPy
        angle2 = angle * angle
        scale = 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    return scale * quat[:3]


def as_euler(tf: Any, seq: str, *, degrees: bool = False) -> np.ndarray:
    """Euler angles of the rotation part of a transform.

    Uses SciPy's algorithm and returns the same angles as
    ``Rotation.from_matrix(R).as_euler(seq)``: the first and third angles lie
    in ``[-pi, pi)``; the second in ``[0, pi]`` for symmetric sequences such
    as ``'zxz'`` and in ``[-pi/2, pi/2]`` otherwise.

    At gimbal lock (second angle within 1e-7 rad of its singular value) only
    the sum or difference of the first and third angles is defined; like
    SciPy, a ``UserWarning`` is emitted and the third angle is set to zero.

    Parameters
    ----------
    tf : array_like, shape (4, 4), or object with ``as_matrix()``
        Homogeneous transform, or a rotation object.
    seq : str
        Three-letter axis sequence, lower case extrinsic or upper case
        intrinsic, e.g. ``'xyz'``, ``'ZYX'``, ``'zxz'``.
    degrees : bool, optional
        Return degrees instead of radians. Default False.

    Returns
    -------
    ndarray, shape (3,)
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
    axes, intrinsic = _check_seq(seq, reader=True)
    quat = _matrix_to_quat(_transform_rotation(tf))
    angles = _quat_to_euler(quat, axes, intrinsic)
    return np.rad2deg(angles) if degrees else angles


def rotation_part(tf: Any) -> np.ndarray:
    """Copy of the rotation (linear) block of a homogeneous matrix.

    The block is returned as stored; it is not checked for orthonormality.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (3, 3), or object with ``as_matrix()``
        Spatial ``(4, 4)`` or planar ``(3, 3)`` homogeneous matrix, or a
        rotation object.

    Returns
    -------
    ndarray, shape (3, 3) or (2, 2)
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
    arr = _homogeneous_arg(tf, "tf", planar=True)
    n = arr.shape[0] - 1
    return arr[:n, :n].copy()


def translation_part(tf: Any) -> np.ndarray:
    """Copy of the translation column of a homogeneous matrix.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (3, 3), or object with ``as_matrix()``
        Spatial ``(4, 4)`` or planar ``(3, 3)`` homogeneous matrix, or a
        rotation object (whose translation is zero).

    Returns
    -------
    ndarray, shape (3,) or (2,)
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
    arr = _homogeneous_arg(tf, "tf", planar=True)
    n = arr.shape[0] - 1
    return arr[:n, n].copy()

from ninpos._interop import from_ros, from_scipy, to_ros, to_scipy  # noqa: E402

__all__ += ["from_ros", "from_scipy", "to_ros", "to_scipy"]
