"""A few benchmark cases timed directly, without pytest-benchmark.

``python -m benchmarks`` builds every case of every operation before it
selects any; this runs only the operations and sizes named, with the same
cases and data (``benchmarks.cases``), each implementation timed by
``timeit`` (best of 15 repeats of 2000 calls), and prints the time per
operation and the ratio to ninpos::

    python -m benchmarks.direct leaf_to_leaf,frame_to_world_out 1,10,100

Ratios within one run are the figure to read on a shared machine.
"""

import argparse
import timeit

from benchmarks.cases import OPERATIONS
from benchmarks.common import Skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ops", help="comma-separated operations, e.g. leaf_to_leaf,frame_to_world")
    ap.add_argument("sizes", help="comma-separated sizes, e.g. 1,10,100")
    ap.add_argument("--number", type=int, default=2000, help="calls per repeat")
    ap.add_argument("--repeat", type=int, default=15, help="repeats (the best is kept)")
    args = ap.parse_args(argv)
    for op in args.ops.split(","):
        build, label, _ = OPERATIONS[op]
        for size in (int(s) for s in args.sizes.split(",")):
            times = {}
            for impl, case in build(size).items():
                if isinstance(case, Skip):
                    print(f"{op} {label}={size} {impl}: skipped ({case.reason})")
                    continue
                best = min(timeit.repeat(case.fn, number=args.number, repeat=args.repeat))
                times[impl] = best / args.number / case.per_call
            ref = next((t for impl, t in times.items() if impl.startswith("ninpos")), None)
            for impl, t in times.items():
                ratio = f"{t / ref:8.2f}x" if ref else ""
                print(f"{op:22s} {label}={size:<6d} {impl:34s} {t * 1e9:10.1f} ns {ratio}")


if __name__ == "__main__":
    main()
