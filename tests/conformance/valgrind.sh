#!/usr/bin/env bash
# Runs conformance test binaries under valgrind's memcheck, so that a read or write out of bounds, a use after free
# or a use of uninitialised memory inside HevPlant.so or HevController.so fails the run. Leaks are not checked (the
# test process keeps its libraries loaded).
#
#   tests/conformance/valgrind.sh [TEST_FILE_STEMS [LIBTEST_ARGS...]]
#   tests/conformance/valgrind.sh                      # the default set below
#   tests/conformance/valgrind.sh arguments
#   tests/conformance/valgrind.sh state_machine every_function_in_every_state
#   tests/conformance/valgrind.sh state_machine,fmu_state
#
# TEST_FILE_STEMS: one stem of tests/*.rs, or several separated by commas, each run in turn with LIBTEST_ARGS.
# The default set is every suite that calls into the FMUs with arguments or call orders a well-behaved importer
# would not use: arguments (bad arguments), state_machine (every function in every state), fmu_state (garbage,
# truncated and corrupt FMU states), fuzz_calls (random call sequences) and fmi3_calls (the same four for the FMI 3.0
# entry points). Under valgrind the property-based tests
# run PROPTEST_CASES cases (default here 64, a quarter of their 256 without valgrind, which would take about
# 45 s more): 1 to 2 minutes in all on 2 cores, most of it fmu_state's every truncation of a saved state.
#
# Needs the FMUs (`cargo xtask fmus`; HEVSIM_FMU_DIR as for `cargo test`) and valgrind (apt-get install valgrind).
# Exit status: 0 clean; 1 valgrind found a memory error in some suite; 101 a test failed (not a memory error);
# 2 a test binary could not be built or valgrind is missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
stems=${1:-arguments,state_machine,fmu_state,fuzz_calls,fmi3_calls}
shift || true
command -v valgrind >/dev/null || { echo "valgrind.sh: valgrind is not installed" >&2; exit 2; }
overall=0
IFS=',' read -r -a names <<< "$stems"
for test_name in "${names[@]}"; do
    bin=$(cargo test --release -p hevsim-conformance --test "$test_name" --no-run --message-format=json 2>/dev/null \
        | grep -o '"executable":"[^"]*"' | tail -n 1 | cut -d'"' -f4)
    [ -x "$bin" ] || { echo "valgrind.sh: cannot build the test binary $test_name" >&2; exit 2; }
    echo "valgrind.sh: $bin $*" >&2
    start=$(date +%s)
    status=0
    # One test thread: valgrind runs threads one at a time anyway, and the report stays readable.
    PROPTEST_CASES=${PROPTEST_CASES:-64} valgrind --error-exitcode=1 --leak-check=no --quiet \
        "$bin" --test-threads=1 "$@" || status=$?
    echo "valgrind.sh: $test_name: exit status $status after $(( $(date +%s) - start )) s" >&2
    # Every suite runs; a memory error in any of them outranks a failed test.
    if [ "$status" -eq 1 ]; then
        overall=1
    elif [ "$status" -ne 0 ] && [ "$overall" -eq 0 ]; then
        overall=$status
    fi
done
exit "$overall"
