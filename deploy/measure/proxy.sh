#!/usr/bin/env bash
# `teleop proxy` at zero impairment against no proxy, with stock Python clients (the test
# clients of tests/clients): the latency it adds (1 kHz, 5,000 messages of 16 bytes) and
# its throughput (a publisher putting 50,000 messages as fast as it can).
#
# Usage: deploy/measure/proxy.sh [WORK]   (after cargo build --release and one run of the
# tests, which installs target/py-clients). Prints one line per case: messages received,
# the publisher's send time, and the subscriber's delays (receive − send time, ms).
set -euo pipefail
root=$(git -C "$(dirname "$0")/../.." rev-parse --show-toplevel)
work=${1:-$(mktemp -d)}
mkdir -p "$work"
py=$root/target/py-clients/bin/python
teleop=$root/target/release/teleop
clients=$root/tests/clients
port() { $py -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
stats() { $py - "$1" <<'PY'
import sys
d = sorted(float(l.split()[1]) for l in open(sys.argv[1]))
q = lambda p: d[min(len(d), max(1, -(-int(p * len(d) * 1000) // 1000))) - 1]
print(f"received {len(d)}, delay p50 {q(0.5):.3f} / p99 {q(0.99):.3f} / max {d[-1]:.3f} ms")
PY
}
run() { # name n rate via(direct|proxy)
  local name=$1 n=$2 rate=$3 via=$4 pa pb
  pa=$(port); pb=$(port)
  if [ "$via" = proxy ]; then
    cat > "$work/proxy.toml" <<TOML
[a]
listen = ["tcp/127.0.0.1:$pa"]
[b]
listen = ["tcp/127.0.0.1:$pb"]
[[route]]
key = "demo/**"
direction = "a_to_b"
TOML
    $teleop proxy --config "$work/proxy.toml" --out "$work/$name.json" --duration-s 600 > "$work/proxy.out" 2>&1 &
    local proxy=$!
    until grep -q "proxy: ready" "$work/proxy.out"; do sleep 0.05; done
    $py "$clients/proxy-sub.py" "tcp/127.0.0.1:$pb" "demo/**" "$work/$name.txt" 1.5 120 &
    local sub=$!
    $py "$clients/proxy-pub.py" "tcp/127.0.0.1:$pa" demo/x "$n" "$rate" | sed "s/^/$name: /"
    wait $sub
    kill -TERM $proxy; wait $proxy || true
  else
    $py "$clients/proxy-sub.py" "tcp/127.0.0.1:$pb" "demo/**" "$work/$name.txt" 1.5 120 listen &
    local sub=$!
    sleep 0.5
    $py "$clients/proxy-pub.py" "tcp/127.0.0.1:$pb" demo/x "$n" "$rate" | sed "s/^/$name: /"
    wait $sub
  fi
  echo "$name: $(stats "$work/$name.txt")"
}
run direct-1khz 5000 1000 direct
run proxy-1khz 5000 1000 proxy
run direct-flood 50000 1e9 direct
run proxy-flood 50000 1e9 proxy
