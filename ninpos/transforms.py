"""Build and read homogeneous transforms, one at a time or in stacks.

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

Stacks: every builder takes one rotation or a stack of N (rotation vectors
``(N, 3)``, quaternions ``(N, 4)``, Euler angles ``(N, k)``, matrices
``(N, 3, 3)``, angles ``(N,)`` for :func:`about_axis`), and translations
``(3,)`` or ``(N, 3)`` broadcast against the rotations; a stack gives
``(N, 4, 4)``, a single value ``(4, 4)``. Every reader takes ``(4, 4)`` or
``(N, 4, 4)`` and returns the matching single value or stack. N = 0 works.

Wherever a rotation is accepted, any object with an ``as_matrix()`` method
returning ``(3, 3)`` or ``(N, 3, 3)`` matrices (a SciPy ``Rotation``) may be
passed instead of an array; :func:`from_scipy` also takes a SciPy
``RigidTransform``. The readers (``as_*``, :func:`rotation_part` and
:func:`translation_part`) treat a rotation object as pure-rotation transforms.

All functions return new float64 arrays, never views into their inputs, and
run in compiled code (the C kernels of ``ninpos/src/pos_rotations.h``).
Integer, float32 and float64 input is accepted; NaN or infinite input, a zero
quaternion or axis, and stacks that do not broadcast raise ``ValueError``,
naming the argument and the item of a stack; nothing is returned partially
filled. See ``docs/design.md``, "Transform helpers".
"""

from __future__ import annotations

from ninpos import _transforms
from ninpos._transforms import (
    about_axis,
    as_euler,
    as_quaternion,
    as_rotvec,
    compose,
    from_euler,
    from_quaternion,
    from_rotation,
    from_rotvec,
    from_scipy,
    invert,
    orthonormalize,
    rotation_part,
    translation,
    translation_part,
)

__all__ = [
    "about_axis",
    "as_euler",
    "as_quaternion",
    "as_rotvec",
    "compose",
    "from_euler",
    "from_quaternion",
    "from_rotation",
    "from_rotvec",
    "from_scipy",
    "invert",
    "orthonormalize",
    "rotation_part",
    "translation",
    "translation_part",
]

# The helpers are documented (and their examples doctested) as members of this
# module, where users find them.
for _name in __all__:
    getattr(_transforms, _name).__module__ = __name__
del _name
