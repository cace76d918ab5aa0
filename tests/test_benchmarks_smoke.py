"""The benchmark suite runs, its one timer times what it says, and every
peer computes what ninpos computes.

This checks the comparison, not the speed: on tiny sizes, each peer's answer
on the shared data must equal ninpos's (independent implementations: NumPy,
pytransform3d, Pinocchio, SciPy, the C limit in ``benchmarks/limit.c``).  A
peer that is not installed is skipped, naming the extra that brings it.
"""

import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import ninpos

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

#: peer -> (the module it needs, how to install it, its implementations' prefix)
PEERS = {
    "numpy": ("numpy", "a dependency of ninpos", "numpy"),
    "pytransform3d": ("pytransform3d", "pip install 'ninpos[test-peers]'", "pytransform3d"),
    "pinocchio": ("pinocchio", "package pin: pip install 'ninpos[test-peers]'", "pinocchio"),
    "scipy": ("scipy", "pip install 'ninpos[test]'", "scipy"),
}


@pytest.fixture(scope="module")
def cases():
    os.environ["NINPOS_BENCH_MODE"] = "tiny"
    import benchmarks.cases as mod
    import benchmarks.transforms as tmod

    mod = importlib.reload(mod)     # sizes are read at import
    tmod = importlib.reload(tmod)
    yield mod, {**mod.OPERATIONS, **tmod.OPERATIONS}
    os.environ.pop("NINPOS_BENCH_MODE", None)


def _all_cases(mod, operations):
    for op, (fn, _label, sizes) in operations.items():
        if op == "capi_walk":
            continue            # built once, in test_capi_consumer_agrees_with_ninpos
        for size in sizes:
            yield op, size, fn(size)


def _compare(mod, operations, accept):
    """Compare every implementation ``accept``-ed with ninpos; how many were."""
    checked = 0
    for op, size, impls in _all_cases(mod, operations):
        ref_name = next((n for n, c in impls.items()
                         if n.startswith("ninpos") and isinstance(c, mod.Case)), None)
        if ref_name is None:            # nothing of ninpos for this operation in this build
            continue
        ref = np.asarray(impls[ref_name].result(), dtype=float)
        for name, case in impls.items():
            if name == ref_name or not accept(name) or isinstance(case, mod.Skip):
                continue
            got = case.result()
            if got is None:             # a floor (memcpy): no answer to compare
                continue
            # The bridge cases share one tree that "bridge + move" moves: compare
            # each with the (non-moving) reference read in the state it left.
            expected = (np.asarray(impls[ref_name].result(), dtype=float)
                        if op == "bridge" else ref)
            tol = 1e-5 if op.endswith("f32") else 1e-9
            np.testing.assert_allclose(np.asarray(got, dtype=float), expected, rtol=tol,
                                       atol=tol, err_msg=f"{op} size {size}: {name} vs {ref_name}")
            checked += 1
    return checked


@pytest.mark.parametrize("peer", list(PEERS))
def test_peer_agrees_with_ninpos(cases, peer):
    module, extra, prefix = PEERS[peer]
    try:
        importlib.import_module(module)
    except ImportError:
        pytest.skip(f"{peer} not installed ({extra})")
    mod, operations = cases
    assert _compare(mod, operations, lambda name: name.startswith(prefix)) > 0


def test_ninpos_variants_agree(cases):
    """ninpos's own rows (``out=``, locked, ``np.asarray``...) agree with its first."""
    mod, operations = cases
    assert _compare(mod, operations, lambda name: name.startswith("ninpos")) > 10


def test_c_limit_agrees_with_ninpos(cases):
    from benchmarks import limit

    try:
        limit.load()
    except RuntimeError as exc:
        pytest.skip(f"the C limit is not built here: {exc}")
    mod, operations = cases
    # walks, maps, the move, the refresh of a tree, both point maps
    assert _compare(mod, operations, lambda name: name == limit.LIMIT) >= 7


def test_skips_name_the_missing_piece(cases):
    mod, operations = cases
    for _op, _size, impls in _all_cases(mod, operations):
        for case in impls.values():
            if isinstance(case, mod.Skip):
                assert case.reason.strip()


@pytest.mark.slow
def test_suite_runs(tmp_path):
    """``python -m benchmarks --tiny`` runs every benchmark and writes its report."""
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--tiny", "--out",
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (js,) = tmp_path.glob("*.json")
    assert list(tmp_path.glob("*.png"))
    (md,) = tmp_path.glob("*.md")
    assert "## Summary" in md.read_text()
    result = json.loads(js.read_text())
    assert result["machine"]["cpu"] and result["machine"]["versions"]["numpy"]
    ops = result["operations"]
    for op in ("frame_to_world", "leaf_to_leaf", "move_then_query", "build_tree",
               "frame_to_world_locked", "frame_to_world_out", "tree_poses", "capi_walk"):
        rows = next(iter(ops[op]["sizes"].values()))
        ninpos_rows = [r for name, r in rows.items() if name.startswith("ninpos")]
        assert any("time_s" in r and r["time_s"] > 0 for r in ninpos_rows), op
    from benchmarks import capi, limit

    capi_rows = next(iter(ops["capi_walk"]["sizes"].values()))
    assert capi_rows[capi.CONSUMER]["time_s"] > 0
    if "skipped" not in capi_rows[limit.LIMIT]:
        assert capi_rows[capi.CONSUMER]["x_limit"] > 0


def test_capi_consumer_agrees_with_ninpos(cases, consumer):
    """The consumer (public ``ninpos.capi``, the tests' build) and the C limit
    walk the same chain as NumPy."""
    from benchmarks import capi, limit

    mod, _ = cases
    impls = capi.capi_walk(3, consumer=consumer)
    ref = np.linalg.multi_dot(mod.Chain(3).tfs)
    np.testing.assert_allclose(impls[capi.CONSUMER].result(), ref, atol=1e-12)
    if isinstance(impls[limit.LIMIT], mod.Skip):
        pytest.skip(impls[limit.LIMIT].reason)
    np.testing.assert_allclose(impls[limit.LIMIT].result(), ref, atol=1e-12)
    np.testing.assert_allclose(limit.walk_case(mod.Chain(50).tfs).result(),
                               np.linalg.multi_dot(mod.Chain(50).tfs), atol=1e-12)
    assert np.asarray(consumer.walk_many(ninpos.WCS, 1)).tolist() == np.eye(4).tolist()


# -- the timer -----------------------------------------------------------------------------

class FakeClock:
    """A clock that only the cases advance: each call costs what it says."""

    def __init__(self):
        self.now = 0.0
        self.calls = []

    def __call__(self):
        return self.now

    def case(self, name, cost):
        """A case costing ``cost`` seconds a call (``cost``: a float, or a
        function of the call's index)."""
        def fn():
            k = sum(1 for c in self.calls if c == name)
            self.calls.append(name)
            self.now += cost(k) if callable(cost) else cost
        return fn


@pytest.fixture
def clock(monkeypatch):
    from benchmarks import common

    fake = FakeClock()
    monkeypatch.setattr(common, "_clock", fake)
    return fake


def test_measure_takes_turns_after_warmup(clock):
    from benchmarks.common import measure

    got = measure({"a": clock.case("a", 1e-3), "b": clock.case("b", 2e-3)},
                  number=2, repeat=3, warmup=1)
    assert got == pytest.approx({"a": 1e-3, "b": 2e-3})
    assert clock.calls == ["a", "b"] + ["a", "a", "b", "b"] * 3


def test_measure_chooses_calls_per_repeat(clock):
    from benchmarks.common import measure

    got = measure({"fast": clock.case("fast", 1e-4), "slow": clock.case("slow", 0.04)},
                  repeat=2, warmup=0)
    assert got == pytest.approx({"fast": 1e-4, "slow": 0.04})
    timed = clock.calls[clock.calls.index("slow") + 1:]    # after the calibration
    n_fast = timed.count("fast") // 2
    assert 0.020 <= n_fast * 1e-4 <= 0.050          # a repeat lasts 20-50 ms
    assert timed.count("slow") == 2                  # one call a repeat for a slow case


def test_measure_min_and_median(clock):
    from benchmarks.common import measure

    costs = [5e-3, 1e-3, 3e-3, 9e-3, 2e-3]          # one call a repeat
    case = {"x": clock.case("x", lambda k: costs[k])}
    assert measure(case, number=1, repeat=5, warmup=0) == {"x": pytest.approx(1e-3)}
    clock.calls.clear()
    assert measure(case, number=1, repeat=5, warmup=0,
                   stat="median") == {"x": pytest.approx(3e-3)}


@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"stat": "mean"}, ValueError, "stat must be one of"),
    ({"repeat": 0}, ValueError, "repeat must be at least 1"),
    ({"number": 0}, ValueError, "number must be at least 1"),
    ({"warmup": -1}, ValueError, "warmup must be at least 0"),
])
def test_measure_rejects_bad_options(clock, kwargs, exc, match):
    from benchmarks.common import measure

    with pytest.raises(exc, match=match):
        measure({"a": clock.case("a", 1e-3)}, **kwargs)
    assert clock.calls == []                          # nothing ran


def test_measure_rejects_a_case_that_is_not_callable(clock):
    from benchmarks.common import measure

    with pytest.raises(TypeError, match="case 'b' is not callable"):
        measure({"a": clock.case("a", 1e-3), "b": 3})
    assert clock.calls == []
