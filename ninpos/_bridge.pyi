"""Type stubs of ninpos._bridge (compiled)."""

from typing import Any, final, overload

import numpy as np
import numpy.typing as npt

from ninpos._coordsys import Coordsys, WCS_t
from ninpos._transform import CoordTf
from ninpos.traits import Traits
from ninpos.values import CoordCloud, CoordValue

__all__ = ["Bridge"]

@final
class Bridge:
    """A live mapping from ``a`` to ``b`` that follows both trees."""

    __array_ufunc__: None
    def __init__(self, a: Coordsys | WCS_t, b: Coordsys | WCS_t, hop_limit: int = ...) -> None: ...
    @property
    def tf(self) -> npt.NDArray[np.float64]: ...
    @property
    def src(self) -> Coordsys: ...
    @property
    def dst(self) -> Coordsys: ...
    @property
    def traits(self) -> Traits: ...
    @property
    def hop_limit(self) -> int: ...
    @property
    def _recomputes(self) -> int: ...
    @overload
    def __call__(
        self, x: CoordValue, *, vector: bool = False, out: None = None
    ) -> CoordValue: ...
    @overload
    def __call__(
        self, x: CoordCloud, *, vector: bool = False, out: npt.NDArray[Any] | None = None
    ) -> CoordCloud: ...
    @overload
    def __call__(
        self, x: npt.ArrayLike, *, vector: bool = False, out: npt.NDArray[Any] | None = None
    ) -> npt.NDArray[Any]: ...
    def snapshot(self) -> CoordTf: ...
    def inverse(self) -> Bridge: ...
    def __array__(
        self, dtype: npt.DTypeLike | None = None, copy: bool | None = None
    ) -> npt.NDArray[Any]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
