"""Type stubs of ninpos._motion (compiled; the twists of Frames)."""

import numpy as np
import numpy.typing as npt

from ninpos._coordsys import Coordsys, WCS_t

__test__: dict[str, str]

def twist_series(a: Coordsys | WCS_t, b: Coordsys | WCS_t, stamps: npt.ArrayLike, dt: float,
                 what: str = ...) -> npt.NDArray[np.float64]: ...
