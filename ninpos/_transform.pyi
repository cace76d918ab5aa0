"""Type stubs of ninpos._transform (compiled)."""

from typing import Any, Literal, NoReturn, overload

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

from ninpos._coordsys import Coordsys, WCS_t
from ninpos.traits import Traits
from ninpos.values import CoordCloud, CoordValue

__all__ = ["mapCS", "CoordTf", "Mapping", "tf_series"]

def mapCS(a: Coordsys | WCS_t, b: Coordsys | WCS_t, *, hop_limit: int = ...,
          stamp: float | Literal["latest"] | None = None,
          src_stamp: float | Literal["latest"] | None = None,
          fixed: Coordsys | WCS_t | None = None) -> CoordTf: ...
def tf_series(a: Coordsys | WCS_t, b: Coordsys | WCS_t, stamps: npt.ArrayLike, *,
              out: npt.NDArray[np.float64] | None = None,
              hop_limit: int = ...) -> npt.NDArray[np.float64]: ...

@disjoint_base
class Mapping:
    """Base of ``CoordTf`` and ``Bridge``: a transform from ``src`` to ``dst``."""

    @property
    def tf(self) -> npt.NDArray[np.float64]: ...
    @property
    def src(self) -> Coordsys: ...
    @property
    def dst(self) -> Coordsys: ...
    @property
    def traits(self) -> Traits: ...
    # None: NumPy defers its binary operators to this class.
    __array_ufunc__: None
    # ``t @ x`` for anything but two CoordTf raises TypeError (use ``t(x)``).
    def __matmul__(self, other: object, /) -> NoReturn: ...
    def __rmatmul__(self, other: object, /) -> NoReturn: ...
    def __array__(
        self, dtype: npt.DTypeLike | None = None, copy: bool | None = None
    ) -> npt.NDArray[Any]: ...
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

class CoordTf(Mapping):
    """A snapshot of the transform from ``src`` to ``dst`` (see ``mapCS``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None: ...
    @property
    def stamp(self) -> float | None: ...
    @property
    def src_stamp(self) -> float | None: ...
    def inverse(self) -> CoordTf: ...
    def __matmul__(self, other: CoordTf, /) -> CoordTf: ...  # type: ignore[override]
    def __rmatmul__(self, other: object, /) -> NoReturn: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __copy__(self) -> CoordTf: ...
    def __deepcopy__(self, memo: dict[int, Any]) -> CoordTf: ...
