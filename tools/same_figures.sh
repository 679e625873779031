#!/usr/bin/env bash
# same_figures.sh - the same figures from two builds, byte for byte: the demo's roll changes
# (CSV and JSON summary), every preset and scenario, the paper reproductions' data, the
# robustness suite and a short soak. For a change that must not change behaviour (a
# restructuring, a renaming): build the revision before it and the one after, then
#   tools/same_figures.sh BUILD_BEFORE BUILD_AFTER [WORKDIR]
# or, to build the revision before from this checkout (a git worktree, removed after):
#   tools/same_figures.sh --rev REV BUILD_AFTER [WORKDIR]
# Exits 0 if every file is identical, 1 naming each one that differs.
set -uo pipefail
if [ "${1:-}" = --rev ]; then
    rev=$2
    shift 2
    src=$(cd "$(dirname "$0")/.." && pwd)
    tree=$(mktemp -d)
    git -C "$src" worktree add -q --detach "$tree/src" "$rev" || exit 2
    trap 'git -C "$src" worktree remove --force "$tree/src"; rm -rf "$tree"' EXIT
    cmake -S "$tree/src" -B "$tree/build" -DACCUM_TESTS=OFF >/dev/null &&
        make -C "$tree/build" -j"$(nproc)" accumctl bench_roll_change accum_soak >/dev/null ||
        exit 2
    # A revision before the lab had its own program has every command in accumctl.
    set -- "$tree/build" "$@"
fi
[ $# -ge 2 ] || {
    echo "usage: same_figures.sh BUILD_BEFORE|--rev REV BUILD_AFTER [WORKDIR]" >&2
    exit 2
}
work=${3:-$(mktemp -d)}
mkdir -p "$work"

runs() { # BUILD OUT
    local b=$1 o=$2 a=$1/firmware/accumctl
    mkdir -p "$o"
    "$a" sim --scenario roll-change --set strategy=full --csv "$o/roll-change.csv" \
        --summary-json "$o/roll-change.json" >/dev/null
    "$a" sim --scenario roll-change --set strategy=paper --csv "$o/roll-change-paper.csv" \
        --summary-json "$o/roll-change-paper.json" >/dev/null
    "$a" sim --scenario roll-change --set strategy=pid --csv "$o/roll-change-pid.csv" >/dev/null
    for p in alcoa-hard-breakaway alcoa-spans coil-line-16; do
        "$a" sim --preset "$p" --set profile.count=3 --csv "$o/preset-$p.csv" \
            --summary-json "$o/preset-$p.json" >/dev/null
    done
    "$a" sim --scenario hold --csv "$o/hold.csv" >/dev/null
    "$a" sim --scenario step --csv "$o/step.csv" >/dev/null
    "$a" sim --set valve.control_mode=pq --set profile.count=3 --csv "$o/pq.csv" >/dev/null
    "$a" sim --set sim.fault=load_cell_stale --csv "$o/fault.csv" --events "$o/fault.events" \
        >/dev/null
    "$a" paper --out "$o/paper" >/dev/null
    rm -f "$o"/paper/*.png "$o"/paper/*.gp
    "$b/tools/bench_roll_change" --suite robust "$o/robust" | grep -v "wall" |
        sed "s|$o/||g" >"$o/robust.txt"
    rm -f "$o"/robust/*.png "$o"/robust/*.gp
    "$b/tools/accum_soak" --hours 0.14 --csv "$o/soak.csv" >/dev/null
    # What the wall clock and the machine give is compared without: the event log's time
    # stamps, the recorder's file name, the summaries' wall time, the soak's RSS and wall time.
    sed -i -e 's/^[0-9T:.+-]*Z //' -e "s|$o/fault-[0-9TZ]*-|fault-|" "$o/fault.events"
    for f in "$o"/fault-*.csv; do mv "$f" "$o/recorder-fault.csv"; done
    sed -i '/"wall_seconds"/d' "$o"/*.json
    cut -d, -f1-28 "$o/soak.csv" >"$o/soak-figures.csv" && rm "$o/soak.csv"
}

runs "$1" "$work/before" || exit 2
runs "$2" "$work/after" || exit 2
n=0 bad=0
while IFS= read -r f; do
    n=$((n + 1))
    if ! cmp -s "$work/before/$f" "$work/after/$f"; then
        echo "differs: $f"
        bad=$((bad + 1))
    fi
done < <(cd "$work/before" && find . -type f | sort)
extra=$(cd "$work/after" && find . -type f | sort | while read -r f; do
    [ -e "$work/before/$f" ] || echo "$f"
done)
[ -z "$extra" ] || { echo "only after: $extra"; bad=$((bad + 1)); }
echo "same_figures: $n files compared, $bad different ($work)"
[ "$bad" -eq 0 ]
