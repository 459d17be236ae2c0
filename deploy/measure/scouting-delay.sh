#!/usr/bin/env bash
# How often a session's `open` waits out Zenoh's whole scouting delay (500 ms): N lockstep
# runs of 10 ticks (`teleop up --clock sim --set duration_s=0.01`, loopback,
# authenticated), counting the runs whose process logs hold Zenoh's warning "Scouting delay
# elapsed before start conditions are met." (vendor/README.md, `zenoh/`).
#   deploy/measure/scouting-delay.sh N [DIR]      (from the repository root)
# DIR holds the four binaries (default target/release). RUST_LOG (default warn) goes to the
# processes; finer Zenoh levels change the timing, and with it the rate.
set -uo pipefail
N=$1; DIR=${2:-target/release}; OUT=$(mktemp -d)
waited=0; failed=0
for i in $(seq 1 "$N"); do
  RUST_LOG=${RUST_LOG:-warn} "$DIR/teleop" up --clock sim --quiet --set duration_s=0.01 \
    --out "$OUT/run" > /dev/null 2>&1 || failed=$((failed + 1))
  grep -q "Scouting delay elapsed" "$OUT"/run/logs/*.log 2> /dev/null && waited=$((waited + 1))
done
rm -rf "$OUT"
echo "$DIR: $waited of $N runs waited out the scouting delay; $failed failed"
