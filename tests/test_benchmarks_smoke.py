"""The benchmark suite runs, and every peer computes what ninpos computes.

This checks the comparison, not the speed: on tiny sizes, each peer's answer
on the shared data must equal ninpos's (independent implementations: NumPy,
pytransform3d, Pinocchio, SciPy, a plain C loop).
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import ninpos

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def cases():
    os.environ["NINPOS_BENCH_MODE"] = "tiny"
    sys.path.insert(0, ROOT)
    import importlib

    import benchmarks.cases as mod

    mod = importlib.reload(mod)     # sizes are read at import
    yield mod
    os.environ.pop("NINPOS_BENCH_MODE", None)


def _all_cases(cases):
    for op, (fn, _label, sizes) in cases.OPERATIONS.items():
        if op == "capi_walk":
            continue            # built and checked in test_suite_runs
        for size in sizes:
            yield op, size, fn(size)


def test_peers_agree_with_ninpos(cases):
    checked = 0
    for op, size, impls in _all_cases(cases):
        ref_name = next((n for n, c in impls.items()
                         if n.startswith("ninpos") and isinstance(c, cases.Case)), None)
        if ref_name is None:            # the ninpos side is on another branch
            ref_name = next((n for n, c in impls.items() if isinstance(c, cases.Case)), None)
        if ref_name is None:            # nothing of this operation in this build
            continue
        ref = np.asarray(impls[ref_name].result(), dtype=float)
        for name, case in impls.items():
            if isinstance(case, cases.Skip) or name == ref_name:
                continue
            got = case.result()
            if got is None:             # a floor (memcpy): no answer to compare
                continue
            # The bridge cases share one tree that "bridge + move" moves: compare
            # each with the (non-moving) reference read in the state it left.
            expected = (np.asarray(impls[ref_name].result(), dtype=float)
                        if op == "bridge" else ref)
            tol = 1e-5 if op.endswith("f32") else 1e-9
            np.testing.assert_allclose(np.asarray(got, dtype=float), expected, rtol=tol, atol=tol,
                                       err_msg=f"{op} size {size}: {name} vs {ref_name}")
            checked += 1
    assert checked > 20


def test_skips_name_the_missing_piece(cases):
    for _op, _size, impls in _all_cases(cases):
        for case in impls.values():
            if isinstance(case, cases.Skip):
                assert case.reason.strip()


def test_suite_runs(tmp_path):
    """``python -m benchmarks --tiny`` runs every benchmark and writes its report."""
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--tiny", "--out",
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (js,) = tmp_path.glob("*.json")
    assert list(tmp_path.glob("*.png"))
    result = json.loads(js.read_text())
    assert result["machine"]["cpu"] and result["machine"]["versions"]["numpy"]
    ops = result["operations"]
    for op in ("frame_to_world", "leaf_to_leaf", "move_then_query", "build_tree",
               "frame_to_world_locked", "frame_to_world_out"):
        rows = next(iter(ops[op]["sizes"].values()))
        ninpos_rows = [r for name, r in rows.items() if name.startswith("ninpos")]
        assert any("median_s" in r and r["median_s"] > 0 for r in ninpos_rows), op
    capi_rows = next(iter(ops["capi_walk"]["sizes"].values()))
    from benchmarks import capi

    assert "median_s" in capi_rows[capi.CONSUMER]
    assert "median_s" in capi_rows[capi.floor_name()]
    assert capi_rows[capi.CONSUMER]["x_floor"] > 0


def test_capi_consumer_agrees(cases):
    """The consumer (public ``ninpos.capi``) and every C floor walk the same chain."""
    from benchmarks import capi

    try:
        mod = capi.build()
    except RuntimeError as exc:   # pragma: no cover - no compiler
        pytest.fail(str(exc))
    impls = capi.capi_walk(3)
    consumer, floor = impls[capi.CONSUMER], impls[capi.floor_name()]
    chain = cases.Chain(3)
    ref = np.linalg.multi_dot(chain.tfs)
    np.testing.assert_allclose(consumer.result(), ref, atol=1e-12)
    np.testing.assert_allclose(floor.result(), ref, atol=1e-12)
    # Both floors, whichever the table shows, against NumPy on a longer chain.
    chain = cases.Chain(50)
    ref = np.linalg.multi_dot(chain.tfs)
    walker = mod.RefChain(np.ascontiguousarray(np.stack(chain.tfs)))
    out = np.empty(16)
    for simd in (False, True) if mod.simd_available() else (False,):
        walker.walk(3, out, simd)
        np.testing.assert_allclose(out.reshape(4, 4), ref, atol=1e-12, err_msg=f"simd={simd}")
    if not mod.simd_available():
        with pytest.raises(ValueError, match="AVX2"):
            walker.walk(1, out, True)
    # The consumer's status code comes from the public API: a WCS handle walks
    # to the identity.
    assert mod.consumer_walk(ninpos.WCS, 1, out) == 0
    np.testing.assert_array_equal(out.reshape(4, 4), np.eye(4))


def test_direct_times_every_implementation_in_turns(cases, monkeypatch, capsys):
    """``benchmarks.direct`` prints one row per implementation of each case
    named, with its ratio to ninpos, and warms the CPU up first."""
    import benchmarks.direct as direct

    spun = []
    real = direct.time.perf_counter
    monkeypatch.setattr(direct.time, "perf_counter", lambda: spun.append(1) or real())
    direct.main(["frame_to_world_out,leaf_to_leaf", "1", "--number", "3", "--repeat", "2"])
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert len(spun) > 2                              # the busy warm-up ran
    assert [r[2] for r in rows if r[0] == "frame_to_world_out"] == ["ninpos", "numpy"]
    names = [" ".join(r[2:-3]) for r in rows if r[0] == "leaf_to_leaf" and "skipped" not in r]
    assert names[:3] == ["ninpos", "ninpos np.asarray", "ninpos snapshot mapCS(a, b)"]
    for r in rows:
        if "skipped" not in " ".join(r):
            assert r[-2] == "ns" and float(r[-3]) > 0 and r[-1].endswith("x")
    firsts = {}
    for r in rows:
        firsts.setdefault(r[0], r)
    assert [r[-1] for r in firsts.values()] == ["1.00x", "1.00x"]   # ratios to ninpos
