#!/usr/bin/env bash
# The flight recorder and the terminal tools, one part per MODE:
#   fault   lock-step: a pressure fault injected at 8 s writes recorder.dir/fault-*-<fault>.csv,
#           recorder.seconds before the fault's tick and recorder.after after it, every tick,
#           row for row what sim --csv wrote for those ticks, named by a RECORDER line in the
#           event log; a run without a fault writes none.
#   record  real time (sim --realtime --socket): accumctl record --seconds 2 gives 2 s of rows at
#           the tick rate in the sim --csv format; its refusals; a fault in the running sim
#           writes its file from the recorder's thread.
#   watch   under a pseudo-terminal (script): the view drawn in place with its labels and a
#           tension, q and Ctrl-C quit with status 0, the cursor given back; without a terminal
#           one line per refresh; a lost socket ends it with status 1 and a message.
#   trend   --png draws a whole PNG; without it, gnuplot's dumb terminal on stdout.
#
# Nothing waits a fixed time: what the controller does at its own moment (its socket, its loop
# time, a fault's file, a frame drawn) is asked again until it shows, each wait capped at CAP_S,
# which only a hung controller reaches.
# usage: recorder.sh ACCUMCTL WORK_DIR MODE
set -u
a=$1
mode=$3
w=$2/$mode
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
sock=$w/t.sock
pass=0
fails=0
CAP_S=60
ok() { pass=$((pass + 1)); }
bad() {
    fails=$((fails + 1))
    echo "FAIL: $*"
}
# until COMMAND...: until it succeeds, at most CAP_S s; 1 if it never does.
until_ok() {
    local end=$((SECONDS + CAP_S))
    until "$@"; do
        [ $SECONDS -ge $end ] && return 1
        sleep 0.05
    done
}
answers() { [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; }
# loop_at_least S: the running sim's loop time is S s or more.
loop_at_least() {
    "$a" status --socket "$sock" 2>/dev/null |
        awk -v s="$1" '/^loop time / { t = $3 } END { exit !(t + 0 >= s) }'
}
# start_sim SETTINGS...: sim --realtime --socket, until its socket answers.
start_sim() {
    rm -f "$sock"
    "$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" \
        --events "$w/ev.log" --quiet "$@" &
    sim=$!
    until_ok answers || {
        echo "recorder: FAIL: no server answering at $sock"
        kill $sim
        exit 1
    }
}
stop_sim() {
    kill $sim 2>/dev/null
    wait $sim 2>/dev/null
}
# The sim --csv header, from a run of ten ticks.
"$a" sim --scenario hold --set sim.hold_time=0.01 --csv "$w/hdr.csv" --quiet || exit 1
header=$(head -1 "$w/hdr.csv")
# rows_ok FILE N TICK: the header is sim --csv's, N rows, each TICK s after the one before, 19
# cells each.
rows_ok() {
    local f=$1 n=$2 tick=$3
    [ "$(head -1 "$f")" = "$header" ] || { bad "$f: header $(head -1 "$f")"; return 1; }
    awk -F, -v n="$n" -v tick="$tick" '
        NR == 1 { next }
        NF != 19 { printf "row %d: %d cells\n", NR, NF; bad = 1 }
        NR > 2 && ($1 - prev > tick + 5e-5 || $1 - prev < tick - 5e-5) {
            printf "row %d: %s after %s\n", NR, $1, prev; bad = 1 }
        { prev = $1 }
        END { if (NR - 1 != n) { printf "%d rows, want %d\n", NR - 1, n; bad = 1 }; exit bad }
    ' "$f" || { bad "$f: rows (above)"; return 1; }
}

case "$mode" in
fault)
    for after in 1 0; do
        d=$w/faults$after
        "$a" sim --scenario hold --set sim.hold_time=12 --set sim.fault=pressure_stale \
            --set sim.fault_at=8 --set recorder.seconds=3 --set recorder.after=$after \
            --set recorder.dir="$d" --set sim.csv_decimation=1 --events "$w/ev$after.log" \
            --csv "$w/sim$after.csv" --quiet || { bad "sim exited $?"; continue; }
        t_fault=$(awk '/ FAULT pressure.stale / { print $2; exit }' "$w/ev$after.log")
        files=("$d"/fault-*-pressure.stale.csv)
        if [ -z "$t_fault" ] || [ ${#files[@]} -ne 1 ] || [ ! -f "${files[0]}" ]; then
            bad "after=$after: fault at '$t_fault', files: $(ls "$d" 2>&1)"
            continue
        fi
        f=${files[0]}
        rows_ok "$f" $((3000 + 1000 * after)) 0.001 && ok
        first=$(sed -n 2p "$f" | cut -d, -f1)
        last=$(tail -1 "$f" | cut -d, -f1)
        # The fault's tick and the 2999 before it, then `after` seconds.
        if awk -v a="$first" -v b="$last" -v t="$t_fault" -v s="$after" 'BEGIN {
                d1 = a - (t - 3 + 0.001); d2 = b - (t + s)
                exit !(d1 < 5e-4 && d1 > -5e-4 && d2 < 5e-4 && d2 > -5e-4) }'; then ok; else
            bad "after=$after: rows $first .. $last, fault at $t_fault"; fi
        # Row for row what sim --csv wrote for those ticks (the ring keeps floats: a cell may be
        # one in its last printed digit off the double's).
        if awk -F, -v a="$first" -v b="$last" 'NR > 1 && $1 >= a - 1e-9 && $1 <= b + 1e-9' \
            "$w/sim$after.csv" | paste -d'|' - <(tail -n +2 "$f") | awk -F'|' '
                { n = split($1, x, ","); m = split($2, y, ",")
                  if (n != m) { print "row " NR ": " n " and " m " cells"; bad = 1; next }
                  for (i = 1; i <= n; i++) {
                      if (x[i] == y[i]) continue
                      d = index(x[i], ".") ? length(x[i]) - index(x[i], ".") : 0
                      e = x[i] - y[i]; if (e < 0) e = -e
                      if (x[i] !~ /^-?[0-9]/ || e > 1.5 * 10 ^ -d + 1e-6 * (x[i] < 0 ? -x[i] : x[i])) {
                          print "row " NR " cell " i ": " x[i] " and " y[i]; bad = 1 } } }
                END { if (NR == 0) { print "no rows"; bad = 1 }; exit bad }'; then ok; else
            bad "after=$after: the rows differ from sim --csv's (above)"; fi
        if grep -qF "RECORDER $f: $((3000 + 1000 * after)) rows" "$w/ev$after.log"; then ok; else
            bad "after=$after: no RECORDER line naming $f:"; sed 's/^/    /' "$w/ev$after.log"; fi
        echo "after=$after: fault at $t_fault s; $f: rows $first .. $last s"
    done
    # No fault, no file.
    "$a" sim --scenario hold --set sim.hold_time=5 --set recorder.seconds=3 \
        --set recorder.dir="$w/none" --events "$w/ev-none.log" --quiet
    if [ -z "$(ls -A "$w/none" 2>/dev/null)" ]; then ok; else bad "files without a fault"; fi
    ;;
record)
    start_sim --set recorder.seconds=5 --set recorder.after=0.5 --set recorder.dir="$w/faults" \
        --set sim.fault=pressure_stale --set sim.fault_at=6
    until_ok loop_at_least 2.5 || bad "the loop time never reached 2.5 s"
    out=$("$a" record --seconds 2 --socket "$sock" "$w/out.csv" 2>&1)
    rc=$?
    echo "$out"
    if [ $rc -eq 0 ] && grep -q "^record: 2000 rows, .* every 1 ms -> $w/out.csv" <<<"$out"; then
        ok; else bad "record -> $rc: $out"; fi
    rows_ok "$w/out.csv" 2000 0.001 && ok
    # Refused: more than it keeps (the file left as it was), FILE over the socket, no FILE.
    sum=$(md5sum <"$w/out.csv")
    out=$("$a" record --seconds 100 --socket "$sock" "$w/out.csv" 2>&1)
    rc=$?
    if [ $rc -eq 1 ] && grep -q "more than the recorder keeps, 5.5 s" <<<"$out" &&
        [ "$(md5sum <"$w/out.csv")" = "$sum" ]; then ok; else bad "record 100 -> $rc: $out"; fi
    out=$("$a" record --socket "$sock" "$sock" 2>&1)
    rc=$?
    if [ $rc -eq 2 ] && grep -q "same file" <<<"$out"; then ok; else bad "over the socket -> $rc: $out"; fi
    out=$("$a" record --socket "$sock" 2>&1)
    rc=$?
    if [ $rc -eq 2 ] && grep -q "record needs a FILE" <<<"$out"; then ok; else bad "no FILE -> $rc: $out"; fi
    # The fault at 6 s: its file from the recorder's thread, 5 s before and 0.5 s after.
    has_file() { ls "$w"/faults/fault-*-pressure.stale.csv >/dev/null 2>&1 && grep -q RECORDER "$w/ev.log"; }
    if until_ok has_file; then
        f=$(ls "$w"/faults/fault-*-pressure.stale.csv)
        rows_ok "$f" 5500 0.001 && ok
        grep RECORDER "$w/ev.log"
    else
        bad "no fault file"
    fi
    stop_sim
    out=$("$a" record --socket "$sock" "$w/gone.csv" 2>&1)
    rc=$?
    if [ $rc -eq 2 ] && [ ! -e "$w/gone.csv" ]; then ok; else bad "no server -> $rc: $out"; fi
    ;;
watch)
    start_sim
    mkfifo "$w/keys"
    # watch_tty OUT: watch under script's pseudo-terminal, its keys from the FIFO (fd 3).
    watch_tty() {
        script -qfec "$a watch --socket $sock --interval 0.2" /dev/null <"$w/keys" >"$1" &
        wpid=$!
        exec 3>"$w/keys"
        drawn() { grep -q "loop time" "$1"; }
        until_ok drawn "$1" || bad "$1: no view drawn"
    }
    view_ok() { # view_ok OUT: the labels, a tension, drawn in place, the cursor given back
        if grep -q "state      RUN" "$1" && grep -Eq "tension    [0-9]+\.[0-9] lbf" "$1" &&
            grep -q "pressure   " "$1" && grep -Eq "carriage   [0-9]+\.[0-9]+ in" "$1" &&
            grep -q "faults     none" "$1" && grep -q $'\e\[H\e\[2J' "$1" &&
            grep -q $'\e\[?25h' "$1"; then ok; else bad "$1:"; cat -v "$1" | tail -12; fi
    }
    for key in q $'\003'; do
        watch_tty "$w/tty.out"
        printf '%s' "$key" >&3
        exec 3>&-
        wait $wpid
        rc=$?
        if [ $rc -eq 0 ]; then ok; else bad "watch quit by $(printf %q "$key") -> $rc"; fi
        view_ok "$w/tty.out"
    done
    echo "under the pseudo-terminal, the last frame:"
    tail -9 "$w/tty.out" | sed 's/\x1b\[[0-9;?]*[a-zA-Z]//g; s/\r$//'
    # Not a terminal: a line a refresh, no escapes; q on stdin quits.
    "$a" watch --socket "$sock" --interval 0.2 <"$w/keys" >"$w/lines.out" &
    wpid=$!
    exec 3>"$w/keys"
    two_lines() { [ "$(wc -l <"$w/lines.out")" -ge 2 ]; }
    until_ok two_lines || bad "no lines"
    printf q >&3
    exec 3>&-
    wait $wpid
    rc=$?
    if [ $rc -eq 0 ] && grep -Eq "state RUN mode [a-z-]+ faults none tension [0-9.]+ lbf" \
        "$w/lines.out" && ! grep -q $'\e' "$w/lines.out"; then ok; else
        bad "lines -> $rc:"; cat -v "$w/lines.out"; fi
    head -2 "$w/lines.out"
    # The controller gone: status 1 and why, the terminal given back.
    watch_tty "$w/lost.out"
    stop_sim
    wait $wpid
    rc=$?
    exec 3>&-
    if [ $rc -eq 1 ] && grep -q "the controller's socket is lost" "$w/lost.out" &&
        grep -q $'\e\[?25h' "$w/lost.out"; then ok; else bad "lost -> $rc:"; tail -3 "$w/lost.out"; fi
    ;;
trend)
    start_sim
    until_ok loop_at_least 2 || bad "the loop time never reached 2 s"
    out=$("$a" trend --socket "$sock" --seconds 2 --png "$w/plots/t.png" 2>&1)
    rc=$?
    echo "$out"
    if [ $rc -eq 0 ] && grep -q "^trend: 2000 rows, .* -> $w/plots/t.png" <<<"$out" &&
        [ -s "$w/plots/t.png" ] && [ "$(head -c 4 "$w/plots/t.png" | tail -c 3)" = PNG ]; then
        ok; else bad "trend --png -> $rc: $out"; fi
    "$a" trend --socket "$sock" --seconds 1 >"$w/dumb.out" 2>&1
    rc=$?
    if [ $rc -eq 0 ] && grep -q "tension, measured" "$w/dumb.out" &&
        grep -q "pressure, measured" "$w/dumb.out" && grep -q "time (s)" "$w/dumb.out" &&
        grep -q "1000 rows" "$w/dumb.out"; then ok; else
        bad "trend (dumb) -> $rc:"; cat "$w/dumb.out"; fi
    out=$("$a" trend --socket "$sock" --png "$w/it's.png" 2>&1)
    rc=$?
    if [ $rc -eq 2 ] && grep -q "cannot be plotted" <<<"$out"; then ok; else bad "a ' -> $rc: $out"; fi
    stop_sim
    ;;
*)
    echo "recorder.sh: MODE is fault, record, watch or trend" >&2
    exit 2
    ;;
esac
echo "recorder $mode: $pass passed, $fails failed"
[ $fails -eq 0 ]
