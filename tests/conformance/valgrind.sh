#!/usr/bin/env bash
# Runs a conformance test binary (default: tests/arguments.rs, every test) under valgrind's memcheck, so that a
# read or write out of bounds, a use after free or a use of uninitialised memory inside HevPlant.so or
# HevController.so fails the run. Leaks are not checked (the test process keeps its libraries loaded).
#
#   tests/conformance/valgrind.sh [TEST_FILE_STEM [LIBTEST_ARGS...]]
#   tests/conformance/valgrind.sh arguments
#   tests/conformance/valgrind.sh state_machine every_function_in_every_state
#
# Needs the FMUs (`cargo xtask fmus`; HEVSIM_FMU_DIR as for `cargo test`) and valgrind (apt-get install valgrind).
# Exit status: 0 clean; 1 valgrind found a memory error; 101 a test failed (not a memory error).
set -euo pipefail
cd "$(dirname "$0")/../.."
test_name=${1:-arguments}
shift || true
command -v valgrind >/dev/null || { echo "valgrind.sh: valgrind is not installed" >&2; exit 2; }
bin=$(cargo test --release -p hevsim-conformance --test "$test_name" --no-run --message-format=json 2>/dev/null \
    | grep -o '"executable":"[^"]*"' | tail -n 1 | cut -d'"' -f4)
[ -x "$bin" ] || { echo "valgrind.sh: cannot build the test binary $test_name" >&2; exit 2; }
echo "valgrind.sh: $bin $*" >&2
start=$(date +%s)
status=0
# One test thread: valgrind runs threads one at a time anyway, and the report stays readable.
PROPTEST_CASES=${PROPTEST_CASES:-16} valgrind --error-exitcode=1 --leak-check=no --quiet \
    "$bin" --test-threads=1 "$@" || status=$?
echo "valgrind.sh: exit status $status after $(( $(date +%s) - start )) s" >&2
exit "$status"
