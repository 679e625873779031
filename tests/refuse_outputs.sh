#!/usr/bin/env bash
# Outputs that cannot be written, or must not be: each is a failure with its exit status and a
# message naming the path and the reason, and nothing the user had is lost. The cases, by name
# (the rows of issue 15 in the bad-input table, docs/hardening.md):
# - the event log on a full device (every write, sync and close of it checked);
# - a file-size limit under `paper` and `--plot` (gnuplot exits 0 when it cannot write its
#   image: the image itself is checked), SIGXFSZ ignored as a shell's `trap '' XFSZ` does, so
#   that the writes fail with EFBIG rather than the signal ending the program;
# - stdout on a full device, for params, identify and sim;
# - two options naming one file (the same name, a hard link, a name through `..`);
# - an output over its own input (tune --write onto --config, identify --write onto a log), and
#   an output that fails while written (the file it would replace is kept).
# Each call runs under `timeout 300` (a cap for a hang, not a measure: the slowest call,
# paper under the limit, took 3 s in the normal build with two cores busy).
# usage: refuse_outputs.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
case $a in /*) ;; *) a=$PWD/$a ;; esac
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
# expect NAME STATUS "FRAGMENT"... -- ARGS...: accumctl ARGS exits STATUS, printing each fragment
# (stdout and stderr). With FSIZE=N in the environment it runs under `ulimit -f N` with SIGXFSZ
# ignored; with STDOUT=FILE its stdout goes to FILE (only stderr is searched).
expect() {
    local name=$1 want=$2
    shift 2
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc
    if [ -n "${FSIZE:-}" ]; then
        out=$( (ulimit -f "$FSIZE"; trap '' XFSZ; timeout 300 "$a" "$@" 2>&1 </dev/null) )
    elif [ -n "${STDOUT:-}" ]; then
        out=$(timeout 300 "$a" "$@" 2>&1 >"$STDOUT" </dev/null)
    else
        out=$(timeout 300 "$a" "$@" 2>&1 </dev/null)
    fi
    rc=$?
    local good=1
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "$name: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | grep -v '^Warning: empty' | head -20 | sed 's/^/    /'
    fi
}
# same NAME FILE COPY: FILE is byte for byte COPY (nothing lost).
same() { cmp -s "$2" "$3" && ok || bad "$1: $2 changed (it should be as it was)"; }
# absent NAME FILE: FILE was not made.
absent() { [ ! -e "$2" ] && ok || bad "$1: $2 was written"; }
H=(sim --scenario hold --set sim.hold_time=1 --quiet)

## 1. the event log
expect events_full 1 "event log /dev/full: No space left on device" -- "${H[@]}" --events /dev/full

## 2. a file-size limit (8 KiB): gnuplot's image cut, the exit status 0 it gives
mkdir -p paper plot
FSIZE=8 expect paper_fsize 1 "paper/table1.png: cut at 8192 bytes: File too large" -- \
    paper --out paper
FSIZE=8 expect plot_fsize 1 "plot/p.png: cut at 8192 bytes: File too large" -- "${H[@]}" \
    --set sim.csv_decimation=1000 --plot plot/p.png

## 3. stdout on a full device, whichever command
"$a" sim --set sim.csv_decimation=10 --csv log.csv --quiet >/dev/null 2>&1 ||
    bad "setup: sim --csv log.csv failed"
STDOUT=/dev/full expect stdout_full_params 1 "accumctl: stdout: No space left on device" -- params
STDOUT=/dev/full expect stdout_full_identify 1 "accumctl: stdout: No space left on device" -- \
    identify log.csv
STDOUT=/dev/full expect stdout_full_sim 1 "accumctl: stdout: No space left on device" -- \
    sim --scenario hold --set sim.hold_time=1

## 4. two options, one file: refused before the run, nothing written
expect same_csv_json 2 "--csv run.x and --summary-json ./run.x are the same file" -- \
    "${H[@]}" --csv run.x --summary-json ./run.x
absent same_csv_json run.x
printf 'kept\n' >kept.x
cp kept.x kept.orig
ln kept.x hard.x
expect same_hard_link 2 "--events hard.x and --plot kept.x are the same file" -- \
    "${H[@]}" --events hard.x --plot kept.x
same same_hard_link kept.x kept.orig
mkdir -p sub
expect same_through_parent 2 "--csv sub/../new.x and --events new.x are the same file" -- \
    "${H[@]}" --csv sub/../new.x --events new.x
absent same_through_parent new.x

## 5. an output over its own input; an output that fails while written
printf '; the line%s own settings\n[sim]\ntick = 1ms\n' "'s" >line.ini
cp line.ini line.orig
expect tune_write_config 2 "--write line.ini is the same file as --config line.ini" \
    "write them to another file" -- tune --loop pressure --config line.ini --write line.ini
same tune_write_config line.ini line.orig
cp log.csv log.orig
expect identify_write_log 2 "--write log.csv is the same file as the log log.csv" -- \
    identify --write log.csv log.csv
same identify_write_log log.csv log.orig
printf 'kp = 0.001\n' >gains.ini
cp gains.ini gains.orig
FSIZE=0 expect tune_write_kept 1 "gains.ini: write failed: File too large" -- \
    tune --loop pressure --write gains.ini
same tune_write_kept gains.ini gains.orig
leftover=$(find . -name '.*.??????' | head -3)
[ -z "$leftover" ] && ok || bad "temporary files left behind: $leftover"

echo "refuse_outputs: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
