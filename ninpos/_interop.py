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
from ninpos._transforms import _rigid_stack  # type: ignore[attr-defined]

__all__ = ["from_ros", "to_ros", "to_scipy"]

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
    arr = _rigid_stack(tf, "tf")        # bad input is named first, whatever SciPy is here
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
    return rigid.from_matrix(arr[0] if np.ndim(tf) == 2 else arr)
