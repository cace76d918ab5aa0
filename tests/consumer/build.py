"""Build and load the consumers in this folder: one build for every user.

``build(folder)`` copies ``setup.py`` and the ``.pyx`` files here into
``folder``, runs ``setup.py`` with ``sys.executable`` and
``include_path=[ninpos.get_include()]`` (so it works against an in-place
build, an editable install and an installed wheel alike), and returns a
``Built`` record: the loaded modules by name and the build's output.  The
tests share one build through the session fixture of ``tests/conftest.py``;
``benchmarks/capi.py`` loads this file to build the same consumer.

OpenMP is used where the compiler is GCC or Clang on a POSIX system other
than macOS; when that build fails (no OpenMP runtime), it is built again
without, and ``prange`` then runs serially (``HAVE_OPENMP`` says which).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODULES = ("ninpos_consumer", "ninpos_internal_consumer")


@dataclass
class Built:
    modules: dict        # module name -> loaded module
    log: str             # stdout + stderr of the successful build
    folder: Path


def _want_openmp():
    cc = sysconfig.get_config_var("CC") or ""
    return os.name == "posix" and sys.platform != "darwin" and ("gcc" in cc or "cc" in cc)


def _run(folder, openmp):
    import ninpos

    env = dict(os.environ, NINPOS_INCLUDE=ninpos.get_include(),
               CONSUMER_OPENMP="1" if openmp else "0")
    return subprocess.run([sys.executable, "setup.py"], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=600)


def _load(folder, name):
    (so,) = [p for p in Path(folder).iterdir()
             if p.name.startswith(name + ".") and p.suffix in (".so", ".pyd")]
    spec = importlib.util.spec_from_file_location(name, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def build(folder):
    """Build every consumer in ``folder``; ``RuntimeError`` with the log on failure."""
    folder = Path(folder)
    for name in ("setup.py", *(m + ".pyx" for m in MODULES)):
        shutil.copy(HERE / name, folder)
    openmp = _want_openmp()
    res = _run(folder, openmp)
    if res.returncode != 0 and openmp:      # no OpenMP runtime: build serially
        res = _run(folder, False)
    log = res.stdout + res.stderr
    if res.returncode != 0:
        raise RuntimeError("the Cython consumers of ninpos did not build:\n" + log[-4000:])
    shutil.rmtree(folder / "build", ignore_errors=True)
    return Built({name: _load(folder, name) for name in MODULES}, log, folder)
