"""Run the benchmark suite: ``python -m benchmarks [--quick] [-k OPS] [--sizes N,...]``.

Times every operation of ``benchmarks.cases`` (and ``benchmarks.transforms``)
for ninpos, each installed peer and the C limit, on the same seeded data,
with the suite's one timer (``benchmarks.common.measure``: the
implementations of one operation and size take turns; the minimum over the
repeats).  Writes ``benchmarks/results/<date>-<mode>.json`` (every figure,
the machine, the command), the same tables as Markdown beside it
(``.md``), and a PNG plot of time against depth and against N; prints the
tables.  ``python -m benchmarks.report <file.json>`` prints them again.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: ``measure`` options per mode.  ``tiny`` checks that everything runs.
TIMING = {
    "full": {"repeat": 7},
    "quick": {"repeat": 3},
    "tiny": {"number": 1, "repeat": 1, "warmup": 0},
}


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_const", dest="mode", const="quick",
                      help="few sizes, 3 repeats (a smoke test of the suite)")
    mode.add_argument("--tiny", action="store_const", dest="mode", const="tiny",
                      help="tiny sizes, one call each (used by the tests)")
    ap.set_defaults(mode="full")
    ap.add_argument("--out", default=os.path.join(HERE, "results"),
                    help="folder for the JSON, Markdown and PNG results "
                         "(default benchmarks/results)")
    ap.add_argument("-k", dest="select", default=None,
                    help="comma-separated parts of operation names: only those are built "
                         "and timed, e.g. 'leaf_to_leaf,frame_to_world' or 'tf_'")
    ap.add_argument("--sizes", default=None,
                    help="comma-separated sizes to keep (depths or N), e.g. '1,10'")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    return ap.parse_args(argv)


def selected(operations, select):
    """The operations whose name contains one of the comma-separated parts."""
    if not select:
        return dict(operations)
    parts = [p.strip() for p in select.split(",") if p.strip()]
    return {op: v for op, v in operations.items() if any(p in op for p in parts)}


def time_cases(impls, mode):
    """Time one operation at one size: implementation -> row."""
    from benchmarks.common import Skip, measure

    timing = TIMING[mode]
    rows, fast, slow = {}, {}, {}
    for impl, case in impls.items():
        if isinstance(case, Skip):
            rows[impl] = {"skipped": case.reason}
        else:
            (slow if case.rounds is not None else fast)[impl] = case
    seconds = {}
    if fast:
        seconds.update(measure({k: c.fn for k, c in fast.items()}, **timing))
    if slow:    # one-shot cases (builds of large trees): one call a repeat, no warm-up
        repeat = 1 if mode == "tiny" else min(c.rounds for c in slow.values())
        seconds.update(measure({k: c.fn for k, c in slow.items()}, number=1, repeat=repeat,
                               warmup=0))
    for impl, case in impls.items():
        if impl in seconds:
            rows[impl] = {"time_s": seconds[impl] / case.per_call, "per_call": case.per_call,
                          **case.extra}
    return {impl: rows[impl] for impl in impls}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    os.environ["NINPOS_BENCH_MODE"] = args.mode
    # One thread for NumPy's BLAS, as for ninpos and the C limit (its threads
    # otherwise spin on the cores the other implementations run on).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    from benchmarks import cases, report, transforms

    operations = selected({**cases.OPERATIONS, **transforms.OPERATIONS}, args.select)
    if not operations:
        print(f"no operation matches -k {args.select!r}", file=sys.stderr)
        return 1
    keep = None if args.sizes is None else {int(float(s)) for s in args.sizes.split(",")}
    start = time.perf_counter()
    if args.mode != "tiny":
        while time.perf_counter() - start < 0.5:   # bring the CPU up to speed
            pass
    results = {}
    for op, (build, label, sizes) in operations.items():
        for size in sizes:
            if keep is not None and size not in keep:
                continue
            sys.stderr.write(f"{op} {label}={size} ")
            sys.stderr.flush()
            t0 = time.perf_counter()
            rows = time_cases(build(size), args.mode)
            results.setdefault(op, {})[size] = rows
            sys.stderr.write(f"{time.perf_counter() - t0:.1f} s\n")
    command = " ".join(["python -m benchmarks", *argv])
    result = report.build(results, operations, mode=args.mode, command=command,
                          timing=TIMING[args.mode], elapsed=time.perf_counter() - start)
    os.makedirs(args.out, exist_ok=True)
    name = datetime.datetime.now().strftime("%Y%m%d-%H%M%S") + f"-{args.mode}"
    path = os.path.join(args.out, name + ".json")
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    text = report.markdown(result)
    with open(os.path.join(args.out, name + ".md"), "w") as f:
        f.write(text)
    print(text)
    print(f"results: {path} (and .md)")
    if not args.no_plot:
        png = os.path.join(args.out, name + ".png")
        report.plot(result, png)
        print(f"plot:    {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
