#!/usr/bin/env bash
# hc-dds against hc-couple, two processes on loopback-only DDS (a tag and a domain
# of this run): echo receives the loop's telemetry and JointStates; PoseStamped
# targets published by hc-dds reach hc-couple's gate (outside the workspace:
# refused, counted in hc-couple's JSON, no fault); errors are clear.
# usage: hc_dds_cli.sh HC_COUPLE HC_DDS SCENE_DIR
set -u
couple=$1 tool=$2 scenes=$3
work=$(mktemp -d)
trap 'kill "$pid" 2>/dev/null; rm -rf "$work"' EXIT
domain=$(( 1 + $$ % 200 ))
export CYCLONEDDS_URI="<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>50</MaxAutoParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers><Tag>hc_dds_cli_$$</Tag></Discovery></Domain></CycloneDDS>"
unset ROS_DOMAIN_ID
fail() { echo "FAIL: $*"; exit 1; }

# the shipped scene with a targets: section for the hand (a small workspace box)
{ cat "$scenes/couple.yaml"
  printf 'targets:\n  points:\n    - name: r_hand\n      workspace: {min: [-1, -1, -1], max: [1, 1, 1.5]}\n'
} > "$work/scene.yaml"

# --targets dds without the section: refused, with a message
"$couple" --virtual-time --duration-s 0.1 --targets dds --quiet > "$work/nosec.txt" 2>&1 && fail "--targets dds without targets: accepted"
grep -q "needs the scene's targets: section" "$work/nosec.txt" || fail "no message: $(cat "$work/nosec.txt")"

"$couple" --duration-s 4 --targets dds --scene "$work/scene.yaml" --dds-domain "$domain" \
  --dds-namespace cli --quiet --json "$work/run.json" > "$work/couple.txt" 2>&1 &
pid=$!

"$tool" echo telemetry --domain "$domain" --namespace cli --count 1 --timeout-s 3 > "$work/tel.txt" \
  || fail "echo telemetry: $(cat "$work/tel.txt")"
grep -q "cycles [1-9]" "$work/tel.txt" || fail "telemetry: $(cat "$work/tel.txt")"
grep -q "safe state no" "$work/tel.txt" || fail "telemetry: $(cat "$work/tel.txt")"
"$tool" echo manikin/joint_states --domain "$domain" --namespace cli --count 1 --timeout-s 3 \
  > "$work/js.txt" || fail "echo joint states"
grep -q "r_elbow .*position" "$work/js.txt" || fail "joint states: $(cat "$work/js.txt")"
# 5 targets outside the workspace (z = 3 m > 1.5 m): refused by the gate
"$tool" pub-target r_hand 0.3 -0.2 3.0 --domain "$domain" --namespace cli --count 5 --rate 50 \
  || fail "pub-target"
# a point hc-couple does not subscribe to: a clear error, exit 1
"$tool" pub-target nowhere 0 0 0 --domain "$domain" --namespace cli --wait-s 0.3 > "$work/nw.txt" 2>&1
[ $? -eq 1 ] || fail "pub-target to an unknown point: not exit 1"
grep -q "no subscriber on rt/cli/targets/nowhere" "$work/nw.txt" || fail "message: $(cat "$work/nw.txt")"
# a bad command line: exit 2
"$tool" pub-target r_hand 0 0 > /dev/null 2>&1; [ $? -eq 2 ] || fail "bad command line: not exit 2"
"$tool" echo no/such/topic > /dev/null 2>&1; [ $? -eq 2 ] || fail "unknown topic: not exit 2"

wait "$pid"; rc=$?
[ $rc -eq 0 ] || fail "hc-couple exit $rc: $(tail -5 "$work/couple.txt")"
python3 - "$work/run.json" <<'PY' || fail "json: $(grep -A12 network_targets "$work/run.json")"
import json, sys
j = json.load(open(sys.argv[1]))
n = j["network_targets"]
assert n["refused_workspace"] == 5, n
assert n["accepted"] == 0, n
assert j["loop_safe_state"] is False, j["loop_safe_state"]
assert j["dds"]["targets_received"] == 5, j["dds"]
PY
echo "PASS"
