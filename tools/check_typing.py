"""Check the typing of the installed (or in-place built) ninpos package.

1. Every compiled public module has a ``.pyi`` beside it, and ``py.typed``
   exists.  A compiled module is public when its name has no leading
   underscore or when ``ninpos`` re-exports something defined in it (so
   ``_coordsys`` is, the internal ``_node`` is not): new modules are picked up
   without editing this script.
2. ``python -m mypy.stubtest ninpos`` with ``tests/stubtest_allowlist.txt``.
3. ``mypy --strict tests/typed_example.py``.

Run with the interpreter that has ninpos (``python tools/check_typing.py``,
also from the repository root after ``build_ext --inplace``).  The checkers run
in a temporary folder with ``PYTHONPATH=ninpos.get_include()``, so they check
the same ninpos this script imported (in place, editable or wheel), not a
source folder that happens to be the working directory.
"""

import importlib
import importlib.machinery
import os
import pkgutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def compiled_public_modules(pkg):
    exported = {getattr(getattr(pkg, name), "__module__", None) for name in pkg.__all__}
    out = []
    for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
        mod = importlib.import_module(info.name)
        path = getattr(mod, "__file__", "") or ""
        if not path.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)):
            continue
        short = info.name.rsplit(".", 1)[1]
        if not short.startswith("_") or info.name in exported:
            out.append((info.name, Path(path)))
    return out


def main():
    import ninpos

    failures = []
    pkg_dir = Path(ninpos.__file__).parent
    if not (pkg_dir / "py.typed").is_file():
        failures.append(f"missing {pkg_dir / 'py.typed'}")
    modules = compiled_public_modules(ninpos)
    for name, so in modules:
        stub = so.parent / (name.rsplit(".", 1)[1] + ".pyi")
        if not stub.is_file():
            failures.append(f"compiled public module {name} has no stub {stub}")
    print("compiled public modules:", ", ".join(n for n, _ in modules))
    cmds = [
        [sys.executable, "-m", "mypy.stubtest", "ninpos",
         "--allowlist", str(ROOT / "tests" / "stubtest_allowlist.txt")],
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental",
         str(ROOT / "tests" / "typed_example.py")],
    ]
    env = dict(os.environ, PYTHONPATH=ninpos.get_include())
    with tempfile.TemporaryDirectory() as tmp:
        for cmd in cmds:
            print("+", " ".join(cmd[1:]), flush=True)
            if subprocess.run(cmd, cwd=tmp, env=env).returncode != 0:
                failures.append(" ".join(cmd[1:4]) + " failed")
    if failures:
        print("\n".join(["typing check FAILED:"] + failures))
        return 1
    print("typing check passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
