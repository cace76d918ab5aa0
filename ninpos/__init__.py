"""ninpos: fast, correct coordinate-frame trees for Python (a port of ninbot.pos).

A ``Coordsys`` is a handle onto a backend node storing the pose of a
coordinate system in its parent; the world coordinate system ``WCS`` has no
backend.  A transform "from A to B" maps coordinates expressed in A to the
same point expressed in B: ``p_B = T @ p_A``.
"""

from ninpos import io, traits, transforms  # io imports rosbags only in read_tf_bag
from ninpos._bridge import Bridge
from ninpos._coordsys import NO_HOP_LIMIT, WCS, Coordsys, WCS_t, pos_offset_default_hop_limit
from ninpos._show import plot_frames, show_tree, to_dot
from ninpos._transform import CoordTf, mapCS, tf_series
from ninpos.errors import ConnectivityError, ExtrapolationError, HopLimitExceededError
from ninpos.frames import Frames
from ninpos.mjcf import MjcfModel, load_mjcf
from ninpos.traits import Affine3, Offset3, Rigid2, Rigid3, Traits
from ninpos.urdf import Joint, Model, load_urdf
from ninpos.values import CoordCloud, CoordValue

__version__ = "0.1.0"

__all__ = [
    "Affine3",
    "Bridge",
    "ConnectivityError",
    "CoordCloud",
    "CoordTf",
    "CoordValue",
    "Coordsys",
    "NO_HOP_LIMIT",
    "ExtrapolationError",
    "Frames",
    "HopLimitExceededError",
    "MjcfModel",
    "Joint",
    "Model",
    "Offset3",
    "Rigid2",
    "Rigid3",
    "Traits",
    "WCS",
    "WCS_t",
    "get_include",
    "io",
    "load_mjcf",
    "load_urdf",
    "mapCS",
    "plot_frames",
    "pos_offset_default_hop_limit",
    "show_tree",
    "tf_series",
    "to_dot",
    "traits",
    "transforms",
]


def get_include() -> str:
    """Directory holding the ``ninpos`` package's ``.pxd`` files, for
    ``cythonize(..., include_path=[ninpos.get_include()])``."""
    import os

    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
