#!/usr/bin/env bash
# The main job, on this machine: installs what it needs, builds, and runs the
# timing benchmark of the real-time executor against cyclictest (10 s each, 1 kHz,
# SCHED_FIFO 80 where allowed), printing a summary and writing
# out/jitter.json and out/jitter.png. Extra arguments go to hc-bench, e.g.
#
#   bash toolchain/run-main.sh --duration-s 60 --cpu 1
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash toolchain/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release
mkdir -p out
build/bin/hc-bench jitter --period-us 1000 --duration-s 10 --prio 80 --vs-cyclictest \
  --json out/jitter.json --plot out/jitter.png "$@"
echo "wrote out/jitter.json and out/jitter.png"
