"""Type stubs of ninpos._bridge (compiled)."""

from typing import Any, final

from ninpos._coordsys import Coordsys, WCS_t
from ninpos._transform import CoordTf, Mapping

__all__ = ["Bridge"]

@final
class Bridge(Mapping):
    """A live mapping from ``a`` to ``b`` that follows both trees."""

    def __init__(self, a: Coordsys | WCS_t, b: Coordsys | WCS_t, hop_limit: int = ...) -> None: ...
    @property
    def hop_limit(self) -> int: ...
    @property
    def _recomputes(self) -> int: ...
    def snapshot(self) -> CoordTf: ...
    def inverse(self) -> Bridge: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
