"""A downstream Cython consumer, built at benchmark time in a temporary folder.

The consumer is ``tests/consumer/ninpos_consumer.pyx``, built by
``tests/consumer/build.py`` (the same build as the tests'): its
``walk_many(cs, n)`` walks a ninpos chain to the world ``n`` times without
the GIL through the public C API (``from ninpos cimport capi``:
``pos_coordsys_node`` and ``pos_walk``), exactly as a user's extension would.
Beside it, the C limit of the same walk (``benchmarks/limit.c``).  Both
repeat the walk inside one call, so the Python call is not what is measured.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile

from benchmarks import limit
from benchmarks.common import Case, Chain, Skip

CONSUMER = "ninpos cimport capi, nogil"
BUILD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                     "tests", "consumer", "build.py")

_module = None
_error = None


def build():
    """The compiled consumer module, or raise ``RuntimeError`` with the reason."""
    global _module, _error
    if _module is not None:
        return _module
    if _error is not None:
        raise RuntimeError(_error)
    if not os.path.exists(BUILD):
        _error = "tests/consumer/build.py not found: the consumer is built from the source tree"
        raise RuntimeError(_error)
    spec = importlib.util.spec_from_file_location("_ninpos_consumer_build", BUILD)
    helper = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = helper      # its dataclass looks its module up
    spec.loader.exec_module(helper)
    try:
        built = helper.build(tempfile.mkdtemp(prefix="ninpos_bench_capi_"))
    except RuntimeError as exc:
        _error = str(exc)
        raise
    _module = built.modules["ninpos_consumer"]
    return _module


def capi_walk(depth, consumer=None):
    """a Cython consumer walking frame -> world without the GIL (per walk).

    ``consumer``: an already built ``ninpos_consumer`` module (the tests pass
    theirs); by default it is built here.
    """
    ch = Chain(depth)
    cases = {}
    try:
        mod = consumer if consumer is not None else build()
    except RuntimeError as exc:
        cases[CONSUMER] = Skip(str(exc).splitlines()[0])
    else:
        reps = max(1, 20_000 // depth)
        leaf, walk_many = ch.leaf, mod.walk_many
        cases[CONSUMER] = Case(lambda: walk_many(leaf, reps), per_call=reps,
                               answer=lambda: walk_many(leaf, 1),
                               extra={"hops": depth - 1})
    cases[limit.LIMIT] = limit.walk_case(ch.tfs)
    return cases
