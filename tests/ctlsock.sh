#!/usr/bin/env bash
# The command socket of a running controller (accumctl sim --realtime --socket, the same server
# accumctl run serves): mode 0660; status, get, set (applied, then read back), the refusals
# (restart-only, out of range, unknown) with their exit codes, mode, ack, log; SIGHUP's reload
# of the configuration file; and no server.
#
# Nothing waits a fixed time: the server is ready when its socket answers "state RUN"; what the
# loop or the logger thread takes at its own moment (a mode, the event log, SIGHUP's reload) is
# asked again until it shows (eventually), each wait capped at CAP_S, which only a hung
# controller reaches. The controller runs until the test ends it (sim.hold_time 3600 s, not the
# 20 s that a slow run could outlast). The one wall-clock margin is the server's own: a set
# waits up to 2 s for the loop to take it ("applied at tick"); the loop ticks at 1 kHz.
# usage: ctlsock.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
mkdir -p "$w"
cd "$w" || exit 1
sock=$w/t.sock
ev=$w/t-events.log
rm -f "$sock" "$ev"
pass=0
fails=0
CAP_S=60
# ready PID: until the server answers "state RUN" (its socket there), at most CAP_S s, while
# PID lives; 1 if it never does.
ready() {
    local end=$((SECONDS + CAP_S))
    until [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; do
        if ! kill -0 "$1" 2>/dev/null || [ $SECONDS -ge $end ]; then
            return 1
        fi
        sleep 0.05
    done
}
# eventually WANT_STATUS "FRAGMENT" -- ARGS...: as check, asked again until it holds (CAP_S).
eventually() {
    local want=$1 frag=$2
    shift 3
    local end=$((SECONDS + CAP_S)) out rc
    while :; do
        out=$("$a" "$@" --socket "$sock" 2>&1)
        rc=$?
        [ "$rc" -eq "$want" ] && grep -qF -- "$frag" <<<"$out" && break
        [ $SECONDS -ge $end ] && break
        sleep 0.05
    done
    check "$want" "$frag" -- "$@"
}
check() { # check WANT_STATUS "FRAGMENT" -- ARGS...
    local want=$1 frag=$2
    shift 3
    local out rc
    out=$("$a" "$@" --socket "$sock" 2>&1)
    rc=$?
    if [ "$rc" -eq "$want" ] && grep -qF -- "$frag" <<<"$out"; then
        pass=$((pass + 1))
    else
        fails=$((fails + 1))
        echo "FAIL: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | sed 's/^/    /'
    fi
}
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" --events "$ev" \
    --quiet &
sim=$!
ready $sim || { echo "ctlsock: FAIL: no server answering at $sock"; kill $sim; exit 1; }
mode=$(stat -c %a "$sock")
if [ "$mode" = 660 ]; then pass=$((pass + 1)); else
    fails=$((fails + 1)); echo "FAIL: socket mode $mode, want 660"; fi
check 0 "state RUN" -- status
check 0 "pid.kp = 0.0022 1/psi" -- get pid.kp
check 0 "ok pid.kp = 0.003 1/psi (applied at tick" -- set pid.kp 0.003
check 0 "pid.kp = 0.003 1/psi" -- get pid.kp
check 0 "ok tension.ki = 2 psi/(lbf*s)" -- set tension.ki 2
check 1 "plant.leakage is restart-only" -- set plant.leakage 0.01
check 1 "pid.kp: -1 1/psi is out of range" -- set pid.kp -1
check 1 "unknown parameter" -- get no.such
check 1 "must be run or standby" -- mode sideways
check 2 "set takes 2 arguments, NAME VALUE" -- set pid.kp
check 0 "ok pid.kp = 0.0031 1/psi" -- set pid.kp 0.0031 1/psi
check 0 "ok mode standby requested" -- mode standby
eventually 0 "state STANDBY" -- status
check 0 "ok mode run requested" -- mode run
check 0 "ok acknowledged" -- ack
# The set's source: the socket's peer, its user by name and uid (SO_PEERCRED).
me="socket, user $(id -un) uid $(id -u)"
eventually 0 "SET pid.kp = 0.003 1/psi ($me)" -- log 20
eventually 0 "STATE STANDBY" -- log
kill $sim
wait $sim 2>/dev/null
# SIGHUP: the configuration file read again; a live parameter that changed is set (bumplessly,
# logged), a restart-only one is reported and left.
printf 'pid.kp = 0.0025\n' >"$w/t.ini"
rm -f "$sock"
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --config "$w/t.ini" \
    --socket "$sock" --events "$ev" --quiet >"$w/hup.out" &
sim=$!
ready $sim || { echo "ctlsock: FAIL: no server answering at $sock"; kill $sim; exit 1; }
check 0 "pid.kp = 0.0025 1/psi" -- get pid.kp
printf 'pid.kp = 0.0035\nplant.leakage = 0.006\n' >"$w/t.ini"
kill -HUP $sim
eventually 0 "pid.kp = 0.0035 1/psi" -- get pid.kp
eventually 0 "SET pid.kp = 0.0035 1/psi (SIGHUP reload)" -- log
check 0 "plant.leakage = 0.005" -- get plant.leakage
# The report is printed when the reload ends; the set above is in it, so it is there or coming.
end=$((SECONDS + CAP_S))
until grep -q "reload: 1 live parameter set" "$w/hup.out" || [ $SECONDS -ge $end ]; do
    sleep 0.05
done
if grep -q "reload: plant.leakage changed .*restart-only" "$w/hup.out" &&
    grep -q "reload: 1 live parameter set" "$w/hup.out"; then pass=$((pass + 1)); else
    fails=$((fails + 1)); echo "FAIL: the reload's report:"; sed 's/^/    /' "$w/hup.out"; fi
kill $sim
wait $sim 2>/dev/null
check 2 "is accumctl run going?" -- status
echo "ctlsock: $pass passed, $fails failed"
[ $fails -eq 0 ]
