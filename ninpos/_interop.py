"""Interop: SciPy rotations and rigid transforms, ROS transform messages.

Re-exported by ``ninpos.transforms``; imports neither SciPy nor any ROS
package unless given one of their objects.  (``transforms.from_scipy``, which
reads matrices, is compiled with the other builders.)

* ``to_scipy(tf)``: a ``(4, 4)`` or ``(N, 4, 4)`` rigid transform (or a
  Rigid3 ``CoordTf`` or ``Bridge``) to a SciPy ``RigidTransform``.
* ``from_ros(msg)``: anything shaped like ``geometry_msgs/Transform`` or
  ``TransformStamped`` (attributes or dict keys ``translation.{x,y,z}``,
  ``rotation.{x,y,z,w}``, under ``transform`` for the stamped one) to a
  ``(4, 4)``.
* ``to_ros(tf)``: a ``(4, 4)`` rigid transform to the plain dict
  ``{"translation": {"x", "y", "z"}, "rotation": {"x", "y", "z", "w"}}``.

Rigid transforms are checked as the rest of ``ninpos.transforms`` checks
them (finite, last row ``0 0 0 1``, rotation block orthonormal with
determinant +1 to within 1e-6); a bad one raises ``ValueError``, never a
silently repaired matrix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from numbers import Real
from typing import Any

import numpy as np

__all__ = ["from_ros", "to_ros", "to_scipy"]

# tf2 refuses a quaternion whose squared norm is further than this from 1
# (``QUATERNION_NORMALIZATION_TOLERANCE``), and normalises the others.
_QUAT_NORM2_TOL = 1e-2


def _rigid_stack(tf: Any, what: str) -> np.ndarray:
    """``tf`` as a checked float64 ``(N, 4, 4)`` stack of rigid transforms."""
    from ninpos import transforms as T

    arr = np.asarray(tf)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{what} must be a real (4, 4) or (N, 4, 4) array, got dtype "
                        f"{arr.dtype}")
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (4, 4):
        raise ValueError(f"{what} must have shape (4, 4) or (N, 4, 4), got {arr.shape}")
    stack = arr.reshape(-1, 4, 4)
    try:   # the whole stack checked in C
        return T.from_rotation(T.rotation_part(stack), T.translation_part(stack))
    except ValueError as exc:
        error = exc
    for i, m in enumerate(stack):   # name the first item that is not rigid
        try:
            T.from_rotation(T.rotation_part(m), T.translation_part(m))
        except ValueError as exc:
            error = exc
            if arr.ndim == 3:
                what = f"{what}[{i}]"
            break
    raise ValueError(f"{what} is not a rigid transform: {error}") from None


def to_scipy(tf: Any) -> Any:
    """A rigid transform (or a stack of them) as a SciPy ``RigidTransform``.

    Parameters
    ----------
    tf : array_like, shape (4, 4) or (N, 4, 4), or a Rigid3 CoordTf or Bridge
        Rigid transforms (a mapping gives its current matrix).

    Returns
    -------
    scipy.spatial.transform.RigidTransform
        Single for a ``(4, 4)``, a stack of N for ``(N, 4, 4)``.

    Raises
    ------
    ValueError
        A wrong shape, or a matrix that is not a rigid transform (NaN, last
        row, rotation block), naming which one.
    TypeError
        A non-numeric ``tf``.
    ImportError
        SciPy older than 1.16 (no ``RigidTransform``).

    Examples
    --------
    >>> from ninpos import transforms
    >>> rt = transforms.to_scipy(transforms.translation([1.0, 2.0, 3.0]))
    >>> rt.apply([0.0, 0.0, 0.0])
    array([1., 2., 3.])
    """
    import scipy  # type: ignore[import-untyped, unused-ignore]
    from scipy.spatial import transform as st  # type: ignore[import-untyped, unused-ignore]

    rigid = getattr(st, "RigidTransform", None)
    if rigid is None:
        raise ImportError(f"to_scipy needs scipy.spatial.transform.RigidTransform "
                          f"(SciPy >= 1.16); this is SciPy {scipy.__version__}")
    arr = _rigid_stack(tf, "tf")
    return rigid.from_matrix(arr[0] if np.ndim(tf) == 2 else arr)


def _get(obj: Any, key: str, path: str) -> Any:
    if isinstance(obj, Mapping):
        if key in obj:
            return obj[key]
    elif hasattr(obj, key):
        return getattr(obj, key)
    raise ValueError(f"the message has no field {path}")


def _number(obj: Any, key: str, path: str) -> float:
    v = _get(obj, key, path)
    if isinstance(v, bool) or not isinstance(v, Real):
        raise ValueError(f"the message field {path} must be a real number, got "
                         f"{type(v).__name__}")
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"the message field {path} is not finite ({f})")
    return f


def from_ros(msg: Any) -> np.ndarray:
    """A ``geometry_msgs/Transform`` or ``TransformStamped`` as a ``(4, 4)``.

    Parameters
    ----------
    msg : object or mapping
        Read through attributes or keys: ``translation.{x,y,z}`` and
        ``rotation.{x,y,z,w}``, under ``transform`` when the message has one
        (the stamped message; its header is not read).  rclpy and rospy
        messages, rosbags' dataclasses and plain dicts all qualify.

    Returns
    -------
    ndarray, shape (4, 4)
        float64.  The quaternion is normalised, as tf2 does.

    Raises
    ------
    ValueError
        A field is missing, not a real number or not finite (the message names
        it, e.g. ``transform.rotation.w``), or the quaternion's squared norm is
        more than 0.01 from 1 (tf2 refuses those too).

    Examples
    --------
    >>> from ninpos import transforms
    >>> msg = {"translation": {"x": 1.0, "y": 2.0, "z": 3.0},
    ...        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    >>> transforms.from_ros(msg)[:3, 3]
    array([1., 2., 3.])
    """
    from ninpos import transforms as T

    prefix = ""
    if (isinstance(msg, Mapping) and "transform" in msg) or (
            not isinstance(msg, Mapping) and hasattr(msg, "transform")):
        msg = _get(msg, "transform", "transform")
        prefix = "transform."
    tr = _get(msg, "translation", prefix + "translation")
    t = [_number(tr, k, f"{prefix}translation.{k}") for k in "xyz"]
    rot = _get(msg, "rotation", prefix + "rotation")
    q = [_number(rot, k, f"{prefix}rotation.{k}") for k in "xyzw"]
    n2 = math.fsum(c * c for c in q)
    if abs(n2 - 1.0) > _QUAT_NORM2_TOL:
        raise ValueError(f"the message field {prefix}rotation is not a unit quaternion "
                         f"(squared norm {n2:.6g})")
    return T.from_quaternion(q, t)


def to_ros(tf: Any) -> dict[str, dict[str, float]]:
    """A rigid ``(4, 4)`` as a plain ``geometry_msgs/Transform``-shaped dict.

    Parameters
    ----------
    tf : array_like, shape (4, 4), or a Rigid3 CoordTf or Bridge

    Returns
    -------
    dict
        ``{"translation": {"x", "y", "z"}, "rotation": {"x", "y", "z", "w"}}``
        of Python floats; the quaternion is unit, with SciPy's sign choice
        (see ``as_quaternion``).  ``from_ros`` reads it back.

    Raises
    ------
    ValueError
        A wrong shape, or a matrix that is not a rigid transform.
    TypeError
        A non-numeric ``tf``.

    Examples
    --------
    >>> from ninpos import transforms
    >>> transforms.to_ros(transforms.translation([1.0, 0.0, 0.0]))["translation"]
    {'x': 1.0, 'y': 0.0, 'z': 0.0}
    """
    from ninpos import transforms as T

    if np.ndim(tf) != 2:
        raise ValueError(f"to_ros takes one (4, 4) transform, got shape {np.shape(tf)}")
    m = _rigid_stack(tf, "tf")[0]
    q = T.as_quaternion(m)
    return {"translation": dict(zip("xyz", map(float, m[:3, 3]), strict=True)),
            "rotation": dict(zip("xyzw", map(float, q), strict=True))}
