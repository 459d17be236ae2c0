#!/usr/bin/env bash
# N lockstep runs (2 s of paper-free) in a row through `teleop router` with mutual TLS and
# the kit's ACL, each compared byte for byte with `teleop sim`; prints the resends.
#   deploy/measure/lockstep-tls.sh OUT [N]        (from the repository root)
set -euo pipefail
OUT=$1; N=${2:-50}; BIN=target/release
$BIN/teleop sim --scenario deploy/scenarios/paper-free.toml --set duration_s=2 --out "$OUT/sim" -q > /dev/null
REF=$(cat "$OUT/sim/master.csv" "$OUT/sim/slave.csv" | sha256sum | cut -c1-16)
ok=0; same=0; resent=0
for i in $(seq 1 "$N"); do
  timeout 120 deploy/measure/load.sh "$OUT/run" tls 2 sim > /dev/null
  read -r c r < <(python3 -c "
import json; s = json.load(open('$OUT/run/run/summary.json'))
print(int(s['complete']), sum(s[k]['link']['resent'] for k in ['master', 'slave', 'emulator']))")
  H=$(cat "$OUT/run/run/master.csv" "$OUT/run/run/slave.csv" | sha256sum | cut -c1-16)
  ok=$((ok + c)); resent=$((resent + r)); [ "$H" = "$REF" ] && same=$((same + 1))
  echo "run $i: complete $c, resends $r, same as teleop sim $([ "$H" = "$REF" ] && echo yes || echo no)"
done
echo "$N runs: complete $ok, byte-identical to teleop sim $same, resends $resent"
