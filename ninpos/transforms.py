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

from typing import Any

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

# Interop with SciPy's RigidTransform and ROS messages (pure Python: they read
# other libraries' objects, not arrays).
from ninpos._interop import from_ros, to_ros, to_scipy  # noqa: E402

__all__ += ["from_ros", "to_ros", "to_scipy"]


def interpolate(tf0: Any, tf1: Any, s: Any) -> Any:
    """Rigid transforms between ``tf0`` and ``tf1``: the rotation by slerp on
    the shorter path, the translation linearly, at fractions ``s``.

    Parameters
    ----------
    tf0, tf1 : array_like, shape (4, 4) or (N, 4, 4)
        Rigid transforms (stacks broadcast against each other).
    s : float or array_like, shape (M,)
        Fractions: 0 gives ``tf0``, 1 gives ``tf1``; values outside [0, 1]
        extrapolate along the same path.  With ``(M,)`` fractions the
        transforms must be single or stacks of M.

    Returns
    -------
    ndarray
        ``(4, 4)``, or ``(K, 4, 4)`` for K the broadcast length.

    Raises
    ------
    ValueError
        Not rigid transforms, non-finite fractions, or lengths that do not
        broadcast.
    TypeError
        Arrays that are not real numbers (the rule of every array input).

    Notes
    -----
    The same interpolation as a node's history between two samples
    (docs/design.md, "Time"): quaternions of opposite sign are the same
    rotation, and the pair with the positive dot product is taken.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos import transforms
    >>> a = transforms.translation([0.0, 0.0, 0.0])
    >>> b = transforms.from_euler("z", 90, [2.0, 0.0, 0.0], degrees=True)
    >>> m = transforms.interpolate(a, b, 0.5)
    >>> np.round(m[:3, 3], 6), np.round(np.degrees(transforms.as_euler(m, "xyz")[2]), 6)
    (array([1., 0., 0.]), np.float64(45.0))
    """
    import numpy as np

    from ninpos._interop import _rigid_stack
    from ninpos.traits import as_real_f64

    a, b = _rigid_stack(tf0, "tf0"), _rigid_stack(tf1, "tf1")
    f = as_real_f64(s, "s")
    single = np.ndim(tf0) == 2 and np.ndim(tf1) == 2 and f.ndim == 0
    f = np.atleast_1d(f)
    if f.ndim != 1 or not np.isfinite(f).all():
        raise ValueError("interpolate: s must be finite fractions, a number or (M,)")
    try:
        n = np.broadcast_shapes((a.shape[0],), (b.shape[0],), f.shape)[0]
    except ValueError:
        raise ValueError(f"interpolate: stacks of {a.shape[0]}, {b.shape[0]} and "
                         f"{f.shape[0]} fractions do not broadcast") from None
    q0 = np.broadcast_to(as_quaternion(a), (n, 4))
    q1 = np.array(np.broadcast_to(as_quaternion(b), (n, 4)))
    f = np.broadcast_to(f, (n,))
    dot = np.einsum("ij,ij->i", q0, q1)
    q1[dot < 0] *= -1.0                           # the shorter path
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    small = theta < 1e-8
    sin_t = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - f, np.sin((1.0 - f) * theta) / sin_t)
    w1 = np.where(small, f, np.sin(f * theta) / sin_t)
    q = w0[:, None] * q0 + w1[:, None] * q1
    t = (1.0 - f)[:, None] * np.broadcast_to(a[:, :3, 3], (n, 3)) + \
        f[:, None] * np.broadcast_to(b[:, :3, 3], (n, 3))
    out = from_quaternion(q, t)
    return out[0] if single else out


def random(n: int | None = None, rng: Any = None) -> Any:
    """Random rigid transforms: rotations uniform over SO(3) (as SciPy's
    ``Rotation.random``: normalised Gaussian quaternions), translations
    standard normal in each coordinate.

    Parameters
    ----------
    n : int, optional
        How many; None gives one ``(4, 4)``.
    rng : numpy.random.Generator or int, optional
        The generator, or a seed for ``numpy.random.default_rng``.

    Returns
    -------
    ndarray
        ``(4, 4)`` or ``(n, 4, 4)``.

    Examples
    --------
    >>> from ninpos import transforms
    >>> transforms.random(3, rng=0).shape
    (3, 4, 4)
    """
    import numpy as np

    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer))
                          or n < 0):
        raise ValueError(f"random: n must be None or an integer >= 0, got {n!r}")
    gen = np.random.default_rng(rng)
    k = 1 if n is None else int(n)
    q = gen.standard_normal((k, 4))
    q[np.linalg.norm(q, axis=1) == 0.0] = (0.0, 0.0, 0.0, 1.0)
    out = from_quaternion(q, gen.standard_normal((k, 3)))
    return out[0] if n is None else out


__all__ += ["interpolate", "random"]
