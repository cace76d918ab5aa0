"""The docstring examples run, and the demo of the README runs."""

import doctest
import re
import subprocess
import sys
from pathlib import Path

import pytest

import ninpos
import ninpos._bridge
import ninpos._coordsys
import ninpos._ros
import ninpos._transform
import ninpos.frames
import ninpos.io
import ninpos.mjcf
import ninpos.transforms
import ninpos.urdf
import ninpos.values


@pytest.mark.parametrize(
    "module",
    [ninpos._coordsys, ninpos._transform, ninpos._bridge, ninpos.values, ninpos.transforms,
     ninpos.frames, ninpos.urdf, ninpos.mjcf, ninpos.io, ninpos._ros],
    ids=lambda m: m.__name__,
)
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0


def test_demo_runs():
    out = subprocess.run(
        [sys.executable, "-m", "ninpos"], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert "tool origin in WCS:" in out
    assert "Lock the elbow" in out
    # The shoulder turned 90 degrees: the tool moved from (2.5, 0, 0.5) to (1, 1.5, 0.5).
    assert "[2.5 0.  0.5]" in out and "[1.  1.5 0.5]" in out


README = Path(__file__).resolve().parent.parent / "README.md"
README_BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


@pytest.mark.parametrize("block", README_BLOCKS,
                         ids=[f"block{i}" for i in range(len(README_BLOCKS))])
def test_readme_python_blocks_run(block):
    """Every ```python block of the README runs as written (a block that
    imports an optional package, such as dask, where it is installed)."""
    for mod in re.findall(r"^(?:import|from) (\w+)", block, re.M):
        pytest.importorskip(mod, reason=f"the block imports {mod} "
                            "(pip install 'ninpos[test-peers]')")
    exec(compile(block, str(README), "exec"), {})


def test_readme_has_python_blocks():
    assert len(README_BLOCKS) >= 3
