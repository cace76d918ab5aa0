"""Shared test helpers: random transforms and a plain-NumPy reference model."""

import numpy as np
from scipy.spatial.transform import Rotation

from ninpos import WCS, Coordsys


def rigid(rng, scale=1.0):
    """A random rigid 4x4 transform (SciPy rotation, normal translation)."""
    tf = np.eye(4)
    tf[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    tf[:3, 3] = rng.normal(scale=scale, size=3)
    return tf


def affine(rng):
    """A random, well-conditioned invertible affine 4x4 transform."""
    tf = rigid(rng)
    tf[:3, :3] = tf[:3, :3] @ np.diag(rng.uniform(0.5, 2.0, size=3))
    tf[0, 1] += 0.3  # shear
    return tf


def planar(rng):
    """A random planar rigid transform (3x3)."""
    a = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, rng.normal()], [s, c, rng.normal()], [0.0, 0.0, 1.0]])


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
