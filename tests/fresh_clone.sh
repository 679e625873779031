#!/usr/bin/env bash
# A fresh copy of the source tree, and in it each ./run.sh command but `test` (which runs this
# test; CI runs `./run.sh test` from a fresh clone itself), called from another directory, with
# short arguments: each must exit 0 and leave its outputs, not empty, in the copy's out/, and
# nothing in the caller's directory. Then, each in an empty directory, `accumctl paper`,
# `accumctl sim --plot x.png --csv x.csv` and `accumctl paper --out a/b/c`: each makes the
# folder it writes into. run.sh installs what is missing (as root, or with sudo); nothing is
# skipped. The copy builds once (./run.sh build); the commands after it reuse that build.
# usage: fresh_clone.sh SOURCE_DIR WORK_DIR ACCUMCTL
set -u
src=$1
w=$2
a=$3
rm -rf "$w"
c=$w/copy
mkdir -p "$c" "$w/elsewhere" "$w/empty-paper" "$w/empty-sim" "$w/nested" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "fresh_clone: FAIL: $*"; }
fail() { echo "fresh_clone: FAIL: $*"; exit 1; }

# The copy holds git's tracked files, a fresh clone's set, as they are in the working tree, so
# that changes not yet committed are tried too (a tracked file deleted in the tree is left out).
# Without git (a tree from a tarball) it is the tree less its builds and outputs.
if git -C "$src" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    how="git's tracked files"
    (cd "$src" && git ls-files -z | while IFS= read -r -d '' f; do
        [ -e "$f" ] && printf '%s\0' "$f"
    done | tar --null -T - -c | tar -x -C "$c") || fail "cannot copy $src's tracked files"
else
    how="the tree (no git)"
    tar -C "$src" --exclude='./build*' --exclude=./out -c . | tar -x -C "$c" ||
        fail "cannot copy $src"
fi
[ -x "$c/run.sh" ] || fail "no executable run.sh in the copy of $src"
[ ! -e "$c/build" ] && [ ! -e "$c/out" ] || fail "the copy has build/ or out/: not fresh"
echo "fresh_clone: $src copied ($how) to $c"

# run ARGS...: ./run.sh ARGS in the copy, called from another directory by a relative path (what
# run.sh must find its clone from), with out/ gone first so that each command starts as in a
# fresh clone; its output in $w/run-ARGS.log.
cur=
log=
run() {
    cur="./run.sh $*"
    local args="$*" t0=$SECONDS rc
    log="$w/run-${args// /_}.log"
    rm -rf "$c/out"
    (cd "$w/elsewhere" && timeout 900 ../copy/run.sh "$@") >"$log" 2>&1 </dev/null
    rc=$?
    printf 'fresh_clone: %-26s exit %d, %3d s\n' "$cur" "$rc" $((SECONDS - t0))
    if [ $rc -eq 0 ]; then ok; else
        bad "$cur exited $rc; the end of $log:"
        tail -15 "$log" | sed 's/^/    /'
        [ "$1" = build ] && [ "$how" = "git's tracked files" ] &&
            echo "    (the copy has git's tracked files only: is a new file not yet added?)"
    fi
}
# has FILE...: each file (in the copy) is there and not empty.
has() {
    local f missing=()
    for f; do [ -s "$c/$f" ] || missing+=("$f"); done
    [ ${#missing[@]} -eq 0 ] && ok || bad "$cur: missing or empty: ${missing[*]}"
}
# says TEXT: the last command printed TEXT.
says() {
    grep -qF -- "$1" "$log" && ok || bad "$cur: '$1' not in its output ($log)"
}

t_all=$SECONDS
run deps
run build
has build/firmware/accumctl build/tools/bench_sim build/tools/bench_roll_change \
    build/tools/accum_soak
run demo
has out/roll-change.csv out/roll-change.json out/roll-change.png out/roll-change-paper.csv \
    out/roll-change-paper.json out/roll-change-paper.png
says "peak tension deviation: full"
run paper
has out/paper/table1.dat out/paper/table1.png out/paper/spans.png out/paper/heave_pressure.png \
    out/paper/heave_volume.png out/paper/heave_amplification.png
run bench
says "convergence: roll-change peak tension deviation"
run bench-control
for s in nominal friction-0.7 friction-1.3 hard-breakaway spans slow-load-cell; do
    has "out/bench/$s.png" "out/bench/$s-paper.csv" "out/bench/$s-pid.csv" "out/bench/$s-full.csv"
done
says "targets (default preset"
run bench-robust
n_png=$(ls "$c"/out/robust/*.png 2>/dev/null | wc -l)
[ "$n_png" -eq 3 ] && ok || bad "$cur: $n_png plots in out/robust/, not the three worst conditions"
says "targets (the full strategy"
run bench-fieldbus
says "backend (I/O thread, seqlock)"
says "master step per tick"
run bench-rt 1
says "the loop against cyclictest"
run soak 0.2
has out/soak.csv
says "PASS: 0 criteria failed"
left=$(ls -A "$w/elsewhere")
[ -z "$left" ] && ok || bad "run.sh wrote into the caller's directory: $left"

# accumctl in a directory with no out/: each output's folder is made.
# in_dir DIR ARGS...: accumctl ARGS with DIR as the current directory, its output in DIR.log.
in_dir() {
    local d=$1 rc
    shift
    cur="accumctl $* (in $d)"
    (cd "$d" && timeout 300 "$a" "$@") >"$d.log" 2>&1 </dev/null
    rc=$?
    if [ $rc -eq 0 ]; then ok; else
        bad "$cur exited $rc; the end of $d.log:"
        tail -5 "$d.log" | sed 's/^/    /'
    fi
}
in_dir "$w/empty-paper" paper
for f in table1.png spans.png heave_pressure.png heave_volume.png heave_amplification.png; do
    [ -s "$w/empty-paper/out/paper/$f" ] && ok || bad "$cur: out/paper/$f missing or empty"
done
in_dir "$w/empty-sim" sim --plot x.png --csv x.csv
for f in x.png x.csv; do [ -s "$w/empty-sim/$f" ] && ok || bad "$cur: $f missing or empty"; done
in_dir "$w/nested" paper --out a/b/c
[ -s "$w/nested/a/b/c/table1.png" ] && ok || bad "$cur: a/b/c/table1.png missing or empty"

echo "fresh_clone: $((SECONDS - t_all)) s in all"
echo "fresh_clone: $pass passed, $fails failed"
[ $fails -eq 0 ]
