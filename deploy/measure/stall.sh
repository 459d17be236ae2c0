#!/usr/bin/env bash
# A host stall, measured as a user would see it: a realtime `teleop up --set duration_s=6`
# (loopback, authenticated), WHO (master, slave or emulator) stopped for MS ms at t ≈ 1 s
# (SIGSTOP, SIGCONT), two observers running the README's Python snippet with
# OUT/zenoh/observer.json5. Prints the hop account, lateness, deliveries and what each
# observer counted.
#   deploy/measure/stall.sh OUT [WHO] [MS]        (from the repository root)
# Needs target/release (cargo build --release --workspace) and target/py-clients (the
# tests' Python clients: eclipse-zenoh 1.10.2).
set -euo pipefail
OUT=$1; WHO=${2:-master}; MS=${3:-200}
BIN=target/release; PY=target/py-clients/bin/python
rm -rf "$OUT"; mkdir -p "$OUT"
python3 - "$OUT/observe.py" <<'PYX'
import re, sys
s = open("docs/security.md").read()
m = re.search(r"<!-- observer-snippet:start -->\n```python\n(.*?)```", s, re.S)
open(sys.argv[1], "w").write(m.group(1))
PYX
$BIN/teleop up --set duration_s=6 --out "$OUT/up" > "$OUT/up.log" 2>&1 &
UP=$!
for _ in $(seq 1 400); do [ -f "$OUT/up/zenoh/observer.json5" ] && break; sleep 0.02; done
RUN=""
for _ in $(seq 1 100); do RUN=$(grep -o "as run [^ ]*" "$OUT/up.log" | head -1 | cut -d" " -f3 || true); [ -n "$RUN" ] && break; sleep 0.02; done
$PY "$OUT/observe.py" "$OUT/up/zenoh/observer.json5" "$RUN" 9 > "$OUT/obs1.txt" 2>&1 &
O1=$!
$PY "$OUT/observe.py" "$OUT/up/zenoh/observer.json5" "$RUN" 9 > "$OUT/obs2.txt" 2>&1 &
O2=$!
for _ in $(seq 1 600); do grep -qE "master t=(1|2|3)\." "$OUT/up.log" 2>/dev/null && break; sleep 0.05; done
case $WHO in emulator) P=$(pgrep -f "teleop-channel-emulator.*$OUT/up" | head -1) ;; *) P=$(pgrep -f "teleop-$WHO.*$OUT/up" | head -1) ;; esac
S=$(python3 -c "print($MS/1000)")
kill -STOP "$P"; sleep "$S"; kill -CONT "$P"
wait $UP; wait $O1; wait $O2
python3 - "$OUT" <<'PYX'
import json, sys
d = sys.argv[1]; s = json.load(open(d + "/up/summary.json"))
c = s["channel_to_slave"]
print("complete", s["complete"], "| hop from master", s["hop_from_master"])
print("to slave: late", c["late"], "delivered", c["delivered"], "delay min/max", c["delay_ms"]["min"], c["delay_ms"]["max"], "ms")
print("slave's inlet got", s["slave_rx"]["accepted"] + s["slave_rx"]["superseded"], "of", s["emulator"]["release_to_slave"]["released"], "released")
for f in ["obs1.txt", "obs2.txt"]:
    print(f, open(d + "/" + f).read().strip().replace("\n", " | "))
for c in s.get("caveats", []):
    print("CAVEAT:", c)
PYX
