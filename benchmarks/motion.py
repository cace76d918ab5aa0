"""Jacobians and twists: ``python -m benchmarks.motion [--quick]``.

Measured in one run, side by side (the suite's one timer,
``benchmarks.common.measure``: the cases of a row take turns, each figure
the minimum over the repeats; read the ratios within one run):

* UR5 ``model.jacobian("tool0", q)`` against Pinocchio's
  ``computeFrameJacobian`` called from Python (the same ``(6, nv)`` WORLD
  Jacobian, a new array per call on both sides);
* UR5 ``model.jacobian("tool0", Q)`` for B = 1e4 configurations against a
  Python loop over Pinocchio's ``computeFrameJacobian``;
* ``Frames.twist_series`` of 1e5 stamps against ``lookup_series`` of the
  same stamps (two stamped passes and the rotation log against one pass),
  per stamp, on a two-frame path with 1e4 samples each of smooth motions.

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

import ninpos
from ninpos import Frames, transforms
from ninpos.urdf import example_robots

from benchmarks.common import SEED, measure
from benchmarks.models import pin_config

UR5 = "ur_description/urdf/ur5_robot.urdf"


def us(t):
    return f"{t * 1e6:.3f} µs"


def jacobian_rows(quick, skipped):
    """UR5 Jacobians against Pinocchio: one configuration and a batch."""
    d = example_robots()
    if d is None:
        skipped["example-robot-data"] = "not installed: no URDFs (pip install example-robot-data)"
        return []
    try:
        import pinocchio as pin
    except ImportError:
        skipped["pinocchio"] = "not installed (pip install pin)"
        return []
    path = d / UR5
    model = ninpos.load_urdf(path)
    pm = pin.buildModelFromUrdf(str(path))
    pd = pm.createData()
    fid = pm.getFrameId("tool0")
    rng = np.random.default_rng(SEED)
    q = model.random_q(rng)
    qp = pin_config(pm, pin, model, q)
    if not np.allclose(model.jacobian("tool0", q),
                       pin.computeFrameJacobian(pm, pd, qp, fid, pin.WORLD), atol=1e-10):
        raise RuntimeError("ninpos and Pinocchio disagree on the UR5 Jacobian")
    rep = 3 if quick else 7
    t = measure({"ours": lambda: model.jacobian("tool0", q),
                 "pin": lambda: pin.computeFrameJacobian(pm, pd, qp, fid, pin.WORLD)},
                repeat=rep)
    rows = [("UR5: jacobian('tool0', q) vs Pinocchio computeFrameJacobian from Python",
             us(t["ours"]), us(t["pin"]), f"{t['pin'] / t['ours']:.1f}x faster")]
    B = 1000 if quick else 10_000
    Q = np.stack([model.random_q(rng) for _ in range(B)])
    QP = [pin_config(pm, pin, model, qq) for qq in Q[:1000]]

    def loop():
        return [pin.computeFrameJacobian(pm, pd, qq, fid, pin.WORLD) for qq in QP]

    t = measure({"ours": lambda: model.jacobian("tool0", Q), "loop": loop}, repeat=rep)
    t_loop = t["loop"] * B / len(QP)
    rows.append((f"UR5: jacobian('tool0', Q), B={B}, vs a Python loop over Pinocchio",
                 us(t["ours"] / B) + " /config", us(t_loop / B) + " /config",
                 f"{t_loop / t['ours']:.1f}x faster"))
    return rows


def twist_rows(quick):
    """twist_series against lookup_series, per stamp."""
    n = 10_000
    ts = np.linspace(0.0, 100.0, n)
    rng = np.random.default_rng(SEED)
    fr = Frames(cache_time=float("inf"))
    for name, parent in (("a", "world"), ("b", "a")):
        # A smooth motion (what has a velocity): sinusoids of random phases,
        # up to 3 rad/s and 1 m/s.
        ph = rng.uniform(0.0, 2 * np.pi, (2, 3))
        tfs = transforms.from_euler("xyz", np.sin(np.outer(ts, [1.0, 2.0, 3.0]) + ph[0]),
                                    np.sin(np.outer(ts, [0.5, 1.0, 0.7]) + ph[1]))
        fr.set_series(name, parent, ts, tfs)
    T = 10_000 if quick else 100_000
    stamps = np.sort(rng.uniform(0.0, 100.0, T))
    t = measure({"twist": lambda: fr.twist_series("world", "b", stamps),
                 "lookup": lambda: fr.lookup_series("world", "b", stamps)},
                repeat=3 if quick else 7)
    return [(f"twist_series vs lookup_series, {T} stamps, 2 hops of {n} samples",
             us(t["twist"] / T) + " /stamp", us(t["lookup"] / T) + " /stamp",
             f"{t['twist'] / t['lookup']:.2f}x lookup_series' time")]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.motion",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    args = ap.parse_args(argv)
    skipped: dict[str, str] = {}
    rows = jacobian_rows(args.quick, skipped) + twist_rows(args.quick)
    print(f"ninpos {ninpos.__version__}, Python {sys.version.split()[0]}, NumPy {np.__version__}, "
          f"{os.cpu_count()} CPUs")
    print()
    print("| what | ninpos | peer / reference | ratio |")
    print("|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    for k, v in sorted(skipped.items()):
        print(f"- skipped {k}: {v}")


if __name__ == "__main__":
    main()
