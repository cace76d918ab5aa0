"""MJCF models against MuJoCo: the poses MuJoCo computes, and the check.

``assert_matches_mujoco(model, m, qpos)`` runs ``mujoco.mj_kinematics`` on
``qpos`` and compares every body (``data.xpos``/``data.xmat``) and every site
(``data.site_xpos``/``data.site_xmat``) with the model's poses after
``set_qpos(qpos)``, matched by MuJoCo id and name; ``random_qpos`` draws a
configuration of every joint (unit quaternions, angles in [-2, 2] radians,
slides in [-1, 1]).
"""

import numpy as np

TOL = 1e-9


def frame_name(kind, name, index):
    """The ninpos frame of a MuJoCo body, site or joint (``#id`` unnamed)."""
    name = name or f"#{index}"
    return name if kind == "body" else f"{kind}:{name}"


def random_qpos(m, rng):
    import mujoco

    kind = mujoco.mjtJoint
    q = m.qpos0.copy()
    for j in range(m.njnt):
        a, t = m.jnt_qposadr[j], m.jnt_type[j]
        if t == kind.mjJNT_FREE:                     # x y z qw qx qy qz
            q[a:a + 3] = rng.uniform(-1, 1, 3)
            u = rng.standard_normal(4)
            q[a + 3:a + 7] = u / np.linalg.norm(u)
        elif t == kind.mjJNT_BALL:                   # qw qx qy qz
            u = rng.standard_normal(4)
            q[a:a + 4] = u / np.linalg.norm(u)
        else:                                        # slide, hinge
            q[a] = rng.uniform(-1, 1) if t == kind.mjJNT_SLIDE else rng.uniform(-2, 2)
    return q


def mujoco_data(m, qpos):
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    return d


def assert_matches_mujoco(model, m, qpos, tol=TOL, poses=None):
    """Every body and site of ``m`` at ``qpos`` against ``model`` (whose
    poses, if not given, are ``set_qpos(qpos); poses()``)."""
    d = mujoco_data(m, qpos)
    assert [frame_name("body", m.body(i).name, i) for i in range(m.nbody)] == \
        list(model.body_names)
    assert [frame_name("site", m.site(i).name, i) for i in range(m.nsite)] == \
        list(model.site_names)
    if poses is None:
        model.set_qpos(qpos)
        poses = model.poses()
    at = {n: i for i, n in enumerate(model.names)}
    for names, xpos, xmat in ((model.body_names, d.xpos, d.xmat),
                              (model.site_names, d.site_xpos, d.site_xmat)):
        got = poses[[at[n] for n in names]]
        np.testing.assert_allclose(got[:, :3, 3], xpos, rtol=0, atol=tol)
        np.testing.assert_allclose(got[:, :3, :3], xmat.reshape(-1, 3, 3), rtol=0, atol=tol)
    return d
