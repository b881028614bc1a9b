#!/usr/bin/env bash
# hc-couple on a real CAN interface: the coupling loop (device file
# apps/devices/vcan-exo4.yaml) drives hc-exo-sim, a separate process of simulated
# CiA 402 drives, over SocketCAN on vcan0; then the same with a fault injected in
# the simulator (an EMCY, a silent drive), which must end in the loop's safe
# state with the cause named. Needs vcan0 (toolchain/vcan-vm.sh provides one);
# fails, never skips, without it.
#
# The rate: 1 kHz natively and in a KVM guest. Under qemu's TCG (the VM's
# emulated CPU, the only accelerator where /dev/kvm is missing or broken) the
# loop's cycle takes about 100 times its native time (p50 1.6 ms, world step
# 1.1 ms, single cycles up to 34 ms: at 1 kHz every cycle overran and the
# deadline monitor stopped the loop at its first cycle, as it must). There the
# loop runs at HC_COUPLE_VM_RATE_HZ (default 200 Hz) with the deadline monitor's
# hard limit at 40 periods, 50 overruns in a row and a feedback age limit of
# 20 periods (a copy of the device file): this test is about the CAN path and
# the faults, not timing, which the benchmarks measure on the host.
# toolchain/vcan-vm.sh says which accelerator booted the guest on its kernel
# command line (hc_accel=tcg|kvm).
#
#   bash tests/coupling/couple_socketcan.sh BIN_DIR SOURCE_DIR [IFACE]
set -euo pipefail

bin=${1:?the directory of hc-couple and hc-exo-sim}
src=${2:?the source directory}
dev=${3:-vcan0}
fail() {
  echo "couple_socketcan: FAIL: $*" >&2
  exit 1
}
ip link show dev "$dev" >/dev/null 2>&1 ||
  fail "no CAN interface $dev: run this under toolchain/vcan-vm.sh"

tmp=$(mktemp -d)
sim_pid=
candump_pid=
cleanup() {
  if [ -n "$candump_pid" ] && kill -0 "$candump_pid" 2>/dev/null; then
    kill "$candump_pid" 2>/dev/null || true # ours, by PID
  fi
  if [ -n "$sim_pid" ] && kill -0 "$sim_pid" 2>/dev/null; then
    kill "$sim_pid" 2>/dev/null || true # ours, by PID
    wait "$sim_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT

device=$src/apps/devices/vcan-exo4.yaml
rate=1000
monitor=()
if grep -q 'hc_accel=tcg' /proc/cmdline 2>/dev/null; then
  rate=${HC_COUPLE_VM_RATE_HZ:-200}
  monitor=(--hard-limit-periods 40 --max-overruns 50)
  sed -e 's/^rate_hz: .*/max_feedback_age_periods: 20/' "$device" >"$tmp/vcan-exo4-tcg.yaml"
  grep -q '^max_feedback_age_periods: 20$' "$tmp/vcan-exo4-tcg.yaml" || fail "the device file has no rate_hz line to replace"
  device=$tmp/vcan-exo4-tcg.yaml
  echo "couple_socketcan: the guest's CPU is emulated (TCG): the loop runs at $rate Hz, not 1 kHz, with ${monitor[*]} and a feedback age limit of 20 periods"
fi
# the operator moves every joint 0.2 rad at 0.3 Hz through the drives' impedance
sim_args=(--iface "$dev" --drives 4 --model exo4 --operator-amplitude-rad 0.2
  --operator-frequency-hz 0.3)

# run NAME SECONDS [hc-exo-sim options]: hc-exo-sim in the background, hc-couple
# in the foreground (with $couple_extra); the JSON in $tmp/NAME.json, the output
# in $tmp/NAME.out
couple_extra=()
run() {
  local name=$1 secs=$2 rc=0
  shift 2
  "$bin/hc-exo-sim" "${sim_args[@]}" "$@" >"$tmp/$name.sim" 2>&1 &
  sim_pid=$!
  sleep 0.5 # its socket bound
  "$bin/hc-couple" --device "$device" --rate-hz "$rate" "${monitor[@]}" --duration-s "$secs" \
    --quiet --json "$tmp/$name.json" "${couple_extra[@]}" >"$tmp/$name.out" 2>&1 || rc=$?
  kill "$sim_pid" 2>/dev/null || true
  wait "$sim_pid" 2>/dev/null || true
  sim_pid=
  echo "---- hc-couple ($name, exit $rc)"
  cat "$tmp/$name.out"
  [ -s "$tmp/$name.json" ] || fail "$name: hc-couple wrote no JSON (exit $rc)"
  return 0
}
# the value of a top-level key of hc-couple's JSON (written with an indent of 2)
field() { sed -nE "s/^  \"$2\": \"?([^\",]*)\"?,?\$/\1/p" "$1" | head -n 1; }
num() { field "$@" | sed -E 's/^([0-9.eE+-]+).*/\1/'; }
gt() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a > b) }'; }

# 1. 10 s at the rate: coupled, no safe state, every cycle ran, the hand followed;
# recorded, with hc-couple's candump log of the recording beside can-utils'
# candump listening on the same interface
candump -L "$dev" >"$tmp/bus.log" 2>"$tmp/candump.err" &
candump_pid=$!
couple_extra=(--record "$tmp/clean.hcrec" --candump "$tmp/clean.log")
run clean 10
couple_extra=()
sleep 0.2
kill "$candump_pid" 2>/dev/null || true # ours, by PID
wait "$candump_pid" 2>/dev/null || true
[ "$(field "$tmp/clean.json" loop_safe_state)" = false ] ||
  fail "clean: the loop went to its safe state: $(field "$tmp/clean.json" loop_safe_reason)"
cycles=$(field "$tmp/clean.json" cycles)
[ "$cycles" = $((rate * 10)) ] || fail "clean: $cycles cycles, not $((rate * 10))"
travel=$(num "$tmp/clean.json" operator_hand_travel_mm)
gt "$travel" 20 || fail "clean: the operator's hand did not move ($travel mm)"
# the observer's minimum (a number like -1.02e-19, 0.0 or -0.0123; awk reads them all)
obs=$(sed -nE 's/^ *"observer_min": ([-0-9.eE+]+),?$/\1/p' "$tmp/clean.json" | head -n 1)
[ -n "$obs" ] || fail "clean: no observer_min in the JSON"
gt "$obs" -0.05 || fail "clean: the passivity observer went below -0.05 J: $obs J"
# every SYNC hc-couple logged went on the bus (can-utils saw as many), and every
# distinct frame it logged is one can-utils saw
ours=$(grep -c " $dev 080#\$" "$tmp/clean.log" || true)
theirs=$(grep -c " $dev 080#\$" "$tmp/bus.log" || true)
[ "$ours" -gt 0 ] && [ "$ours" = "$theirs" ] ||
  fail "clean: hc-couple's candump log has $ours SYNCs on $dev, can-utils' candump saw $theirs"
frames() { cut -d' ' -f3 "$1" | sort -u; }
missing=$(comm -23 <(frames "$tmp/clean.log") <(frames "$tmp/bus.log") | head -n 5)
[ -z "$missing" ] || fail "clean: frames in hc-couple's candump log that can-utils never saw: $missing"
echo "couple_socketcan: candump logs agree: $ours SYNCs, $(wc -l <"$tmp/clean.log") frames logged by hc-couple, $(wc -l <"$tmp/bus.log") seen by candump"
echo "couple_socketcan: clean run: hand travelled $travel mm, overruns $(field "$tmp/clean.json" overruns), missed PDOs $(field "$tmp/clean.json" missed_pdos)"

# 2. an EMCY from drive 2 after 2 s: the safe state, the emergency named
run emcy 5 --emcy-at 2 --fault-drive 2
[ "$(field "$tmp/emcy.json" loop_safe_state)" = true ] || fail "emcy: no safe state"
field "$tmp/emcy.json" loop_safe_reason | grep -q "emergency" ||
  fail "emcy: the reason does not name the emergency: $(field "$tmp/emcy.json" loop_safe_reason)"

# 3. drive 1 goes silent after 2 s: stale feedback (or the heartbeat), named
run silent 5 --silent-at 2 --fault-drive 1
[ "$(field "$tmp/silent.json" loop_safe_state)" = true ] || fail "silent: no safe state"
field "$tmp/silent.json" loop_safe_reason | grep -qE "stale|silent|heartbeat" ||
  fail "silent: the reason does not name the silent drive: $(field "$tmp/silent.json" loop_safe_reason)"

echo "couple_socketcan: ok (clean 10 s at $rate Hz, EMCY and a silent drive ended in the safe state)"
