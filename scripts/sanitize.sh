#!/usr/bin/env bash
# `make sanitize`: builds the native library with AddressSanitizer, LeakSanitizer and UBSan (which
# halts on the first error) into build-asan/, then runs on lavapipe
#   (a) tests/native/cycles.cpp: 100 create -> set_scene -> configure -> render -> read back ->
#       destroy cycles through the C ABI, with the error paths between them;
#   (b) the Python tests given as arguments, with libasan preloaded into Python and HYBRIDVK_LIB
#       pointing at the instrumented library (their CLI subprocesses inherit both).
# Any sanitizer report or validation message fails the run. tests/native/lsan.supp holds the
# suppressions, each justified there; none matches our library.
#
# Where leaks are checked: LeakSanitizer stops the world at exit from a ptrace-ing tracer thread,
# and on some CI runners that tracer fails now and then ("LeakSanitizer has encountered a fatal
# error ... does not work under ptrace", google/sanitizers#1353; seen once in CI on a CLI child,
# never in 150 local runs): a failure of the checker, not a finding. So leaks are checked in two
# processes, the cycles driver and the pytest process (which loads the same instrumented library
# the children load and runs the in-process tests); the CLI subprocesses the tests start keep ASan
# and UBSan but not LSan (HYBRIDVK_CHILD_ASAN_OPTIONS, applied by tests/conftest.py). A step whose
# stderr shows that tracer error is run once more, saying so; a real report fails at once.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PY:-.venv/bin/python}
BUILD=build-asan
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHVK_SANITIZE=ON >/dev/null
cmake --build "$BUILD" -j"$(nproc)" >/dev/null

icd=$(ls /usr/share/vulkan/icd.d/lvp_icd*.json | head -1)
export VK_DRIVER_FILES=$icd
# A fresh shader cache for this run, shared by every process of it (tests/conftest.py says why).
cache=$(mktemp -d)
export MESA_SHADER_CACHE_DIR=$cache
# malloc_context_size=3: an allocation's stack is its allocating frame and that frame's caller
# only, so a suppression can never match through the Python frames above a call into our library.
asan_common=malloc_context_size=3:strict_string_checks=1:detect_stack_use_after_return=1
export ASAN_OPTIONS=detect_leaks=1:$asan_common
export HYBRIDVK_CHILD_ASAN_OPTIONS=detect_leaks=0:$asan_common
export LSAN_OPTIONS=suppressions=$PWD/tests/native/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
keep_loaded=$PWD/$BUILD/libhvk_keep_loaded.so
asan=$(g++ -print-file-name=libasan.so)  # first in the library list, as ASan requires

log=$(mktemp)
trap 'rm -rf "$log" "$cache"' EXIT
tracer_failed() {
  grep -q "LeakSanitizer has encountered a fatal error" "$log" && ! grep -q "ERROR: LeakSanitizer: detected memory leaks" "$log"
}

run_cycles() {
  HYBRIDVK_VALIDATION_LOG=1 LD_PRELOAD="$asan $keep_loaded" "$BUILD/hvk_cycles" 100 2>"$log" && [ ! -s "$log" ]
}
if ! run_cycles; then
  if tracer_failed; then
    echo "sanitize: LeakSanitizer's tracer failed in the cycles driver (no leak report); running it once more" >&2
    run_cycles || { echo "sanitize: the cycles driver failed again:" >&2; cat "$log" >&2; exit 1; }
  else
    echo "sanitize: the cycles driver failed or wrote to stderr (a validation message or a sanitizer report):" >&2
    cat "$log" >&2
    exit 1
  fi
fi

[ $# -eq 0 ] && exit 0
# Python does not link libstdc++: preloaded with libasan, so ASan can intercept C++ throws.
stdcxx=$(g++ -print-file-name=libstdc++.so)
# PYTHONPATH: the CLI subprocesses import this source tree too, whatever the venv has installed.
# stderr goes to the terminal and to $log, for the tracer check.
run_tests() {
  PYTHONPATH=$PWD PYTEST_DISABLE_PLUGIN_AUTOLOAD=1 HYBRIDVK_LIB=$PWD/$BUILD/libhybridvk.so \
    LD_PRELOAD="$asan $stdcxx $keep_loaded" "$PY" -m pytest -q -p no:cacheprovider "$@" 2> >(tee "$log" >&2)
}
status=0
run_tests "$@" || status=$?
wait  # for tee to finish writing $log
if [ "$status" -ne 0 ] && tracer_failed; then
  echo "sanitize: LeakSanitizer's tracer failed in the pytest process (no leak report); running the tests once more" >&2
  status=0
  run_tests "$@" || status=$?
  wait
fi
exit "$status"
