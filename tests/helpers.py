"""Shared test helpers: the random transform builder and a NumPy reference walk.

``random_tf`` is the one builder of random transforms for every test (the
model oracle in ``frame_model`` included); ``rigid`` and ``affine`` are its
two most used calls under short names.
"""

import numpy as np
from scipy.spatial.transform import Rotation

from ninpos import WCS, Coordsys


def random_tf(kind, rng, *, scale=1.0):
    """A random valid transform of ``kind`` in its raw tf_data_type.

    ``kind`` is a traits object or its name; ``rng`` a NumPy ``Generator`` or
    an integer seed.  Translations are normal with standard deviation
    ``scale``; rotations are uniform (SciPy's ``Rotation.random``).  An
    ``Affine3`` transform is a rotation, an axis scale in [0.8, 1.25] and a
    second rotation (scale and shear, yet products of tens of them stay well
    conditioned).
    """
    kind = getattr(kind, "name", kind)
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    t = rng.normal(scale=scale, size=3)
    if kind == "Offset3":
        return t
    if kind == "Rigid2":
        a = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, t[0]], [s, c, t[1]], [0.0, 0.0, 1.0]])
    if kind not in ("Rigid3", "Affine3"):
        raise ValueError(f"unknown traits {kind!r}")
    m = np.eye(4)
    r = Rotation.random(random_state=rng).as_matrix()
    if kind == "Affine3":
        r = r @ np.diag(rng.uniform(0.8, 1.25, 3)) @ Rotation.random(random_state=rng).as_matrix()
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def rigid(rng, scale=1.0):
    """``random_tf("Rigid3", rng, scale=scale)``."""
    return random_tf("Rigid3", rng, scale=scale)


def affine(rng):
    """``random_tf("Affine3", rng)``."""
    return random_tf("Affine3", rng)


def chain(depth, tf=None, parent=WCS, **kw):
    """A chain of ``depth`` coordinate systems; returns the list, root first."""
    nodes = []
    tf = np.eye(4) if tf is None else tf
    for _ in range(depth):
        parent = Coordsys(parent, tf, **kw)
        nodes.append(parent)
    return nodes


def world_of(cs):
    """Reference world transform: the product of the local transforms (NumPy)."""
    m = np.eye(4)
    while not cs.is_wcs:
        m = cs.tf @ m
        cs = cs.parent
    return m


def planar(rng):
    """``random_tf("Rigid2", rng)``."""
    return random_tf("Rigid2", rng)
