#!/usr/bin/env bash
# The command socket of a running controller (accumctl sim --realtime --socket, the same server
# accumctl run serves): mode 0660; status, get, set (applied, then read back), the refusals
# (restart-only, out of range, unknown) with their exit codes, mode, ack, log; SIGHUP's reload
# of the configuration file; and no server.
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
"$a" sim --realtime --scenario hold --set sim.hold_time=20 --socket "$sock" --events "$ev" \
    --quiet &
sim=$!
for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
[ -S "$sock" ] || { echo "ctlsock: FAIL: no socket at $sock"; kill $sim; exit 1; }
mode=$(stat -c %a "$sock")
if [ "$mode" = 660 ]; then pass=$((pass + 1)); else
    fails=$((fails + 1)); echo "FAIL: socket mode $mode, want 660"; fi
sleep 0.3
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
sleep 0.2
check 0 "state STANDBY" -- status
check 0 "ok mode run requested" -- mode run
check 0 "ok acknowledged" -- ack
sleep 0.2
check 0 "SET pid.kp = 0.003 1/psi (operator)" -- log 20
check 0 "STATE STANDBY" -- log
kill $sim
wait $sim 2>/dev/null
# SIGHUP: the configuration file read again; a live parameter that changed is set (bumplessly,
# logged), a restart-only one is reported and left.
printf 'pid.kp = 0.0025\n' >"$w/t.ini"
"$a" sim --realtime --scenario hold --set sim.hold_time=20 --config "$w/t.ini" --socket "$sock" \
    --events "$ev" --quiet >"$w/hup.out" &
sim=$!
for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
sleep 0.3
check 0 "pid.kp = 0.0025 1/psi" -- get pid.kp
printf 'pid.kp = 0.0035\nplant.leakage = 0.006\n' >"$w/t.ini"
kill -HUP $sim
sleep 0.5
check 0 "pid.kp = 0.0035 1/psi" -- get pid.kp
check 0 "SET pid.kp = 0.0035 1/psi (operator)" -- log
check 0 "plant.leakage = 0.005" -- get plant.leakage
if grep -q "reload: plant.leakage changed .*restart-only" "$w/hup.out" &&
    grep -q "reload: 1 live parameter set" "$w/hup.out"; then pass=$((pass + 1)); else
    fails=$((fails + 1)); echo "FAIL: the reload's report:"; sed 's/^/    /' "$w/hup.out"; fi
kill $sim
wait $sim 2>/dev/null
check 2 "is accumctl run going?" -- status
echo "ctlsock: $pass passed, $fails failed"
[ $fails -eq 0 ]
