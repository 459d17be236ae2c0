#!/usr/bin/env bash
# The floor under "a newcomer's build in half the CPU" (docs/measured.md): zenoh and tokio
# with the workspace's features, versions, release profile and vendored zenoh-link-tls,
# opening one session (deploy/measure/floor), built cold in an empty target directory.
# Prints CPU seconds (user + system) and wall time. Run it beside build.sh, one after the
# other, on an otherwise idle machine.
#   deploy/measure/floor.sh WORK                 (from anywhere; WORK is emptied)
#   deploy/measure/floor.sh WORK 'LINE' ...      the same with each LINE added to the crate's
#                                                [profile.release], e.g. 'opt-level = 1' or
#                                                'codegen-units = 4' (built from a copy in WORK)
set -euo pipefail
work=${1:?usage: floor.sh WORK [PROFILE_LINE ...]}
shift
crate=$(cd "$(dirname "$0")/floor" && pwd)
rm -rf "$work"
mkdir -p "$work"
if [ $# -gt 0 ]; then
    # A copy at the same depth, so the crate's path to vendor/ still holds.
    repo=$(cd "$crate/../../.." && pwd)
    mkdir -p "$work/copy/deploy/measure"
    ln -s "$repo/vendor" "$work/copy/vendor"
    cp -r "$crate" "$work/copy/deploy/measure/floor"
    rm -rf "$work/copy/deploy/measure/floor/target"
    crate="$work/copy/deploy/measure/floor"
    python3 - "$crate/Cargo.toml" "$@" <<'PY'
import sys
path, lines = sys.argv[1], sys.argv[2:]
text = open(path).read()
head = "[profile.release]\n"
assert text.count(head) == 1, "the floor crate has one [profile.release]"
open(path, "w").write(text.replace(head, head + "".join(l + "\n" for l in lines)))
PY
    echo "[profile.release] with: $*"
fi
cd "$crate"
CARGO_TARGET_DIR="$work/target" /usr/bin/time -f "%U %S %e" -o "$work/floor.time" \
    cargo build --release --locked >"$work/floor.log" 2>&1
read -r u s e <"$work/floor.time"
printf 'floor  cpu %7.1f s (user %.1f + sys %.1f)  wall %6.1f s\n' "$(echo "$u + $s" | bc)" "$u" "$s" "$e"
