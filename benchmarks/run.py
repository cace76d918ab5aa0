"""Run the benchmark suite: ``python -m benchmarks [--quick]``.

Times every operation of ``benchmarks.cases`` for ninpos and each installed
peer in one pytest-benchmark run, on the same seeded data, then writes
``benchmarks/results/<date>.json`` (medians, ratios, machine description), a
PNG plot of time against depth and against N, and prints one table per
operation.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

TIMING = {
    # pytest-benchmark's calibration picks the iterations per round; these
    # bound the rounds (and so the run time) per benchmark.
    "full": ["--benchmark-max-time=0.5", "--benchmark-min-rounds=7", "--benchmark-warmup=on"],
    "quick": ["--benchmark-max-time=0.05", "--benchmark-min-rounds=3"],
    "tiny": ["--benchmark-max-time=0.0005", "--benchmark-min-rounds=1",
             "--benchmark-warmup=off"],
}


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_const", dest="mode", const="quick",
                      help="few sizes, short runs (a smoke test of the suite)")
    mode.add_argument("--tiny", action="store_const", dest="mode", const="tiny",
                      help="tiny sizes, one round each (used by the unit tests)")
    ap.set_defaults(mode="full")
    ap.add_argument("--out", default=os.path.join(HERE, "results"),
                    help="folder for the JSON and PNG results (default benchmarks/results)")
    ap.add_argument("-k", dest="select", default=None,
                    help="pytest -k expression to run a subset, e.g. 'leaf_to_leaf'")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    return ap.parse_args(argv)


class _Progress:
    """pytest plugin: one dot per benchmark, so long runs show progress."""

    def pytest_runtest_logreport(self, report):
        if report.when == "call":
            sys.stderr.write("." if report.passed else "s")
            sys.stderr.flush()


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    os.environ["NINPOS_BENCH_MODE"] = args.mode
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    import pytest

    from benchmarks import common, report

    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        raw = os.path.join(tmp, "raw.json")
        pytest_args = [
            os.path.join(HERE, "bench_ops.py"), "-q", "-p", "no:cacheprovider",
            "-o", "python_files=bench_*.py", "--rootdir", ROOT,
            f"--benchmark-json={raw}",
            "--benchmark-columns=median,iqr,rounds,iterations", "--benchmark-sort=name",
            "--benchmark-group-by=group", "--benchmark-quiet",
            *TIMING[args.mode],
        ]
        if args.select:
            pytest_args += ["-k", args.select]
        rc = pytest.main(pytest_args, plugins=[_Progress()])
        sys.stderr.write("\n")
        if rc not in (0, 5) or not os.path.exists(raw):
            print(f"benchmark run failed (pytest exit code {rc})", file=sys.stderr)
            return 1
        with open(raw) as f:
            bench = json.load(f)

    result = report.build(bench, common.SKIPPED, mode=args.mode,
                          command="python -m benchmarks " + " ".join(sys.argv[1:]
                                                                    if argv is None else argv))
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    name = f"{stamp}-{args.mode}"
    path = os.path.join(args.out, name + ".json")
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    print(report.markdown(result))
    print(f"results: {path}")
    if not args.no_plot:
        png = os.path.join(args.out, name + ".png")
        report.plot(result, png)
        print(f"plot:    {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
