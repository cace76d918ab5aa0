"""Chunked clouds on dask: throughput against one in-memory call, in one run.

    python -m benchmarks.dask_clouds                    # 1e8 float32 points
    python -m benchmarks.dask_clouds --points 1e7       # smaller

Measured by the suite's one timer (``benchmarks.common.measure``: one call a
repeat, ``--repeat`` repeats, the minimum; the in-memory and threaded cases
take turns), on the same data for all:

* ``in-memory``: one ``CoordTf`` call over the whole ``(N, 3)`` array (a new
  output array, whose pages the kernel faults in), and the same call with
  ``out=`` a preallocated array;
* ``threads=1`` and ``threads=2``: the same array as a dask array of
  ``--chunk`` rows (``da.from_array``: views, no copy), mapped by the threaded
  scheduler, each mapped block discarded (``da.store`` into a sink that keeps
  nothing), so that the chunked path is timed, not a gather; and
  ``threads=2, into array``: stored into a preallocated ``(N, 3)`` array;
* ``LocalCluster``: 2 worker processes of 1 thread; the cloud is made and
  persisted in the workers, then mapped (blocks discarded in the workers).
  The client's peak resident memory is sampled during that run, at N/10 and
  at N: it must not grow with N.

Ratios are against the in-memory call measured in the same run.  The cluster
part runs first, so that the client's memory is measured before this process
holds the in-memory arrays.
"""

from __future__ import annotations

import argparse
import os
import threading

import numpy as np

from benchmarks.common import measure


class _Sink:
    """A ``da.store`` target that keeps nothing."""

    def __setitem__(self, key, value):
        pass


class _PeakRSS:
    """Samples this process's resident memory in a thread (psutil)."""

    def __init__(self, every=0.005):
        import psutil

        self._proc = psutil.Process(os.getpid())
        self._every = every
        self.peak = 0

    def __enter__(self):
        self._stop = threading.Event()
        self.base = self.peak = self._proc.memory_info().rss
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()
        return self

    def _run(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, self._proc.memory_info().rss)
            self._stop.wait(self._every)

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self.peak = max(self.peak, self._proc.memory_info().rss)


def _best(fn, repeat):
    """Seconds of one call of ``fn`` alone: the minimum of ``repeat`` calls."""
    return measure({"fn": fn}, number=1, repeat=repeat, warmup=0)["fn"]


def _frames():
    from ninpos import WCS, Coordsys, mapCS, transforms

    base = Coordsys(WCS, transforms.from_euler("z", 30.0, [5.0, 1.0, 0.0], degrees=True))
    lidar = Coordsys(base, transforms.from_euler("xyz", [1.0, 2.0, 90.0], [1.2, 0.0, 1.8],
                                                 degrees=True))
    return mapCS(lidar, WCS)


def run_cluster(n, chunk, repeat, workers=2):
    """Throughput of a ``workers``-process LocalCluster, and the client's peak RSS."""
    import dask.array as da
    from distributed import Client, LocalCluster, wait

    t = _frames()
    out = {}
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None)
    try:
        with Client(cluster) as client:
            for size in (max(chunk, n // 10), n):
                rng = da.random.default_rng(0)
                x = rng.standard_normal((size, 3), dtype=np.float32, chunks=(chunk, 3))
                x = client.persist(x)
                wait(x)
                with _PeakRSS() as mem:
                    sec = _best(lambda x=x: client.compute(
                        da.store(t(x), _Sink(), lock=False, compute=False)).result(), repeat)
                out[size] = (sec, mem.peak - mem.base, mem.peak)
                del x
    finally:
        cluster.close()
    return out


def run_threads(n, chunk, repeat):
    import dask
    import dask.array as da

    t = _frames()
    a = np.random.default_rng(0).standard_normal((n, 3), dtype=np.float32)
    x = da.from_array(a, chunks=(chunk, 3))
    target = np.empty_like(a)

    def threaded(k, sink):
        def run():
            with dask.config.set(scheduler="threads", num_workers=k):
                da.store(t(x), sink, lock=False)
        return run

    res = measure({
        "in-memory": lambda: t(a),
        "in-memory, out= (no new pages)": lambda: t(a, out=target),
        "threads=1": threaded(1, _Sink()),
        "threads=2": threaded(2, _Sink()),
    }, number=1, repeat=repeat, warmup=0)
    target[:] = 0
    res["threads=1, into array"] = _best(threaded(1, target), repeat)
    res["threads=2, into array"] = _best(threaded(2, target), repeat)
    # The runs computed the map (checked on a sample of rows: a full check
    # would hold two more copies of the cloud).
    rows = slice(None, None, 997)
    np.testing.assert_array_equal(target[rows], t(np.ascontiguousarray(a[rows])))
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description="ninpos chunked clouds on dask")
    ap.add_argument("--points", type=float, default=1e8)
    ap.add_argument("--chunk", type=float, default=1e6)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cluster", action="store_true", help="skip the LocalCluster part")
    args = ap.parse_args(argv)
    n, chunk = int(args.points), int(args.chunk)
    gb = n * 3 * 4 / 1e9
    print(f"{n:,} float32 points ({gb:.2f} GB), chunks of {chunk:,} rows, "
          f"{os.cpu_count()} CPUs, best of {args.repeat}")
    cluster = {} if args.no_cluster else run_cluster(n, chunk, args.repeat)
    res = run_threads(n, chunk, args.repeat)
    base = res["in-memory"]
    print(f"\n{'case':<34}{'time':>10}{'M pts/s':>10}{'GB/s in':>9}{'x in-mem':>10}")
    for name, sec in res.items():
        print(f"{name:<34}{sec * 1e3:>8.1f}ms{n / sec / 1e6:>10.0f}{gb / sec:>9.2f}"
              f"{sec / base:>10.2f}")
    for size, (sec, _grow, _peak) in cluster.items():
        name = f"LocalCluster 2 procs, N={size:.0e}"
        print(f"{name:<34}{sec * 1e3:>8.1f}ms{size / sec / 1e6:>10.0f}"
              f"{size * 12 / 1e9 / sec:>9.2f}{'':>10}")
    print()
    print(f"threads=2 vs threads=1 speed-up: {res['threads=1'] / res['threads=2']:.2f}x "
          f"(target >= 1.3)")
    print(f"threads=1 vs in-memory: {res['threads=1'] / base:.2f}x (target <= 1.3)")
    into = res["in-memory, out= (no new pages)"]
    print(f"threads=1 into an array vs in-memory out=: "
          f"{res['threads=1, into array'] / into:.2f}x (target <= 1.3)")
    for size, (_sec, grow, peak) in cluster.items():
        print(f"client peak RSS during the cluster run, N={size:.0e}: {peak / 1e6:.0f} MB "
              f"(+{grow / 1e6:.0f} MB over its start)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
