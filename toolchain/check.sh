#!/usr/bin/env bash
# The checks CI runs besides the test command (toolchain/run-tests.sh):
#   asan     ASan + UBSan build of the tests, run
#   tsan     TSan build of the tests (the concurrent rt/ code), run
#   format   clang-format check of every C++ file in git
#   aarch64  cross build for ARM64 and the tests under qemu-user
#   all      all of the above, in this order
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

preset() {
  echo "== $1: configure, build, test"
  cmake --preset "$1" >/dev/null
  cmake --build --preset "$1"
  # vcan0 and the VM: run-tests.sh runs them; realtime: a program on the real clock
  # whose hard limit a sanitizer build misses (the release build runs it)
  local exclude="socketcan|vm"
  if [ "$1" != aarch64 ]; then exclude="socketcan|vm|realtime"; fi
  ctest --preset "$1" -LE "$exclude"
}

format() {
  echo "== format: clang-format-14 --dry-run --Werror"
  mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc')
  clang-format-14 --dry-run --Werror "${files[@]}"
  echo "format: ${#files[@]} files clean"
}

case "${1:-all}" in
  asan | tsan | aarch64) preset "$1" ;;
  format) format ;;
  all)
    format
    preset asan
    preset tsan
    preset aarch64
    ;;
  *)
    echo "check.sh: unknown check '$1' (asan, tsan, format, aarch64, all)" >&2
    exit 2
    ;;
esac
