#!/usr/bin/env bash
# `make sanitize`: builds the native library with AddressSanitizer, LeakSanitizer and UBSan (which
# halts on the first error) into build-asan/, then runs on lavapipe
#   (a) tests/native/cycles.cpp: 100 create -> set_scene -> configure -> render -> read back ->
#       destroy cycles through the C ABI, with the error paths between them;
#   (b) the Python tests given as arguments, with libasan preloaded into Python and HYBRIDVK_LIB
#       pointing at the instrumented library (their CLI subprocesses inherit both).
# Any sanitizer report or validation message fails the run. tests/native/lsan.supp holds the
# suppressions, each justified there; none matches our library.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PY:-.venv/bin/python}
BUILD=build-asan
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHVK_SANITIZE=ON >/dev/null
cmake --build "$BUILD" -j"$(nproc)" >/dev/null

icd=$(ls /usr/share/vulkan/icd.d/lvp_icd*.json | head -1)
export VK_DRIVER_FILES=$icd MESA_SHADER_CACHE_DISABLE=true
# malloc_context_size=3: an allocation's stack is its allocating frame and that frame's caller
# only, so a suppression can never match through the Python frames above a call into our library.
export ASAN_OPTIONS=detect_leaks=1:malloc_context_size=3:strict_string_checks=1:detect_stack_use_after_return=1
export LSAN_OPTIONS=suppressions=$PWD/tests/native/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
keep_loaded=$PWD/$BUILD/libhvk_keep_loaded.so
asan=$(g++ -print-file-name=libasan.so)  # first in the library list, as ASan requires

log=$(mktemp)
trap 'rm -f "$log"' EXIT
HYBRIDVK_VALIDATION_LOG=1 LD_PRELOAD="$asan $keep_loaded" "$BUILD/hvk_cycles" 100 2>"$log" || { cat "$log" >&2; exit 1; }
if [ -s "$log" ]; then
  echo "sanitize: the cycles driver wrote to stderr (a validation message or a sanitizer report):" >&2
  cat "$log" >&2
  exit 1
fi

[ $# -eq 0 ] && exit 0
# Python does not link libstdc++: preloaded with libasan, so ASan can intercept C++ throws.
stdcxx=$(g++ -print-file-name=libstdc++.so)
# PYTHONPATH: the CLI subprocesses import this source tree too, whatever the venv has installed.
PYTHONPATH=$PWD PYTEST_DISABLE_PLUGIN_AUTOLOAD=1 HYBRIDVK_LIB=$PWD/$BUILD/libhybridvk.so \
  LD_PRELOAD="$asan $stdcxx $keep_loaded" "$PY" -m pytest -q -p no:cacheprovider "$@"
