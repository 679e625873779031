#!/usr/bin/env bash
# The operator's signals to `accumctl sim`, at any moment: SIGINT and SIGTERM end the run at a
# tick boundary with everything written as at its end (the printed summary and the JSON, which
# say "stopped by", whole CSV rows, the event log's end line, the command socket removed) and
# exit 128 + the signal (130, 143); SIGHUP reloads, and one that comes before the reload is
# ready waits for it instead of killing the sim.
#
# The moments: a SIGHUP pending from the very start (blocked by the launcher and sent to itself
# before it execs accumctl, so it is there before any code of accumctl's runs: the one moment a
# test can name exactly); SIGHUP and SIGTERM together as soon as the sim catches signals; and a
# running sim. That the handlers are in before the socket is made is read from the kernel's
# list of caught signals (/proc/PID/status SigCgt) once the socket is there.
#
# Timing: nothing waits a fixed time. A running sim is ready when its socket answers "state
# RUN", or, without a socket, when its CSV has its first 4 KiB (the loop is running); what the
# server does in its own time (the reload's report) is waited for; every wait is capped at
# CAP_S, which only a hung (or killed) sim reaches. The sims run until the test ends them.
# usage: sim_signals.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
CAP_S=60
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
command -v python3 >/dev/null || { echo "sim_signals: FAIL: python3 missing"; exit 1; }
# launch PENDING ARGS...: accumctl ARGS in the background ($! its pid), SIGINT at its default (a
# background job's is ignored otherwise); PENDING a signal name (HUP) blocked and pending as it
# starts, or none.
launch() {
    local pending=$1
    shift
    python3 -c 'import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)
if sys.argv[1] != "none":
    s = getattr(signal, "SIG" + sys.argv[1])
    signal.pthread_sigmask(signal.SIG_BLOCK, {s})
    os.kill(os.getpid(), s)  # pending, and so across the exec
os.execv(sys.argv[2], sys.argv[2:])' "$pending" "$a" "$@" &
}
# caught PID SIG...: the process catches each SIG (its SigCgt bit).
caught() {
    local pid=$1 s mask
    shift
    mask=$(awk '/^SigCgt:/ { print $2 }' "/proc/$pid/status" 2>/dev/null)
    [ -n "$mask" ] || return 1
    for s in "$@"; do
        [ $(((0x$mask >> (s - 1)) & 1)) -eq 1 ] || return 1
    done
}
# ready PID SOCK: until SOCK answers "state RUN", while PID lives; 1 if it never does.
ready() {
    local end=$((SECONDS + CAP_S))
    until [ -S "$2" ] && timeout $CAP_S "$a" status --socket "$2" 2>/dev/null |
        grep -q "^state RUN"; do
        if ! kill -0 "$1" 2>/dev/null || [ $SECONDS -ge $end ]; then return 1; fi
        sleep 0.05
    done
}
# until_grep FILE PATTERN: until FILE has a line matching PATTERN (grep -E), at most CAP_S.
until_grep() {
    local end=$((SECONDS + CAP_S))
    until grep -qE -- "$2" "$1" 2>/dev/null || [ $SECONDS -ge $end ]; do sleep 0.05; done
    grep -qE -- "$2" "$1" 2>/dev/null
}
# whole_csv NAME FILE ROWS: the header and at least ROWS rows, each with the header's fields
# and ending in a newline.
whole_csv() {
    if [ -s "$2" ] && [ "$(tail -c 1 "$2" | od -An -c | tr -d ' ')" = '\n' ] &&
        awk -F, -v rows="$3" 'NR == 1 { n = NF } NF != n { bad = 1 }
            END { exit bad || NR < 1 + rows }' "$2"; then
        ok
    else
        bad "$1: $2 is not whole rows: $(tail -c 120 "$2" 2>/dev/null | tr '\n' '|')"
    fi
}
# ended NAME PID WANT: PID exits with status WANT (within CAP_S).
ended() {
    local end=$((SECONDS + CAP_S)) rc
    while kill -0 "$2" 2>/dev/null && [ $SECONDS -lt $end ]; do sleep 0.05; done
    kill -0 "$2" 2>/dev/null && { bad "$1: still running ${CAP_S} s after the signal"; kill -9 "$2"; }
    wait "$2"
    rc=$?
    [ $rc -eq "$3" ] && ok || bad "$1: exit status $rc, want $3"
}
S=(sim --realtime --scenario hold --set sim.hold_time=3600)

## a SIGHUP pending from the start: not a kill; the reload comes once the server is up
sock=$w/a.sock
launch HUP "${S[@]}" --socket "$sock" --events a-ev.log --quiet >a.out 2>&1
sim=$!
if ready $sim "$sock"; then ok; else
    bad "sim_sighup_at_start: the sim did not start ($(kill -0 $sim 2>/dev/null && echo running ||
        { wait $sim; echo "exit status $?"; })): $(cat a.out)"
fi
until_grep a.out "^reload: [0-9]+ live parameters? set" && ok ||
    bad "sim_sighup_at_start_reload: no reload for the SIGHUP sent before the start: $(cat a.out)"
blk=$(awk '/^SigBlk:/ { print $2 }' "/proc/$sim/status" 2>/dev/null)
[ -n "$blk" ] && [ $(((0x$blk >> 0) & 1)) -eq 0 ] && ok ||
    bad "sim_sighup_at_start_unblocked: SIGHUP still blocked in the sim (SigBlk $blk)"

## the handlers are in by the time the socket is there
if [ -S "$sock" ] && caught $sim 1 2 15; then ok; else
    bad "sim_signals_caught: with its socket up, the sim does not catch SIGHUP, SIGINT and" \
        "SIGTERM (SigCgt $(awk '/^SigCgt:/ { print $2 }' "/proc/$sim/status" 2>/dev/null))"
fi

## SIGTERM on a running sim with a socket and an event log
kill -TERM $sim
ended sim_sigterm_socket $sim 143
[ ! -e "$sock" ] && ok || bad "sim_sigterm_socket_removed: the socket was left behind"
last=$(tail -n 1 a-ev.log 2>/dev/null)
grep -q "accumctl sim: stopped by SIGTERM at loop time" <<<"$last" && ok ||
    bad "sim_sigterm_socket_event_log: its last line is '$last'"

## SIGHUP and SIGTERM together, as soon as the sim catches them
sock=$w/b.sock
launch none "${S[@]}" --socket "$sock" --events b-ev.log --csv b.csv --quiet >b.out 2>&1
sim=$!
end=$((SECONDS + CAP_S))
until caught $sim 1 15 || ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; do
    sleep 0.005
done
kill -HUP $sim 2>/dev/null
kill -TERM $sim 2>/dev/null
ended sim_signals_at_start $sim 143
[ ! -e "$sock" ] && ok || bad "sim_signals_at_start_socket: the socket was left behind"
last=$(tail -n 1 b-ev.log 2>/dev/null)
grep -q "accumctl sim: stopped by SIGTERM at loop time" <<<"$last" && ok ||
    bad "sim_signals_at_start_event_log: its last line is '$last'"
whole_csv sim_signals_at_start_csv b.csv 0 # it may stop before its first tick

## SIGINT (Ctrl-C) and SIGTERM on sim --realtime: the summary, the JSON, whole rows, the log
## (and a SIGHUP before the SIGINT, ignored without a socket)
for sig in INT TERM; do
    name=sim_sig$(tr 'A-Z' 'a-z' <<<"$sig")_outputs
    want=$([ $sig = INT ] && echo 130 || echo 143)
    rm -f "$sig.csv" "$sig.json" "$sig-ev.log"
    launch none "${S[@]}" --csv "$sig.csv" --summary-json "$sig.json" --events "$sig-ev.log" \
        >"$sig.out" 2>&1
    sim=$!
    end=$((SECONDS + CAP_S))
    until [ "$(stat -c %s "$sig.csv" 2>/dev/null || echo 0)" -ge 4096 ] ||
        ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; do sleep 0.05; done
    # Without a socket there is nothing to reload: a SIGHUP is ignored (the exit status says
    # whether it killed the sim instead).
    [ $sig = INT ] && kill -HUP $sim
    kill -$sig $sim
    ended "$name" $sim "$want"
    grep -q "stopped by SIG$sig .* at [0-9.]* s of the scenario's 3600.0 s" "$sig.out" &&
        grep -q "peak deviation" "$sig.out" && ok ||
        bad "${name}_summary: the printed summary: $(head -c 400 "$sig.out")"
    if python3 -c 'import json, sys
d = json.load(open(sys.argv[1]))
sys.exit(d.get("stopped_by") != sys.argv[2] or not d["sim_seconds"] > 0)' "$sig.json" "SIG$sig" \
        2>/dev/null; then ok; else
        bad "${name}_json: $sig.json: $(head -c 200 "$sig.json" 2>&1)"
    fi
    whole_csv "${name}_csv" "$sig.csv" 1
    last=$(tail -n 1 "$sig-ev.log" 2>/dev/null)
    grep -q "accumctl sim: stopped by SIG$sig at loop time" <<<"$last" && ok ||
        bad "${name}_event_log: its last line is '$last'"
done

echo "sim_signals: $pass passed, $fails failed"
[ $fails -eq 0 ]
