#!/usr/bin/env bash
# The held message of lockstep runs through a TLS router, A against B (docs/distributed.md,
# "The held message"). Both arms are teleop at 5a2fa7e, the last commit without the lockstep
# resend, whose test `tls_through_a_router_equals_teleop_sim` runs 1 s of paper-free in
# lockstep (one round trip per tick) through an in-process router with mutual TLS and the
# shipped ACL, every session on the low-latency transport:
#   A: as it was, with zenoh-link-tls 1.10.2 from crates.io;
#   B: the same with the patched link of 89a1a1d (the TLS stream split instead of shared
#      through an UnsafeCell; nothing else changed, no flush after writes).
# Each attempt runs that test binary whole (its 7 tests in parallel) under two busy loops; a
# held message shows as a test failing after the 10 s stall timeout ("no sample for 10s at
# tick N", or "master left at tick N" when the master's own timeout fired first).
#   deploy/measure/held-message-ab.sh WORK N      (from the repository root)
# WORK gets the two worktrees (`git worktree remove --force WORK/A WORK/B` afterwards). They
# build into the repository's target/ (most dependencies are shared with today's build:
# about 10 min for both arms on 2 cores), which then holds the old binaries: the script
# builds today's again at the end.
set -euo pipefail
WORK=$(mkdir -p "$1" && cd "$1" && pwd); N=${2:-20}; REPO=$(pwd)
export CARGO_TARGET_DIR=$REPO/target
trap 'cargo build --release --bins -q' EXIT
for arm in A B; do
  W=$WORK/$arm
  [ -d "$W" ] || git -C "$REPO" worktree add -f "$W" 5a2fa7e > /dev/null
  if [ $arm = B ] && [ ! -d "$W/vendor/zenoh-link-tls" ]; then
    git -C "$REPO" archive 89a1a1d vendor/zenoh-link-tls | tar -x -C "$W"
    sed -i '3a exclude = ["vendor/zenoh-link-tls"]' "$W/Cargo.toml"
    printf '\n[patch.crates-io]\nzenoh-link-tls = { path = "vendor/zenoh-link-tls" }\n' >> "$W/Cargo.toml"
  fi
  # Both arms build into one target directory: copy each arm's binaries out before the next.
  (cd "$W" && cargo build --release --bins -q &&
    cargo test --release -p teleop-tests --test lockstep --no-run --message-format=json |
    grep -o '"executable":"[^"]*/lockstep-[0-9a-f]*"' | cut -d'"' -f4 | tail -1 > "$WORK/$arm.test")
  mkdir -p "$WORK/$arm-bin"
  cp "$CARGO_TARGET_DIR"/release/{teleop,teleop-master,teleop-slave,teleop-channel-emulator} "$WORK/$arm-bin/"
  cp "$(cat "$WORK/$arm.test")" "$WORK/$arm-bin/lockstep-test"
done
yes > /dev/null & Y1=$!; yes > /dev/null & Y2=$!
trap 'kill $Y1 $Y2; cargo build --release --bins -q' EXIT
for arm in A B; do
  stalled=0
  for i in $(seq 1 "$N"); do
    log=$WORK/$arm-$i.log
    if (cd "$WORK/$arm/tests" && TELEOP_BIN_DIR=$WORK/$arm-bin timeout 300 "$WORK/$arm-bin/lockstep-test" > "$log" 2>&1); then
      echo "$arm attempt $i: passed"
    else
      stalled=$((stalled + 1))
      echo "$arm attempt $i: FAILED $(grep -h -o 'stopping the run.*' "$log" | head -1 | sed 's/.*error[^=]*=//' | cut -c1-90)"
    fi
  done
  echo "$arm: $stalled of $N attempts stalled"
done
