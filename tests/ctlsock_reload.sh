#!/usr/bin/env bash
# SIGHUP's reload is all or nothing (docs/operation.md), on a running sim's command socket:
# - reload_together: sup.load_cell.min and .max moved together to 5000 .. 8000 lbf (from -200 ..
#   4000). Each alone crosses the other's running value, so a reload that sets them one by one
#   applies the max only; both must be applied, at one tick, and the restart-only change in the
#   same file reported and left;
# - reload_refused_whole: comp.ref_model_hz = 100 holds with the file's new sim.tick = 0.5ms,
#   but the tick stays 1 ms until a restart: nothing is applied (pid.kp in the same file
#   neither), and the report names the parameters and the reason.
#
# Nothing waits a fixed time: the server is ready when its socket answers "state RUN"; the
# reload's report is awaited in the controller's output, each wait capped at CAP_S, which only
# a hung controller reaches. The controller runs until the test ends it.
# usage: ctlsock_reload.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
sock=$w/r.sock
pass=0
fails=0
CAP_S=60
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
# wait_for FILE PATTERN: until grep -E finds PATTERN in FILE (CAP_S); 1 if it never does.
wait_for() {
    local end=$((SECONDS + CAP_S))
    until grep -qE -- "$2" "$1"; do
        [ $SECONDS -ge $end ] && return 1
        sleep 0.05
    done
}
# value CASE NAME WANT: the running controller's NAME reads WANT.
value() {
    local got
    got=$("$a" get "$2" --socket "$sock" 2>&1 | head -1)
    [ "$got" = "$2 = $3" ] && ok || bad "$1: '$got', want '$2 = $3'"
}
# has CASE FRAGMENT: the controller's output has FRAGMENT.
has() {
    grep -qF -- "$2" "$w/out" && ok || { bad "$1: no '$2' in the output:"; sed 's/^/    /' "$w/out"; }
}

printf 'pid.kp = 0.0025\n' >r.ini
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --config r.ini --socket "$sock" \
    --events "$w/events.log" --quiet >"$w/out" 2>"$w/err" &
sim=$!
end=$((SECONDS + CAP_S))
until [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; do
    if ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; then
        echo "ctlsock_reload: FAIL: no server answering at $sock"
        kill $sim 2>/dev/null
        exit 1
    fi
    sleep 0.05
done

## reload_together
printf 'pid.kp = 0.0025\nplant.leakage = 0.006\n[sup]\nload_cell.min = 5000\nload_cell.max = 8000\n' >r.ini
kill -HUP $sim
wait_for "$w/out" "^reload: [0-9]+ live parameters? set" || bad "reload_together: no report"
value reload_together sup.load_cell.min "5000 lbf"
value reload_together sup.load_cell.max "8000 lbf"
value reload_together plant.leakage "0.005 in3/(s*psi)"
has reload_together "reload: 2 live parameters set (applied at tick "
has reload_together "reload: plant.leakage changed (0.005 in3/(s*psi) -> 0.006 in3/(s*psi)): restart-only"
# both SET events, at the same loop time
wait_for "$w/events.log" "SET sup.load_cell.max" || bad "reload_together: no SET event"
times=$(grep -E "SET sup\.load_cell\.(min|max) " "$w/events.log" | awk '{ print $2 }' | sort -u)
n=$(grep -cE "SET sup\.load_cell\.(min|max) " "$w/events.log")
[ "$n" -eq 2 ] && [ "$(wc -l <<<"$times")" -eq 1 ] && ok ||
    { bad "reload_together: the SET events:"; grep SET "$w/events.log" | sed 's/^/    /'; }

## reload_refused_whole
printf 'pid.kp = 0.0045\ncomp.ref_model_hz = 100\nsim.tick = 0.5ms\n[sup]\nload_cell.min = 5000\nload_cell.max = 8000\n' >r.ini
kill -HUP $sim
wait_for "$w/out" "^reload: refused" || bad "reload_refused_whole: no refusal"
value reload_refused_whole pid.kp "0.0025 1/psi"
value reload_refused_whole comp.ref_model_hz "25 Hz"
value reload_refused_whole sim.tick "0.001 s"
has reload_refused_whole "reload: refused, nothing changed (pid.kp, comp.ref_model_hz): control: reference model 100 Hz must be > 0 and below 100 Hz at this step"
has reload_refused_whole "reload: loop.period changed (0.001 s -> 0.0005 s): restart-only"

kill $sim
wait $sim 2>/dev/null
echo "ctlsock_reload: $pass passed, $fails failed"
[ $fails -eq 0 ]
