#!/usr/bin/env bash
# Checks toolchain/haptic-coupling.service, the unit as shipped, with its programs
# (/usr/local/bin/hc-*) replaced by the built ones in BIN_DIR:
#  1. every Exec*= command line of the unit, run with --help appended: the program
#     must accept each option and value before it (exit 0), so the unit never
#     names a flag the programs do not have;
#  2. `systemd-analyze verify` on it: any message (an unknown key, a bad value, a
#     program that is not there) fails the check.
# Exit 0: both passed; 1: a check failed; 2: bad command line; 77: 1 passed, 2
# skipped: no systemd-analyze on this machine (Debian: the systemd package).
#
#   bash toolchain/verify-unit.sh BIN_DIR WORK_DIR [SYSTEMD_ANALYZE]
set -euo pipefail
if [ $# -lt 2 ]; then
  sed -n '2,12p' "$0" >&2
  exit 2
fi
bin_dir=$1
work_dir=$2
analyze=${3:-systemd-analyze}
unit="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/haptic-coupling.service"

for p in hc-bench hc-couple; do
  if [ ! -x "$bin_dir/$p" ]; then
    echo "verify-unit: $bin_dir/$p is missing: build the programs first" >&2
    exit 1
  fi
done
bin_dir=$(cd "$bin_dir" && pwd) # systemd wants absolute paths
mkdir -p "$work_dir"
copy="$(cd "$work_dir" && pwd)/haptic-coupling.service"
# '|' as the delimiter: a build path has no '|'
sed -e "s|/usr/local/bin/|$bin_dir/|g" "$unit" >"$copy"

# 1. the programs' command lines (no quoting in the unit: split at blanks)
n=0
while IFS= read -r line; do
  cmdline=${line#*=}
  cmdline=${cmdline#[-+@!:]} # systemd's prefixes, should the unit use one
  read -ra argv <<<"$cmdline"
  n=$((n + 1))
  if ! out=$("${argv[@]}" --help 2>&1); then
    echo "verify-unit: $unit: the programs refuse this command line:" >&2
    echo "  ${line//$bin_dir\//\/usr\/local\/bin\/}" >&2
    echo "$out" | head -5 >&2
    exit 1
  fi
done < <(grep -E '^Exec[A-Za-z]*=' "$copy")
if [ "$n" -eq 0 ]; then
  echo "verify-unit: $unit has no Exec*= line" >&2
  exit 1
fi
echo "verify-unit: $n command lines accepted by the programs (--help appended)"

# 2. systemd's own check; it exits 0 on most errors (it only logs them), so the
# check is: no message at all. Messages name the copy: name the unit instead
# (the lines are the same).
if ! command -v "$analyze" >/dev/null 2>&1; then
  echo "verify-unit: SKIPPED: no $analyze on this machine (Debian: apt-get install systemd)"
  exit 77
fi
if ! log=$("$analyze" verify "$copy" 2>&1) || [ -n "$log" ]; then
  echo "verify-unit: systemd-analyze verify $unit (programs from $bin_dir):" >&2
  echo "${log//$copy/$unit}" >&2
  exit 1
fi
echo "verify-unit: systemd-analyze verify: no messages"
echo "verify-unit: $unit verified"
