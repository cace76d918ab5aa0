"""The benchmarks, as pytest-benchmark tests: one per (operation, size, implementation).

Run through ``python -m benchmarks`` (which picks the sizes and writes the
report); the cases and their data live in ``benchmarks.cases``.
"""

import functools

import pytest

from benchmarks.cases import OPERATIONS
from benchmarks.common import SKIPPED, Skip


@functools.cache
def _cases(op, size):
    # Built once per (operation, size): every implementation sees the same data.
    return OPERATIONS[op][0](size)


def _params():
    for op, (_fn, label, sizes) in OPERATIONS.items():
        for size in sizes:
            for impl in _cases(op, size):
                yield pytest.param(op, size, impl, id=f"{op}-{label}{size}-{impl}")


@pytest.mark.parametrize(("op", "size", "impl"), list(_params()))
def test_bench(benchmark, op, size, impl):
    """Time one implementation of one operation at one size."""
    case = _cases(op, size)[impl]
    benchmark.group = f"{op} {OPERATIONS[op][1]}={size}"
    benchmark.extra_info.update(op=op, size=size, impl=impl,
                                size_label=OPERATIONS[op][1],
                                doc=(OPERATIONS[op][0].__doc__ or "").strip().splitlines()[0])
    if isinstance(case, Skip):
        SKIPPED[(op, size, impl)] = case.reason
        pytest.skip(case.reason)
    benchmark.extra_info["per_call"] = case.per_call
    benchmark.extra_info.update(case.extra)
    if case.rounds is not None:
        benchmark.pedantic(case.fn, rounds=case.rounds, iterations=1, warmup_rounds=0)
    else:
        benchmark(case.fn)
