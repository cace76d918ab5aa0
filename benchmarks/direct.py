"""A few benchmark cases timed directly, without pytest-benchmark.

``python -m benchmarks`` builds every case of every operation before it
selects any; this runs only the operations and sizes named, with the same
cases and data (``benchmarks.cases``), each implementation timed by
``timeit``, and prints the time per operation and the ratio to ninpos::

    python -m benchmarks.direct leaf_to_leaf,frame_to_world_out 1,10,100

The implementations of one operation and size take turns: each repeat
times every one of them once (2000 calls), and the best repeat of each is
kept (25 repeats, after one untimed).  A shared machine's speed drifts
over seconds; taking turns exposes every implementation to the same drift,
so that the ratios hold even when the times move.  The run starts with
half a second of busy work: on this kind of machine (a shared virtual one)
the first few tens of milliseconds of a process run at about 60% speed.
"""

import argparse
import time
import timeit

from benchmarks.cases import OPERATIONS
from benchmarks.common import Skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ops", help="comma-separated operations, e.g. leaf_to_leaf,frame_to_world")
    ap.add_argument("sizes", help="comma-separated sizes, e.g. 1,10,100")
    ap.add_argument("--number", type=int, default=2000, help="calls per repeat")
    ap.add_argument("--repeat", type=int, default=25, help="repeats (the best is kept)")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    while time.perf_counter() - start < 0.5:   # bring the CPU up to speed
        pass
    for op in args.ops.split(","):
        build, label, _ = OPERATIONS[op]
        for size in (int(s) for s in args.sizes.split(",")):
            timers = {}
            for impl, case in build(size).items():
                if isinstance(case, Skip):
                    print(f"{op} {label}={size} {impl}: skipped ({case.reason})")
                    continue
                timers[impl] = (timeit.Timer(case.fn), case.per_call)
            best = dict.fromkeys(timers, float("inf"))
            for timer, _per_call in timers.values():   # warm up, untimed
                timer.timeit(args.number)
            for _ in range(args.repeat):
                for impl, (timer, _per_call) in timers.items():
                    best[impl] = min(best[impl], timer.timeit(args.number))
            times = {impl: best[impl] / args.number / per_call
                     for impl, (_timer, per_call) in timers.items()}
            ref = next((t for impl, t in times.items() if impl.startswith("ninpos")), None)
            for impl, t in times.items():
                ratio = f"{t / ref:8.2f}x" if ref else ""
                print(f"{op:22s} {label}={size:<6d} {impl:34s} {t * 1e9:10.1f} ns {ratio}")


if __name__ == "__main__":
    main()
