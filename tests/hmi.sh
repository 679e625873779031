#!/usr/bin/env bash
# The HMI tags of a running controller (accumctl sim --realtime --socket --hmi: the same server
# accumctl run starts), read by mbpoll, a Modbus master not written here: the state, the
# tension and the pressure from the input registers, a live parameter from its holding
# registers at the address `accumctl params --modbus-map` gives. A write is refused (ILLEGAL
# FUNCTION) and changes nothing while hmi.write is off; with it on, a write is a set (read back
# over the command socket and over Modbus) and a bad value is refused (ILLEGAL DATA VALUE).
# usage: hmi.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
mkdir -p "$w"
cd "$w" || exit 1
port=15031
sock=$w/h.sock
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
command -v mbpoll >/dev/null || { echo "hmi: FAIL: mbpoll missing (package mbpoll)"; exit 1; }
mb() { mbpoll -m tcp -p $port -1 -q "$@" 127.0.0.1 2>&1; }
mbw() { mbpoll -m tcp -p $port -q "$@" 2>&1; } # mbw ARGS... 127.0.0.1 VALUE
start() {
    rm -f "$sock"
    "$a" sim --realtime --scenario hold --set sim.hold_time=20 --socket "$sock" --hmi \
        --events "$w/h-events.log" \
        --set hmi.port=$port "$@" --quiet &
    sim=$!
    for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
    sleep 0.5
}
reg=$("$a" params --modbus-map | awk '$4 == "pid.kp" { print $1 + 1 }')
[ -n "$reg" ] || { echo "hmi: FAIL: pid.kp not in the map"; exit 1; }
start
out=$(mb -t 3 -r 1 -c 1)
grep -q "^\[1\]:[[:space:]]*2$" <<<"$out" && ok || bad "state register: $out"
out=$(mb -t 3:float -B -r 5 -c 2)
t=$(sed -n 's/^\[5\]:[[:space:]]*//p' <<<"$out")
p=$(sed -n 's/^\[7\]:[[:space:]]*//p' <<<"$out")
awk -v t="$t" -v p="$p" 'BEGIN { exit !(t > 1140 && t < 1190 && p > 770 && p < 790) }' && ok ||
    bad "tension $t lbf, pressure $p psi over Modbus: $out"
out=$(mb -t 4:float -B -r "$reg" -c 1)
grep -q "0.0022" <<<"$out" && ok || bad "pid.kp holding register: $out"
out=$(mbw -t 4:float -B -r "$reg" 127.0.0.1 0.003)
grep -q "Illegal function" <<<"$out" && ok || bad "a write with hmi.write off: $out"
"$a" get pid.kp --socket "$sock" | grep -q "0.0022 1/psi" && ok || bad "the refused write changed pid.kp"
kill $sim; wait $sim 2>/dev/null
start --set hmi.write=on
out=$(mbw -t 4:float -B -r "$reg" 127.0.0.1 0.003)
grep -qi "fail\|illegal" <<<"$out" && bad "a write with hmi.write on: $out" || ok
"$a" get pid.kp --socket "$sock" | grep -q "0.003 1/psi" && ok || bad "the write did not set pid.kp"
sleep 0.3
out=$(mb -t 4:float -B -r "$reg" -c 1)
grep -q "0.003" <<<"$out" && ok || bad "pid.kp read back over Modbus: $out"
out=$(mbw -t 4:float -B -r "$reg" -- 127.0.0.1 -1)
grep -q "Illegal data value" <<<"$out" && ok || bad "an out-of-range write: $out"
"$a" log --socket "$sock" | grep -q "SET pid.kp = 0.003 1/psi (operator)" && ok ||
    bad "the HMI's set is not in the event log"
kill $sim; wait $sim 2>/dev/null
echo "hmi: $pass passed, $fails failed"
[ $fails -eq 0 ]
