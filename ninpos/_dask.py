"""Chunked clouds: mapping ``dask.array.Array`` clouds block by block.

A ``CoordTf``, a ``Bridge`` or a ``CoordCloud`` given a dask array of shape
``(N, d)``, chunked by rows only, returns a lazy dask array with the same
chunks and dtype::

    t(x)                     # t a CoordTf or a Bridge: a dask array
    CoordCloud(cs, x).to(b)  # a CoordCloud whose .array is a dask array
    CoordCloud(cs, x).array_in(b)   # the dask array itself

Each block is mapped by the same C kernel as an in-memory cloud (without the
GIL, so the threaded scheduler scales with cores), through a *snapshot* of
the transform taken when the call is made: moving the trees after the graph
is built changes nothing in it.  The snapshot is a ``CoordTf``, which pickles
to its matrix (a few hundred bytes, whatever the depth of the trees), so the
same graph runs on ``dask.distributed`` workers.  Zarr stores come in and go
out through ``dask.array.from_zarr`` and ``dask.array.Array.to_zarr``.

Rules, checked when the call is made (nothing is computed then):

* the array must be 2-D with ``d`` columns (3, or 2 for Rigid2), and its last
  axis in one chunk (``ValueError`` otherwise: rechunk with
  ``x.rechunk({1: -1})``);
* float32 and float64 keep their dtype, integers become float64, other dtypes
  raise ``TypeError`` (the rule of in-memory clouds);
* ``out=`` raises ``ValueError``: the result is a new lazy array (write it
  with ``to_zarr`` or ``dask.array.store``).

dask is an optional extra (``pip install ninpos[dask]``).  This module never
imports it: it only handles arrays that already come from a loaded dask.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ninpos._cloud import check_cloud_array  # type: ignore[import-not-found]

__all__ = ["check_rows", "is_dask", "map_dask"]


def is_dask(x: Any) -> bool:
    """Whether ``x`` is a dask collection (a check that imports nothing)."""
    return type(x).__module__.startswith("dask.")


def check_rows(a: Any, qdim: int, what: str) -> Any:
    """``a`` as an ``(N, qdim)`` float32/float64 dask array chunked by rows only.

    Integers become float64 (lazily); the dtype rule and its messages are
    those of in-memory clouds.
    """
    import dask.array as da

    if not isinstance(a, da.Array):
        raise TypeError(f"{what} must be a dask.array.Array, got {type(a).__name__}")
    if a.ndim != 2 or a.shape[1] != qdim:
        raise ValueError(f"{what} must have shape (N, {qdim}), got {a.shape}")
    if len(a.chunks[1]) != 1:
        raise ValueError(f"{what} is chunked along its last axis (chunks {a.chunks[1]}); "
                         f"chunk it by rows only: {what}.rechunk({{1: -1}})")
    # The in-memory rule, on an empty array of the same dtype.
    dt = check_cloud_array(np.empty((0, qdim), a.dtype), qdim, what).dtype
    return a if dt == a.dtype else a.astype(dt)


def _map_block(block: np.ndarray, tf: Any, vector: bool) -> np.ndarray:
    return tf(block, vector=vector)


def map_dask(tf: Any, a: Any, vector: bool, out: Any) -> Any:
    """``tf`` (a ``CoordTf`` snapshot) mapped over the blocks of dask array ``a``."""
    from dask.base import tokenize

    if out is not None:
        raise ValueError("out= cannot be used with a dask array: the result is a new lazy "
                         "array (write it with to_zarr or dask.array.store)")
    qdim = tf.traits.quantity_shape[0]
    a = check_rows(a, qdim, "x")
    vector = bool(vector)
    m = np.asarray(tf.tf)
    name = "ninpos-map-" + tokenize(a, m, tf.traits.name, vector)
    return a.map_blocks(_map_block, tf, vector, dtype=a.dtype, name=name,
                        meta=np.empty((0, qdim), a.dtype))
