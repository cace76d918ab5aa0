"""ninpos.capi has no Python-level API: cimport it from Cython (see capi.pxd)."""

from typing import Any

__all__: list[str]
__pyx_capi__: dict[str, Any]
