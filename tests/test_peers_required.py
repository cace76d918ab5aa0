"""NINPOS_REQUIRE_PEERS=1 turns a missing peer into a failure (tests/conftest.py):
pytest run in a subprocess on a folder holding a copy of the conftest."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.version_info < (3, 11),
                                reason="the copy reads its pyproject.toml with tomllib (3.11+)")

TEST = '''import pytest

def test_uses_a_peer():
    pytest.importorskip("ninpos_no_such_peer", reason="needs a peer")

def test_other_skips_stay():
    pytest.skip("a reason that is not a missing module")
'''


def _run(tmp_path, peers, require):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "pyproject.toml").write_text(
        "[project]\nname = 'x'\n[project.optional-dependencies]\n"
        f"test-peers = {peers!r}\n")
    (tmp_path / "test_peer.py").write_text(TEST)
    env = dict(os.environ)
    env.pop("NINPOS_REQUIRE_PEERS", None)
    if require:
        env["NINPOS_REQUIRE_PEERS"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), str(tmp_path)],
                          capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)


def test_without_the_variable_a_missing_peer_skips(tmp_path):
    r = _run(tmp_path, ["numpy>=1"], require=False)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 skipped" in r.stdout and "needs a peer" in r.stdout


def test_with_the_variable_a_missing_peer_fails(tmp_path):
    r = _run(tmp_path, ["numpy>=1"], require=True)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 failed, 1 skipped" in r.stdout
    assert "NINPOS_REQUIRE_PEERS=1: ninpos_no_such_peer is required" in r.stdout


def test_with_the_variable_an_uninstalled_extra_stops_the_run(tmp_path):
    r = _run(tmp_path, ["numpy>=1", "ninpos-no-such-dist>=1"], require=True)
    assert r.returncode == 4, r.stdout + r.stderr         # a usage error: nothing ran
    assert "these peers do not import: ninpos_no_such_dist" in r.stderr
