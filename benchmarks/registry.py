"""The named layer at scale: ``Frames`` and ``Model`` beside their peers and
the C limit, in one run (``python -m benchmarks.registry``).

Rows (each a ratio where a goal is one):

* ``Frames.poses()`` on a 1e5-frame random tree, ns a frame, against the C
  limit of refreshing every world pose of such a tree (``benchmarks/limit.c``
  when a compiler is there: the same tree shape, parents before children,
  nodes scattered in memory), and ``poses(out=)`` against ``poses()``;
* growth from 4k to 16k frames of ``show_tree``, ``to_dot``, ``str`` and
  removing every frame, and of ``parent_of`` from 1e3 to 1e5 frames;
* a 150,000-deep chain: ``show_tree`` and a pickle round trip against its
  ``poses()``;
* building 1e5 frames with ``add``;
* UR5 and Talos: ``set_q`` + ``poses()`` against Pinocchio's
  ``forwardKinematics`` + ``updateFramePlacements`` + reading every frame's
  ``homogeneous`` from Python, and against its C++ FK + frames (timed with
  ``pinocchio.utils``-free calls: one ``framesForwardKinematics``).
"""

from __future__ import annotations

import gc
import pickle
import sys
import time

import numpy as np

from ninpos import Frames, load_urdf, show_tree, to_dot, transforms
from ninpos.urdf import example_robots

from benchmarks.common import measure


def random_tree(n, seed=0):
    """A ``Frames`` of ``n`` frames with random parents (each before its
    child), and the parents and local transforms it was built from."""
    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, i)) for i in range(1, n)]
    fr = Frames()
    names = ["world"] + [f"f{i}" for i in range(1, n)]
    tfs = transforms.from_rotvec(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    for i in range(1, n):
        fr.add(names[i], names[parents[i]], tfs[i])
    return fr


def tree_cases(n, seed=0):
    """``Frames.poses()``, ``poses(out=)`` and the C limit's refresh of the
    same tree shape, as zero-argument callables (seconds a call / n: per
    frame)."""
    from benchmarks import limit

    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, i)) for i in range(1, n)]
    tfs = transforms.from_rotvec(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    fr = Frames()
    names = ["world"] + [f"f{i}" for i in range(1, n)]
    for i in range(1, n):
        fr.add(names[i], names[parents[i]], tfs[i])
    out = np.empty((n, 4, 4))
    cases = {"ninpos poses()": lambda: fr.poses(), "ninpos poses(out=)": lambda: fr.poses(out=out)}
    c = limit.refresh_case([np.ascontiguousarray(t) for t in tfs[1:]],
                           [p - 1 if p > 0 else -1 for p in parents[1:]])
    if hasattr(c, "fn"):            # (the Case owns the output the C loop writes)
        cases["C limit refresh"] = lambda c=c: c.fn()
    return cases


def chain(n):
    fr = Frames()
    t = transforms.translation([0.0, 0.0, 1.0])
    for i in range(1, n):
        fr.add(f"c{i}", "world" if i == 1 else f"c{i - 1}", t)
    return fr


def once(fn):
    """CPU seconds of one call of ``fn``, the garbage collector paused (its
    passes depend on everything else the process holds)."""
    gc.collect()
    gc.disable()
    try:
        t0 = time.process_time()
        fn()
        return time.process_time() - t0
    finally:
        gc.enable()


def growth(make, what, small, large, rounds=5):
    """Cost at ``large`` over cost at ``small``: the best of ``rounds`` of
    each, the two sizes taking turns."""
    trees = {small: make(small), large: make(large)}
    best = {small: float("inf"), large: float("inf")}
    for _ in range(rounds):
        for n in (small, large):
            best[n] = min(best[n], what(trees[n], n))
    return best[large] / best[small]


def remove_all(fr, n):
    """Remove every frame of a fresh tree like ``fr``, children first."""
    g = random_tree(n)
    names = list(reversed(g.names[1:]))
    return once(lambda: [g.remove(x) for x in names])


def build(n, seed=0):
    """CPU seconds of ``add``-ing ``n`` frames (parents and transforms drawn
    before)."""
    rng = np.random.default_rng(seed)
    parents = [-1] + rng.integers(0, np.arange(1, n)).tolist()
    names = ["world"] + [f"f{i}" for i in range(1, n)]
    tfs = list(transforms.from_rotvec(rng.normal(size=(n, 3)), rng.normal(size=(n, 3))))
    fr = Frames()
    add = fr.add
    return once(lambda: [add(names[i], names[parents[i]], tfs[i]) for i in range(1, n)])


def robot_cases(path, pin):
    """ninpos and Pinocchio on the URDF at ``path``, at one configuration."""
    model = load_urdf(path)
    q = model.random_q(0)
    cases = {"ninpos set_q + poses()": lambda: (model.set_q(q), model.poses())}
    if pin is None:
        return cases
    pm = pin.buildModelFromUrdf(path)
    pd = pm.createData()
    pq = pin.neutral(pm)

    def fk_read():
        pin.forwardKinematics(pm, pd, pq)
        pin.updateFramePlacements(pm, pd)
        return [f.homogeneous for f in pd.oMf]

    cases["Pinocchio FK + frames + reads"] = fk_read
    cases["Pinocchio C++ FK + frames"] = lambda: pin.framesForwardKinematics(pm, pd, pq)
    return cases


def robots_rows():
    robots = example_robots()
    try:
        import pinocchio as pin
    except ImportError:
        pin = None
    rows = []
    for label, rel in (("UR5", "ur_description/urdf/ur5_robot.urdf"),
                       ("Talos", "talos_data/robots/talos_full_v2.urdf")):
        if robots is None or not (robots / rel).exists():
            rows.append((label, "skipped: example-robot-data not installed"))
            continue
        rows.append((label, measure(robot_cases(str(robots / rel), pin))))
    return rows


def main(argv=None):
    n = 100_000
    t = measure(tree_cases(n), repeat=7)
    print(f"# ninpos registry benchmarks, {time.strftime('%Y-%m-%d %H:%M')}, Python "
          f"{sys.version.split()[0]}")
    per = {k: v / n * 1e9 for k, v in t.items()}
    line = (f"Frames.poses(), 1e5-frame random tree: {per['ninpos poses()']:.1f} ns a frame; "
            f"poses(out=) {per['ninpos poses(out=)']:.1f} ns "
            f"({t['ninpos poses(out=)'] / t['ninpos poses()']:.2f}x poses())")
    if "C limit refresh" in per:
        lim = per["C limit refresh"]
        line += (f"; C limit {lim:.1f} ns: poses() {per['ninpos poses()'] / lim:.2f}x, "
                 f"poses(out=) {per['ninpos poses(out=)'] / lim:.2f}x the limit")
    print(line)
    for label, what in (("show_tree", lambda f, n: once(lambda: show_tree(f))),
                        ("to_dot", lambda f, n: once(lambda: to_dot(f))),
                        ("str", lambda f, n: once(lambda: str(f))),
                        ("pickle round trip", lambda f, n: once(
                            lambda: pickle.loads(pickle.dumps(f)))),
                        ("remove all", remove_all)):
        print(f"{label}, 4k -> 16k frames: {growth(random_tree, what, 4000, 16000):.1f}x "
              f"(linear: 4x)")

    def parent_of_cost(f, n):
        return measure({"p": lambda: f.parent_of("f999")}, repeat=3)["p"]
    print(f"parent_of, 1e3 -> 1e5 frames: "
          f"{growth(random_tree, parent_of_cost, 1000, 100_000):.2f}x")
    deep = chain(150_000)
    tp = min(once(deep.poses) for _ in range(3))
    ts = min(once(lambda: show_tree(deep)) for _ in range(2))
    tk = min(once(lambda: pickle.loads(pickle.dumps(deep))) for _ in range(2))
    print(f"150,000-deep chain: poses() {tp * 1e3:.1f} ms, show_tree {ts / tp:.0f}x poses(), "
          f"pickle round trip {tk / tp:.0f}x poses()")
    tb = min(build(n) for _ in range(3))
    print(f"build 1e5 frames with add: {tb:.3f} s (CPU, best of 3)")
    for label, res in robots_rows():
        if isinstance(res, str):
            print(f"{label}: {res}")
            continue
        base = res["ninpos set_q + poses()"]
        line = f"{label}: set_q + poses() {base * 1e9:.0f} ns"
        for peer, v in res.items():
            if peer != "ninpos set_q + poses()":
                line += f"; {peer} {v * 1e9:.0f} ns ({v / base:.1f}x)"
        print(line)


if __name__ == "__main__":
    main()
