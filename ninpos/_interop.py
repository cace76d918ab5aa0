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

``from_ros`` and ``to_ros`` live in ``ninpos._ros``, the one module of ROS
messages.  Rigid transforms are checked as the rest of ``ninpos.transforms`` checks
them (finite, last row ``0 0 0 1``, rotation block orthonormal with
determinant +1 to within 1e-6); a bad one raises ``ValueError``, never a
silently repaired matrix.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ninpos._ros import from_ros, to_ros

__all__ = ["from_ros", "to_ros", "to_scipy"]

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
    try:
        import scipy  # type: ignore[import-untyped, unused-ignore]
        from scipy.spatial import transform as st  # type: ignore[import-untyped, unused-ignore]
    except ImportError as e:
        raise ImportError("transforms.to_scipy needs SciPy: pip install scipy "
                          "(or 'ninpos[test]')") from e

    rigid = getattr(st, "RigidTransform", None)
    if rigid is None:
        raise ImportError(f"to_scipy needs scipy.spatial.transform.RigidTransform "
                          f"(SciPy >= 1.16); this is SciPy {scipy.__version__}")
    arr = _rigid_stack(tf, "tf")
    return rigid.from_matrix(arr[0] if np.ndim(tf) == 2 else arr)
