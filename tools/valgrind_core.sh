#!/usr/bin/env bash
# Build ninpos with NINPOS_CYTHON_DEBUG=1 in a temporary copy of the source
# (the in-place build of the checkout is left alone) and run the core tests
# under valgrind memcheck.  Fails (exit 1) on any invalid read/write, use of
# uninitialised values, invalid free, or bytes "definitely lost" in a stack
# that passes through ninpos code.
#
# Usage: tools/valgrind_core.sh [pytest args...]   (default: the core tests)
# Env:   NINPOS_VALGRIND_KEEP=1 keeps the temp dir; NINPOS_VALGRIND_LOG=path;
#        NINPOS_FUZZ_CASES=n decoder fuzz cases (default 300 here).
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
[ "${NINPOS_VALGRIND_KEEP:-0}" = 1 ] || trap 'rm -rf "$work"' EXIT
log="${NINPOS_VALGRIND_LOG:-$work/valgrind.log}"

echo "== copy and debug build in $work"
# Only tracked and new source files: no .so/.c of the checkout's own build.
(cd "$src" && git ls-files -co --exclude-standard -z) | (cd "$src" && xargs -0 cp --parents -t "$work")
cd "$work"
# The real interpreter, not a wrapper script (pyenv shims are bash scripts,
# and valgrind would check bash).
py="$(python -c 'import sys; print(sys.executable)')"
NINPOS_CYTHON_DEBUG=1 "$py" setup.py build_ext --inplace -j 2 >"$work/build.log" 2>&1 \
    || { tail -30 "$work/build.log"; exit 1; }
# The debug build's warnings, shown (the log goes with the temp folder).
grep -i "warning" "$work/build.log" | sort -u | head -40 || true

if [ "$#" -eq 0 ]; then
    # The core, the named layer and time (registry, stamped walks), and the
    # ROS message decoder on message bytes with its fuzz cases (fewer under
    # valgrind).  Left out: the cost-ratio and 150,000-deep tests and the
    # tests that write bags with rosbags (read_tf_bag, bit_for_bit): minutes
    # under memcheck, no ninpos memory that the others do not reach.
    set -- tests/test_bad_input.py tests/test_deep.py tests/test_stateful.py \
           tests/test_registry.py tests/test_stateful_registry.py tests/test_frames_time.py \
           tests/test_rosmsg.py \
           -k "not freeing_deep_chains and not calls_are_linear and not calls_do_not_grow and not deep_chain and not read_tf_bag and not bit_for_bit" \
           -p no:cacheprovider -q
fi
export NINPOS_FUZZ_CASES="${NINPOS_FUZZ_CASES:-300}"

echo "== valgrind memcheck: python -m pytest $*"
start=$(date +%s)
# PYTHONMALLOC=malloc: every Python allocation goes through malloc, so
# memcheck sees it (pymalloc's arenas would hide errors and leaks).
status=0
NINPOS_STATEFUL_EXAMPLES=4 PYTHONMALLOC=malloc valgrind --tool=memcheck --error-exitcode=99 \
    --leak-check=full --show-leak-kinds=definite --errors-for-leak-kinds=none \
    --suppressions="$src/tools/valgrind-python.supp" --num-callers=40 \
    --log-file="$log" "$py" -m pytest "$@" || status=$?
echo "== valgrind run took $(( $(date +%s) - start )) s (pytest/valgrind status $status)"

parse=0
"$py" - "$log" <<'PY' || parse=$?
import re, sys
text = open(sys.argv[1]).read()
records = re.split(r"\n==\d+== \n", text)
bad = []
kinds = ("Invalid read", "Invalid write", "Invalid free", "uninitialised",
         "Mismatched free", "Source and destination overlap")
for rec in records:
    if any(k in rec for k in kinds) and "ninpos" in rec:
        bad.append(rec)
    elif "definitely lost" in rec and "loss record" in rec and "ninpos" in rec:
        bad.append(rec)
summary = re.findall(r"==\d+== (ERROR SUMMARY: .*|   definitely lost: .*|"
                     r"   indirectly lost: .*|   possibly lost: .*)", text)
print("\n".join(summary))
errors_any = sum(int(m) for m in re.findall(r"ERROR SUMMARY: (\d+) errors", text))
print(f"records in ninpos frames: {len(bad)} (errors anywhere: {errors_any})")
for rec in bad[:20]:
    print(rec[:3000])
sys.exit(1 if bad else 0)
PY
# pytest failing under valgrind (status 1) is a failure too; 99 is valgrind's
# own error exit, judged by the ninpos filter above.
if [ "$status" -ne 0 ] && [ "$status" -ne 99 ]; then
    echo "pytest failed under valgrind (status $status)"; exit 1
fi
exit "$parse"
