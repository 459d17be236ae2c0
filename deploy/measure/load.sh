#!/usr/bin/env bash
# The hop account under CPU load: two busy loops, then a realtime run of DURATION s,
# either `teleop up` on loopback (MODE=loopback) or the three processes through `teleop
# router` with mutual TLS and the kit's ACL (MODE=tls; `teleop certs --router`, then
# `teleop collect`). Prints the console summary's hop, loop and caveat lines and the
# resident memory of every process 8 s in and 8 s before the end.
#   deploy/measure/load.sh OUT loopback|tls DURATION [sim]   (from the repository root)
# With a fourth argument `sim` (tls only): one lockstep run, no load, no memory figures.
set -euo pipefail
OUT=$1; MODE=$2; DUR=$3; CLOCK=${4:-realtime}
BIN=target/release; SCN=deploy/scenarios/paper-free.toml
rm -rf "$OUT"; mkdir -p "$OUT"
LOADS=()
if [ "$CLOCK" = realtime ]; then yes > /dev/null & LOADS+=($!); yes > /dev/null & LOADS+=($!); fi
rss() { for p in "$@"; do echo -n "$(ps -o rss= -p "$p" 2>/dev/null | tr -d ' ') "; done; }
if [ "$MODE" = loopback ]; then
  $BIN/teleop up --set duration_s="$DUR" --out "$OUT/up" > "$OUT/console.log" 2>&1 &
  UP=$!
  sleep 8
  PIDS=$(for n in teleop-channel-emulator teleop-master teleop-slave; do pgrep -f "$n.*$OUT/up" | head -1; done)
  echo "RSS KiB (emulator master slave) at 8 s: $(rss $PIDS)"
  sleep $((DUR - 16)); echo "RSS KiB 8 s before the end: $(rss $PIDS)"
  wait $UP
else
  PORT=$(python3 -c "import socket;s=socket.socket();s.bind(('127.0.0.1',0));print(s.getsockname()[1])")
  RUN=tls$RANDOM
  $BIN/teleop certs --out "$OUT/certs" --router --run-id $RUN --endpoint tls/127.0.0.1:$PORT > /dev/null
  $BIN/teleop router -c "$OUT/certs/router.json5" --listen tls/127.0.0.1:$PORT > "$OUT/router.log" 2>&1 &
  R=$!
  for _ in $(seq 1 200); do grep -q "teleop router" "$OUT/router.log" && break; sleep 0.05; done
  PIDS=""
  for who in emulator master slave; do
    prog=teleop-$who; [ $who = emulator ] && prog=teleop-channel-emulator
    $BIN/$prog --scenario $SCN --set duration_s="$DUR" --clock "$CLOCK" --run-id $RUN --out "$OUT/$who" \
      --zenoh-config "$OUT/certs/$who.json5" --start-timeout-s 30 > "$OUT/$who.log" 2>&1 &
    PIDS="$PIDS $!"
  done
  if [ "$CLOCK" = realtime ]; then
    sleep 8; echo "RSS KiB (emulator master slave router) at 8 s: $(rss $PIDS $R)"
    sleep $((DUR - 16)); echo "RSS KiB 8 s before the end: $(rss $PIDS $R)"
  fi
  for p in $PIDS; do wait "$p"; done
  kill $R; wait $R 2>/dev/null || true
  $BIN/teleop collect --scenario $SCN --set duration_s="$DUR" --out "$OUT/run" "$OUT/emulator" "$OUT/master" "$OUT/slave" > "$OUT/console.log" 2>&1
fi
[ ${#LOADS[@]} -gt 0 ] && kill "${LOADS[@]}"
grep -E "^(hop|loop|CAVEAT|delay|INCOMPLETE)" "$OUT/console.log" || true
