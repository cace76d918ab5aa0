"""Benchmark cases of ``ninpos.transforms``, one table per helper.

Same shape as ``benchmarks.cases``: ``OPERATIONS`` maps an operation to
``(case function, size label, sizes)`` and ``python -m benchmarks`` runs them
with the others (``python -m benchmarks -k tf_`` runs these alone).  Size
``N = 1`` is a *single* call (a ``(3,)`` rotation vector in, a ``(4, 4)``
out); larger N are stacks, timed per call with ``per_call = N`` so the tables
give the time per transform.

Peers, on the same seeded data: SciPy's ``Rotation`` (which builds the 3x3
rotation only) and ``RigidTransform`` (4x4, SciPy >= 1.16), pytransform3d
where it has the function (its batch function for stacks), and NumPy written
by hand.  Every case returns its answer as ninpos would (a 4x4 stack, or the
quaternion / angles), so that the tests can check the peers agree.
"""

from __future__ import annotations

import numpy as np

from ninpos import transforms as tr

from benchmarks.cases import MODE, SEED, Case, Skip, _optional

if MODE == "tiny":
    SIZES = (1, 10)
elif MODE == "quick":
    SIZES = (1, 1000, 100_000)
else:
    SIZES = (1, 1000, 100_000, 1_000_000)

sst = _optional("scipy.spatial.transform")
pt3d_r = _optional("pytransform3d.rotations")
pt3d_b = _optional("pytransform3d.batch_rotations")
pt3d_t = _optional("pytransform3d.transformations")
pt3d_tj = _optional("pytransform3d.trajectories")

NO_SCIPY = Skip("SciPy not installed")
NO_RIGID = Skip("this SciPy has no RigidTransform (SciPy >= 1.16)")
NO_PT3D = Skip("pytransform3d not installed (pip install -e '.[bench]')")
PT3D_NO_BATCH = Skip("pytransform3d has no batch function for this")
SEQ = "xyz"


def _data(n):
    """Seeded rotation vectors, quaternions, angles, translations, matrices."""
    rng = np.random.default_rng(SEED + n)
    m = max(n, 1)
    v = rng.normal(size=(m, 3))
    q = rng.normal(size=(m, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    e = rng.uniform(-3, 3, size=(m, 3))
    t = rng.normal(size=(m, 3))
    angle = rng.uniform(-3, 3, size=m)
    tfs = tr.from_quaternion(q, t)
    if n == 1:
        return v[0], q[0], e[0], t[0], angle[0], tfs[0]
    return v, q, e, t, angle, tfs


def _embed(rot, t=None):
    """(…, 3, 3) rotations (and translations) as (…, 4, 4) transforms."""
    rot = np.asarray(rot)
    out = np.zeros(rot.shape[:-2] + (4, 4))
    out[..., :3, :3] = rot
    if t is not None:
        out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def _canon_quat(q):
    """Quaternions (x, y, z, w) with w >= 0, to compare across sign choices."""
    q = np.array(q, dtype=float)
    return q * np.where(q[..., 3:] < 0, -1.0, 1.0)


def _scipy_rigid(make_rot):
    if sst is None:
        return NO_SCIPY
    if not hasattr(sst, "RigidTransform"):
        return NO_RIGID
    return make_rot


def _np_rodrigues(v):
    """Rotation matrices of rotation vectors, by hand."""
    v = np.atleast_2d(v)
    angle = np.linalg.norm(v, axis=1)
    safe = np.where(angle > 0, angle, 1.0)
    k = v / safe[:, None]
    s, c = np.sin(angle), np.cos(angle)
    kx, ky, kz = k.T
    zero = np.zeros_like(kx)
    K = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], axis=1).reshape(-1, 3, 3)
    kk = k[:, :, None] * k[:, None, :]
    eye = np.eye(3)
    return c[:, None, None] * eye + s[:, None, None] * K + (1 - c)[:, None, None] * kk


def _np_quat_matrix(q):
    q = np.atleast_2d(q)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(-1, 3, 3)


def _np_euler_xyz(e):
    """Extrinsic x, then y, then z: R = Rz @ Ry @ Rx."""
    e = np.atleast_2d(e)
    out = np.broadcast_to(np.eye(3), (len(e), 3, 3)).copy()
    for col, (i, j) in zip(range(3), ((1, 2), (2, 0), (0, 1)), strict=True):
        c, s = np.cos(e[:, col]), np.sin(e[:, col])
        r = np.broadcast_to(np.eye(3), (len(e), 3, 3)).copy()
        r[:, i, i] = c
        r[:, j, j] = c
        r[:, i, j] = -s
        r[:, j, i] = s
        out = r @ out
    return out


def _single(n, stack_result):
    return stack_result[0] if n == 1 else stack_result


# --------------------------------------------------------------------------- #
# Builders
# --------------------------------------------------------------------------- #


def tf_translation(n):
    """translation(t): a (4, 4) per translation."""
    _v, _q, _e, t, _a, _tfs = _data(n)
    per = n
    cases = {"ninpos": Case(lambda: tr.translation(t), per)}

    def np_fn():
        out = np.zeros((n, 4, 4)) if n > 1 else np.eye(4)
        if n > 1:
            out[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
            out[:, :3, 3] = t
        else:
            out[:3, 3] = t
        return out

    cases["numpy"] = Case(np_fn, per)
    rigid = _scipy_rigid(None)
    cases["scipy RigidTransform"] = rigid if isinstance(rigid, Skip) else Case(
        lambda: sst.RigidTransform.from_translation(t).as_matrix(), per)
    if pt3d_t is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_t.transform_from(np.eye(3), t), per)
    else:
        pqs = np.zeros((n, 7))
        pqs[:, :3] = t
        pqs[:, 3] = 1.0
        cases["pytransform3d"] = Case(lambda: pt3d_tj.transforms_from_pqs(pqs), per)
    return cases


def tf_from_rotvec(n):
    """from_rotvec(v): a (4, 4) per rotation vector."""
    v, *_ = _data(n)
    cases = {"ninpos": Case(lambda: tr.from_rotvec(v), n)}
    cases["numpy"] = Case(lambda: _single(n, _embed(_np_rodrigues(v))), n)
    if sst is None:
        cases["scipy Rotation"] = NO_SCIPY
    else:
        fn = lambda: sst.Rotation.from_rotvec(v).as_matrix()  # noqa: E731
        cases["scipy Rotation"] = Case(fn, n, answer=lambda: _embed(fn()))
    rigid = _scipy_rigid(None)
    cases["scipy RigidTransform"] = rigid if isinstance(rigid, Skip) else Case(
        lambda: sst.RigidTransform.from_rotation(sst.Rotation.from_rotvec(v)).as_matrix(), n)
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(
            lambda: pt3d_t.transform_from(pt3d_r.matrix_from_compact_axis_angle(v), np.zeros(3)),
            n)
    else:
        fn3 = lambda: pt3d_b.matrices_from_compact_axis_angles(v)  # noqa: E731
        cases["pytransform3d"] = Case(fn3, n, answer=lambda: _embed(fn3()))
    return cases


def tf_from_rotvec_t(n):
    """from_rotvec(v, t): rotation vector and translation to a (4, 4)."""
    v, _q, _e, t, _a, _tfs = _data(n)
    cases = {"ninpos": Case(lambda: tr.from_rotvec(v, t), n)}
    cases["numpy"] = Case(lambda: _single(n, _embed(_np_rodrigues(v), t)), n)
    rigid = _scipy_rigid(None)
    cases["scipy RigidTransform"] = rigid if isinstance(rigid, Skip) else Case(
        lambda: sst.RigidTransform.from_components(t, sst.Rotation.from_rotvec(v)).as_matrix(),
        n)
    return cases


def tf_from_quaternion(n):
    """from_quaternion(q): a (4, 4) per quaternion (x, y, z, w)."""
    _v, q, *_ = _data(n)
    cases = {"ninpos": Case(lambda: tr.from_quaternion(q), n)}
    cases["numpy"] = Case(lambda: _single(n, _embed(_np_quat_matrix(q))), n)
    if sst is None:
        cases["scipy Rotation"] = NO_SCIPY
    else:
        fn = lambda: sst.Rotation.from_quat(q).as_matrix()  # noqa: E731
        cases["scipy Rotation"] = Case(fn, n, answer=lambda: _embed(fn()))
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        wxyz = np.roll(q, 1)
        cases["pytransform3d"] = Case(
            lambda: pt3d_t.transform_from(pt3d_r.matrix_from_quaternion(wxyz), np.zeros(3)), n)
    else:
        pqs = np.zeros((n, 7))
        pqs[:, 3:] = np.roll(q, 1, axis=1)
        cases["pytransform3d"] = Case(lambda: pt3d_tj.transforms_from_pqs(pqs), n)
    return cases


def tf_from_euler(n):
    """from_euler("xyz", angles): a (4, 4) per three extrinsic angles."""
    _v, _q, e, *_ = _data(n)
    cases = {"ninpos": Case(lambda: tr.from_euler(SEQ, e), n)}
    cases["numpy"] = Case(lambda: _single(n, _embed(_np_euler_xyz(e))), n)
    if sst is None:
        cases["scipy Rotation"] = NO_SCIPY
    else:
        fn = lambda: sst.Rotation.from_euler(SEQ, e).as_matrix()  # noqa: E731
        cases["scipy Rotation"] = Case(fn, n, answer=lambda: _embed(fn()))
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        fn1 = lambda: pt3d_r.matrix_from_euler(e, 0, 1, 2, True)  # noqa: E731
        cases["pytransform3d"] = Case(fn1, n, answer=lambda: _embed(fn1()))
    else:
        fn3 = lambda: pt3d_b.active_matrices_from_extrinsic_euler_angles(0, 1, 2, e)  # noqa
        cases["pytransform3d"] = Case(fn3, n, answer=lambda: _embed(fn3()))
    return cases


def tf_from_rotation(n):
    """from_rotation(R, t): checked (3, 3) rotation and translation to a (4, 4)."""
    _v, _q, _e, t, _a, tfs = _data(n)
    rot = np.ascontiguousarray(tfs[..., :3, :3])
    cases = {"ninpos": Case(lambda: tr.from_rotation(rot, t), n)}
    cases["numpy"] = Case(lambda: _embed(rot, t), n)
    rigid = _scipy_rigid(None)
    cases["scipy RigidTransform"] = rigid if isinstance(rigid, Skip) else Case(
        lambda: sst.RigidTransform.from_components(t, sst.Rotation.from_matrix(rot)).as_matrix(),
        n)
    if pt3d_t is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_t.transform_from(rot, t), n)
    else:
        cases["pytransform3d"] = PT3D_NO_BATCH
    return cases


def tf_about_axis(n):
    """about_axis(axis, angle): a revolute joint's (4, 4) per angle."""
    _v, _q, _e, _t, angle, _tfs = _data(n)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    cases = {"ninpos": Case(lambda: tr.about_axis(axis, angle), n)}
    cases["numpy"] = Case(lambda: _single(n, _embed(_np_rodrigues(np.outer(
        np.atleast_1d(angle), axis)))), n)
    if sst is None:
        cases["scipy Rotation"] = NO_SCIPY
    else:
        fn = lambda: sst.Rotation.from_rotvec(np.multiply.outer(angle, axis)).as_matrix()  # noqa
        cases["scipy Rotation"] = Case(fn, n, answer=lambda: _embed(fn()))
    return cases


# --------------------------------------------------------------------------- #
# Readers and algebra
# --------------------------------------------------------------------------- #


def tf_as_quaternion(n):
    """as_quaternion(tf): (x, y, z, w) of each checked (4, 4)."""
    *_, tfs = _data(n)
    rot = np.ascontiguousarray(tfs[..., :3, :3])
    cases = {"ninpos": Case(lambda: tr.as_quaternion(tfs), n,
                            answer=lambda: _canon_quat(tr.as_quaternion(tfs)))}
    if sst is None:
        cases["scipy Rotation"] = NO_SCIPY
    else:
        fn = lambda: sst.Rotation.from_matrix(rot).as_quat()  # noqa: E731
        cases["scipy Rotation"] = Case(fn, n, answer=lambda: _canon_quat(fn()))
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    else:
        fn3 = ((lambda: pt3d_r.quaternion_from_matrix(rot)) if n == 1
               else (lambda: pt3d_b.quaternions_from_matrices(rot)))
        cases["pytransform3d"] = Case(fn3, n, answer=lambda: _canon_quat(np.roll(fn3(), -1, -1)))
    return cases


def tf_as_rotvec(n):
    """as_rotvec(tf): rotation vector of each checked (4, 4)."""
    *_, tfs = _data(n)
    rot = np.ascontiguousarray(tfs[..., :3, :3])
    cases = {"ninpos": Case(lambda: tr.as_rotvec(tfs), n)}
    cases["scipy Rotation"] = NO_SCIPY if sst is None else Case(
        lambda: sst.Rotation.from_matrix(rot).as_rotvec(), n)
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_r.compact_axis_angle_from_matrix(rot), n)
    else:
        def fn3():
            aa = pt3d_b.axis_angles_from_matrices(rot)
            return aa[:, :3] * aa[:, 3:]
        cases["pytransform3d"] = Case(fn3, n)
    return cases


def tf_as_euler(n):
    """as_euler(tf, "xyz"): three extrinsic angles of each checked (4, 4)."""
    *_, tfs = _data(n)
    rot = np.ascontiguousarray(tfs[..., :3, :3])
    cases = {"ninpos": Case(lambda: tr.as_euler(tfs, SEQ), n)}
    cases["scipy Rotation"] = NO_SCIPY if sst is None else Case(
        lambda: sst.Rotation.from_matrix(rot).as_euler(SEQ), n)
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_r.euler_from_matrix(rot, 0, 1, 2, True), n)
    else:
        cases["pytransform3d"] = PT3D_NO_BATCH
    return cases


def tf_orthonormalize(n):
    """orthonormalize(tf): nearest rigid transform of a perturbed (4, 4)."""
    *_, tfs = _data(n)
    rng = np.random.default_rng(SEED)
    noisy = tfs.copy()
    noisy[..., :3, :3] += 1e-3 * rng.normal(size=noisy[..., :3, :3].shape)

    def np_fn():
        u, _s, vt = np.linalg.svd(noisy[..., :3, :3])
        d = np.sign(np.linalg.det(u @ vt))
        u[..., :, 2] *= d[..., None]
        out = noisy.copy()
        out[..., :3, :3] = u @ vt
        return out

    cases = {"ninpos": Case(lambda: tr.orthonormalize(noisy), n), "numpy SVD": Case(np_fn, n)}
    if pt3d_r is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        def pt_fn():
            out = noisy.copy()
            out[:3, :3] = pt3d_r.robust_polar_decomposition(noisy[:3, :3])
            return out
        cases["pytransform3d"] = Case(pt_fn, n)
    else:
        cases["pytransform3d"] = PT3D_NO_BATCH
    return cases


def tf_invert(n):
    """invert(tf): inverse of each rigid (4, 4) (checked, then transposed)."""
    *_, tfs = _data(n)
    cases = {"ninpos": Case(lambda: tr.invert(tfs), n),
             "numpy inv": Case(lambda: np.linalg.inv(tfs), n)}

    def np_rigid():
        rt = np.swapaxes(tfs[..., :3, :3], -1, -2)
        return _embed(rt, -np.einsum("...ij,...j->...i", rt, tfs[..., :3, 3]))

    cases["numpy transpose"] = Case(np_rigid, n)
    if pt3d_t is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_t.invert_transform(tfs), n)
    else:
        cases["pytransform3d"] = Case(lambda: pt3d_tj.invert_transforms(tfs), n)
    return cases


def tf_compose(n):
    """compose(a, b): product of two (4, 4) (stacks pairwise)."""
    *_, tfs = _data(n)
    other = tfs[::-1].copy() if n > 1 else tr.invert(tfs)
    cases = {"ninpos": Case(lambda: tr.compose(tfs, other), n),
             "numpy": Case(lambda: tfs @ other, n)}
    if pt3d_t is None:
        cases["pytransform3d"] = NO_PT3D
    elif n == 1:
        cases["pytransform3d"] = Case(lambda: pt3d_t.concat(other, tfs), n)
    else:
        cases["pytransform3d"] = Case(lambda: pt3d_tj.concat_many_to_many(other, tfs), n)
    return cases


#: operation name -> (case function, size label, sizes); N = 1 is a single call.
OPERATIONS = {
    "tf_translation": (tf_translation, "N", SIZES),
    "tf_from_rotvec": (tf_from_rotvec, "N", SIZES),
    "tf_from_rotvec_t": (tf_from_rotvec_t, "N", SIZES),
    "tf_from_quaternion": (tf_from_quaternion, "N", SIZES),
    "tf_from_euler": (tf_from_euler, "N", SIZES),
    "tf_from_rotation": (tf_from_rotation, "N", SIZES),
    "tf_about_axis": (tf_about_axis, "N", SIZES),
    "tf_as_quaternion": (tf_as_quaternion, "N", SIZES),
    "tf_as_rotvec": (tf_as_rotvec, "N", SIZES),
    "tf_as_euler": (tf_as_euler, "N", SIZES),
    "tf_orthonormalize": (tf_orthonormalize, "N", SIZES),
    "tf_invert": (tf_invert, "N", SIZES),
    "tf_compose": (tf_compose, "N", SIZES),
}
