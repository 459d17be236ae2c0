#!/usr/bin/env bash
# The floor under "a newcomer's build in half the CPU" (docs/measured.md): zenoh and tokio
# with the workspace's features, versions, release profile and vendored zenoh-link-tls,
# opening one session (deploy/measure/floor), built cold in an empty target directory.
# Prints CPU seconds (user + system) and wall time. Run it beside build.sh, one after the
# other, on an otherwise idle machine.
#   deploy/measure/floor.sh WORK        (from anywhere; WORK is emptied)
set -euo pipefail
work=${1:?usage: floor.sh WORK}
crate=$(cd "$(dirname "$0")/floor" && pwd)
rm -rf "$work"
mkdir -p "$work"
cd "$crate"
CARGO_TARGET_DIR="$work/target" /usr/bin/time -f "%U %S %e" -o "$work/floor.time" \
    cargo build --release --locked >"$work/floor.log" 2>&1
read -r u s e <"$work/floor.time"
printf 'floor  cpu %7.1f s (user %.1f + sys %.1f)  wall %6.1f s\n' "$(echo "$u + $s" | bc)" "$u" "$s" "$e"
