#!/usr/bin/env bash
# A newcomer's build, measured: a fresh clone of REV, its own empty target directory, then
# the README's two commands one after the other.
#
#   1. the main command's build: what `cargo run --release -p teleop --` compiles before
#      its first progress line (`teleop` itself, then the nested build of the three
#      process binaries it starts, with the same package selection; see
#      deploy/src/commands/up/programs.rs), each with `--timings`;
#   2. the test command's build right after it (`cargo test --workspace --release
#      --no-run`), listing every crate it compiles.
#
# Usage: deploy/measure/build.sh WORK [REV]   (REV defaults to HEAD)
# Prints the CPU seconds (user + system of every process) and the wall time of each step,
# the top 10 units by build time from cargo's timings, and the crates step 2 compiled.
# Uses the registry cache already on the machine; nothing is downloaded twice. Run it on an
# otherwise idle machine: the two cores are the measurement.
set -euo pipefail
work=${1:?usage: build.sh WORK [REV]}
rev=${2:-HEAD}
repo=$(git -C "$(dirname "$0")/../.." rev-parse --show-toplevel)
sha=$(git -C "$repo" rev-parse --short "$rev")
rm -rf "$work"
git clone -q "$repo" "$work/src"
git -C "$work/src" checkout -q "$sha"
cd "$work/src"
export CARGO_TARGET_DIR="$work/target"

step() { # name, command...
    local name=$1
    shift
    /usr/bin/time -f "%U %S %e" -o "$work/$name.time" "$@" >"$work/$name.log" 2>&1
    read -r u s e <"$work/$name.time"
    printf '%-6s cpu %7.1f s (user %.1f + sys %.1f)  wall %6.1f s\n' \
        "$name" "$(echo "$u + $s" | bc)" "$u" "$s" "$e"
}

echo "build of $sha, fresh clone, empty target directory ($(nproc) cores)"
step main1 cargo build --release -p teleop --timings
step main2 cargo build --release -p teleop -p teleop-master -p teleop-slave \
    -p teleop-channel-emulator --timings
step test cargo test --workspace --release --no-run
u=0
for n in main1 main2; do
    read -r a b _ <"$work/$n.time"
    u=$(echo "$u + $a + $b" | bc)
done
echo "main command's build: cpu $u s"
echo "crates the main command compiled: $(grep -c '^ *Compiling' "$work/main1.log" "$work/main2.log" | awk -F: '{s+=$2} END {print s}')"
echo "crates the test command compiled after it:"
grep '^ *Compiling' "$work/test.log" | awk '{print "  " $2 " " $3}'

# Top 10 units by duration, from the main command's timing reports (both steps).
python3 - "$CARGO_TARGET_DIR"/cargo-timings/cargo-timing-*.html <<'EOF'
import json, re, sys
units = {}
for path in sys.argv[1:]:
    text = open(path).read()
    m = re.search(r"const UNIT_DATA = (\[.*?\]);\n", text, re.S)
    if not m:
        continue
    for u in json.loads(m.group(1)):
        key = f"{u['name']} {u['version']}{' (' + u['target'].strip() + ')' if u['target'].strip() else ''}"
        units[key] = units.get(key, 0.0) + u["duration"]
total = sum(units.values())
print(f"top 10 units by build time (of {total:.0f} unit-seconds in all):")
for k, d in sorted(units.items(), key=lambda kv: -kv[1])[:10]:
    print(f"  {d:7.1f} s  {k}")
EOF
