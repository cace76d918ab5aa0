#!/usr/bin/env bash
# Packaging check: build the sdist and the wheel, inspect them (interface
# files, C headers, license; the size of the wheel and of each compiled
# module, which must carry no debug information), install the wheel into a
# fresh virtual environment and use it from outside the source tree (import,
# demo, the Cython consumer and header tests, stubtest, mypy --strict), then
# rebuild with POS_OFFSET_DEFAULT_HOP_LIMIT=16 and check the limit took.
#
# Usage: tools/check_packaging.sh   (from anywhere; ~4-6 min on 2 cores)
# NINPOS_PKG_TMP=dir keeps the work folder (default: a temp folder, removed).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${NINPOS_PKG_TMP:-$(mktemp -d)}"
mkdir -p "$work"
[ -n "${NINPOS_PKG_TMP:-}" ] || trap 'rm -rf "$work"' EXIT
py="${PYTHON:-python3}"
step() { echo "== packaging: $*"; }

step "build sdist and wheel (the wheel is built from the sdist)"
"$py" -m pip install --quiet --root-user-action=ignore build
"$py" -m build --outdir "$work/dist" "$root" >"$work/build.log" 2>&1 \
    || { tail -50 "$work/build.log"; exit 1; }
# The build's warnings, shown (the log itself goes with the temp folder).
grep -i "warning" "$work/build.log" | sort -u | head -40 || true
sdist=$(ls "$work"/dist/ninpos-*.tar.gz)
wheel=$(ls "$work"/dist/ninpos-*.whl)

step "contents of $(basename "$sdist") and $(basename "$wheel")"
"$py" - "$sdist" "$wheel" "$root" <<'PY'
import os, sys, tarfile, zipfile
sdist, wheel, root = sys.argv[1:]
s = {n.split("/", 1)[1] for n in tarfile.open(sdist).getnames() if "/" in n}
w = set(zipfile.ZipFile(wheel).namelist())
# The C headers, installed where ninpos.get_include() points.
headers = sorted(f"ninpos/src/{h}" for h in os.listdir(os.path.join(root, "ninpos", "src"))
                 if h.endswith(".h"))
assert headers, "no C headers in the source tree"
need_s = ["README.md", "LICENSE", "MANIFEST.in", "setup.py", "pyproject.toml", "ninpos/py.typed",
          "ninpos/capi.pxd", "ninpos/capi.pyx", "ninpos/_node.pxd", "ninpos/_kernels.pxd",
          "ninpos/_coordsys.pyi", "tests/test_cython_api.py", "tests/capi_abi.json",
          "tests/consumer/ninpos_consumer.pyx", "benchmarks/README.md"]
need_w = ["ninpos/py.typed", "ninpos/capi.pxd", "ninpos/_node.pxd", "ninpos/_kernels.pxd",
          "ninpos/_coordsys.pxd", "ninpos/traits.pxd", "ninpos/_transform.pxd",
          "ninpos/_coordsys.pyi", "ninpos/_transform.pyi", "ninpos/traits.pyi",
          "ninpos/capi.pyi"]
# Every .pxd / .pyi / .pyx of the source package goes into the sdist, every
# .pxd / .pyi into the wheel, with each compiled module.
need_s += [n for n in s if n.startswith("ninpos/") and n.endswith((".pxd", ".pyi", ".pyx"))]
need_w += [n.replace(".pyx", ".pxd") for n in s
           if n.startswith("ninpos/") and n.endswith(".pyx")
           and n.replace(".pyx", ".pxd") in s]
dist_info = next(n.split("/")[0] for n in w if n.split("/")[0].endswith(".dist-info"))
need_s += headers
need_w += headers + [f"{dist_info}/licenses/LICENSE"]
missing = [f"sdist: {n}" for n in need_s if n not in s] + [f"wheel: {n}" for n in need_w if n not in w]
mods = [n[len("ninpos/"):-4] for n in s if n.startswith("ninpos/") and n.endswith(".pyx")]
for m in mods:
    if not any(x.startswith(f"ninpos/{m}.") and x.endswith((".so", ".pyd")) for x in w):
        missing.append(f"wheel: compiled ninpos/{m}")
stray = [n for n in s if n.endswith((".so", ".c")) and n.startswith("ninpos/")]
if missing or stray:
    sys.exit("missing:\n  " + "\n  ".join(missing) + "\nstray:\n  " + "\n  ".join(stray))
print(f"sdist {len(s)} files, wheel {len(w)} files: all interface files and headers present")
meta = zipfile.ZipFile(wheel).read(f"{dist_info}/METADATA").decode()
assert "License-Expression: MIT" in meta, "wheel METADATA has no License-Expression: MIT"
PY

step "sizes (release builds carry no debug information)"
"$py" - "$wheel" <<'PY'
import os, sys, zipfile
wheel = sys.argv[1]
z = zipfile.ZipFile(wheel)
mods = [i for i in z.infolist() if i.filename.endswith((".so", ".pyd"))]
print(f"{os.path.basename(wheel)}: {os.path.getsize(wheel) / 1024:.1f} KiB")
for i in sorted(mods, key=lambda i: i.filename):
    print(f"  {i.file_size / 1024:8.1f} KiB ({i.compress_size / 1024:7.1f} KiB zipped)  {i.filename}")
print(f"  {sum(i.file_size for i in mods) / 1024:8.1f} KiB in {len(mods)} compiled modules")
debug = [i.filename for i in mods if b".debug_info" in z.read(i.filename)]
if debug:
    sys.exit("compiled modules with debug information:\n  " + "\n  ".join(debug))
PY

step "fresh virtual environment with the wheel"
"$py" -m venv "$work/venv"
vpy="$work/venv/bin/python"
"$vpy" -m pip install --quiet --upgrade pip
"$vpy" -m pip install --quiet "$wheel[test,test-peers]" "mypy>=1.18"   # mypy: stubtest below
cd "$work"     # not the source tree: everything below uses the installed wheel
"$vpy" - <<'PY'
import os, sys, ninpos
where = os.path.dirname(ninpos.__file__)
assert where.startswith(sys.prefix), f"ninpos imported from {where}, not the venv"
assert os.path.isfile(os.path.join(ninpos.get_include(), "ninpos", "capi.pxd"))
print("installed at", where, "- include", ninpos.get_include())
PY
if "$vpy" -c "import importlib.util as u, sys; sys.exit(u.find_spec('ninpos.__main__') is None)"; then
    step "demo: python -m ninpos"
    "$vpy" -m ninpos
else
    step "no ninpos.__main__ on this branch: running tests/typed_example.py as the demo"
    "$vpy" "$root/tests/typed_example.py"
fi

step "the Cython consumer, header and ABI tests against the wheel"
"$vpy" -m pytest -q -p no:cacheprovider --rootdir "$root" \
    "$root/tests/test_cython_api.py" "$root/tests/test_headers.py" \
    "$root/tests/test_capi_abi.py"

step "stubtest and mypy --strict against the wheel"
"$vpy" "$root/tools/check_typing.py"

step "rebuild with POS_OFFSET_DEFAULT_HOP_LIMIT=16"
POS_OFFSET_DEFAULT_HOP_LIMIT=16 "$vpy" -m pip wheel --quiet --no-deps \
    --wheel-dir "$work/dist16" "$sdist" >"$work/build16.log" 2>&1 \
    || { tail -50 "$work/build16.log"; exit 1; }
grep -i "warning" "$work/build16.log" | sort -u | head -40 || true
"$vpy" -m pip install --quiet --no-deps --force-reinstall "$work"/dist16/ninpos-*.whl
"$vpy" - <<'PY'
import numpy as np
import ninpos
from ninpos import WCS, Coordsys, HopLimitExceededError
assert ninpos.pos_offset_default_hop_limit == 16, ninpos.pos_offset_default_hop_limit
cs = WCS
for _ in range(16):
    cs = Coordsys(cs, np.eye(4))
cs.tf_to_WCS()                        # depth 16: within the default limit
deep = Coordsys(cs, np.eye(4))        # depth 17
try:
    deep.tf_to_WCS()
except HopLimitExceededError as e:
    assert "hop_limit=16" in str(e), e
else:
    raise SystemExit("depth-17 walk did not raise with the default limit 16")
assert deep.tf_to_WCS(hop_limit=17).shape == (4, 4)
print("POS_OFFSET_DEFAULT_HOP_LIMIT=16 build: default limit 16, depth 17 raises")
PY
echo "packaging check passed"
