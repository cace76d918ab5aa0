"""Benchmarks of stamped transforms: ``python -m benchmarks.time``.

Three operations, each beside its peer in the same run (seconds, not
minutes; the machine is shared, so read the ratios):

* ``mapCS(leaf, WCS, stamp=t)`` on a chain of depth 10 with 100 samples per
  node, random stamps inside the histories; peer: pytransform3d's
  ``TemporalTransformManager.get_transform_at_time`` on the same chain
  (``NumpyTimeseriesTransform`` per edge; it interpolates by ScLERP, so its
  translations differ from a linear one between samples: same work, not the
  same numbers);
* ``tf_series(leaf, WCS, stamps)`` with T = 1e5 sorted stamps on a 3-node
  path, per stamp; peer: the same look-up one stamp at a time;
* ``cs.set_tf(tf, stamp=stamp)`` appending (increasing stamps, the default
  ``cache_time`` pruning as it goes), per call; peer: ``cs.tf = tf``.

Each operation's implementations are timed together by the suite's one
timer (``benchmarks.common.measure``: they take turns; the minimum over the
repeats).  Prints a Markdown table.
"""

from __future__ import annotations

import itertools
import sys

import numpy as np

import ninpos
from ninpos import WCS, Coordsys, mapCS, tf_series

from benchmarks.common import measure

SEED = 12
QUICK = "--quick" in sys.argv
REPEAT = 3 if QUICK else 7


def _rigid(rng, n):
    from scipy.spatial.transform import Rotation

    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    m[:, :3, 3] = rng.normal(size=(n, 3))
    return m


def _chain(rng, depth, samples, span=1.0):
    """A chain root-first; each node with ``samples`` samples in [0, span]."""
    stamps = np.linspace(0.0, span, samples)
    nodes, tfs = [], []
    parent = WCS
    for _ in range(depth):
        cs = Coordsys(parent, np.eye(4))
        m = _rigid(rng, samples)
        for t, tf in zip(stamps, m, strict=True):
            cs.set_tf(tf, stamp=t)
        nodes.append(cs)
        tfs.append(m)
        parent = cs
    return nodes, stamps, tfs


def _fmt(s):
    return f"{s * 1e9:.0f} ns" if s < 1e-6 else f"{s * 1e6:.2f} us"


def bench_stamped_map(rows):
    rng = np.random.default_rng(SEED)
    nodes, stamps, tfs = _chain(rng, 10, 100)
    leaf = nodes[-1]
    ts = rng.uniform(0.0, 1.0, size=1000).tolist()
    it, it2 = itertools.cycle(ts), itertools.cycle(ts)
    cases = {"ninpos": lambda: mapCS(leaf, WCS, stamp=next(it)),
             "present": lambda: mapCS(leaf, WCS)}
    try:
        from pytransform3d.trajectories import pqs_from_transforms
        from pytransform3d.transform_manager import (
            NumpyTimeseriesTransform,
            TemporalTransformManager,
        )
    except ImportError:
        pqs_from_transforms = None
    if pqs_from_transforms is not None:
        tm = TemporalTransformManager()
        for k, m in enumerate(tfs):
            parent = "world" if k == 0 else f"n{k - 1}"
            tm.add_transform(f"n{k}", parent,
                             NumpyTimeseriesTransform(stamps, pqs_from_transforms(m)))
        cases["pt3d"] = lambda: tm.get_transform_at_time("n9", "world", next(it2))
    t = measure(cases, repeat=REPEAT)
    rows.append(("mapCS(stamp=t), depth 10, 100 samples/node", "ninpos", t["ninpos"], 1.0))
    rows.append(("", "ninpos present-time mapCS (no stamp)", t["present"],
                 t["present"] / t["ninpos"]))
    if "pt3d" in t:
        rows.append(("", "pytransform3d TemporalTransformManager", t["pt3d"],
                     t["pt3d"] / t["ninpos"]))
    else:
        rows.append(("", "pytransform3d: not installed", float("nan"), float("nan")))


def bench_series(rows):
    rng = np.random.default_rng(SEED + 1)
    nodes, stamps, _ = _chain(rng, 3, 100)
    leaf = nodes[-1]
    T = 10_000 if QUICK else 100_000
    ts = np.sort(rng.uniform(0.0, 1.0, size=T))
    out = np.empty((T, 4, 4))
    few = ts[:2000].tolist()
    t = measure({"series": lambda: tf_series(leaf, WCS, ts, out=out),
                 "loop": lambda: [mapCS(leaf, WCS, stamp=s) for s in few]}, repeat=REPEAT)
    t_series, t_loop = t["series"] / T, t["loop"] / len(few)
    rows.append((f"tf_series, T = {T} sorted, 3-node path, per stamp", "ninpos",
                 t_series, 1.0))
    rows.append(("", "loop of mapCS(stamp=t)", t_loop, t_loop / t_series))


def bench_append(rows):
    rng = np.random.default_rng(SEED + 2)
    cs = Coordsys(WCS, np.eye(4))
    m = _rigid(rng, 1)[0]
    # Increasing stamps 1 ms apart: past the 10 s window, pruning as it goes.
    stamps = (k * 1e-3 for k in itertools.count())
    cs.set_tf(m, stamp=next(stamps))

    def assign():
        cs.tf = m

    t = measure({"append": lambda: cs.set_tf(m, stamp=next(stamps)), "assign": assign},
                repeat=REPEAT)
    rows.append(("set_tf(tf, stamp), appending", "ninpos", t["append"], 1.0))
    rows.append(("", "cs.tf = tf (no history)", t["assign"], t["assign"] / t["append"]))


def main():
    rows = []
    bench_stamped_map(rows)
    bench_series(rows)
    bench_append(rows)
    print(f"ninpos {ninpos.__version__}, NumPy {np.__version__}, Python "
          f"{sys.version.split()[0]}")
    print("| operation | implementation | time (min of repeats) | ratio to ninpos |")
    print("|---|---|---|---|")
    for op, impl, t, r in rows:
        print(f"| {op} | {impl} | {_fmt(t) if t == t else '-'} | "
              f"{'' if r != r else f'{r:.2f}'} |")


if __name__ == "__main__":
    main()
