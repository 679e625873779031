#!/usr/bin/env bash
# The HMI tags of a running controller (accumctl sim --realtime --socket --hmi: the same server
# accumctl run starts), read by mbpoll, a Modbus master not written here: the state, the
# tension and the pressure from the input registers, a live parameter from its holding
# registers at the address `accumctl params --modbus-map` gives. A write is refused (ILLEGAL
# FUNCTION) and changes nothing while hmi.write is off; with it on, a write is a set (read back
# over the command socket and over Modbus) and a bad value is refused (ILLEGAL DATA VALUE).
#
# Timing: the controller is ready when its command socket answers "state RUN" (the HMI listens
# before the loop starts); what the HMI shows is refreshed at 10 Hz and the event log by its
# own thread, so those reads are asked again until they show (eventually), capped at CAP_S,
# which only a hung controller reaches. Nothing waits a fixed time. mbpoll's own time-out is
# 10 s (-o 10), a cap for a hang: an answer takes milliseconds. The controller runs until the
# test ends it. The port is a free one the kernel names, and taken again if another process
# binds it first (the controller then exits: "cannot listen").
# usage: hmi.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
mkdir -p "$w"
cd "$w" || exit 1
CAP_S=60
sock=$w/h.sock
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
command -v mbpoll >/dev/null || { echo "hmi: FAIL: mbpoll missing (package mbpoll)"; exit 1; }
mb() { mbpoll -m tcp -p $port -o 10 -1 -q "$@" 127.0.0.1 2>&1; }
mbw() { mbpoll -m tcp -p $port -o 10 -q "$@" 2>&1; } # mbw ARGS... 127.0.0.1 VALUE
free_port() {
    /usr/bin/python3 -c 'import socket
s = socket.socket()
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1])'
}
# start ARGS...: the controller with the HMI on a free port, answering "state RUN".
start() {
    local try end
    for try in 1 2 3 4 5; do
        port=$(free_port)
        rm -f "$sock"
        "$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" --hmi \
            --events "$w/h-events.log" --set hmi.port="$port" "$@" --quiet 2>"$w/sim.err" &
        sim=$!
        end=$((SECONDS + CAP_S))
        until [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; do
            kill -0 $sim 2>/dev/null || break
            [ $SECONDS -ge $end ] && { echo "hmi: FAIL: no server within ${CAP_S} s"; exit 1; }
            sleep 0.05
        done
        kill -0 $sim 2>/dev/null && return 0
        wait $sim
        grep -q "cannot listen" "$w/sim.err" || break
    done
    echo "hmi: FAIL: the controller did not start:"
    sed 's/^/    /' "$w/sim.err"
    exit 1
}
# eventually PATTERN ARGS...: mb ARGS until its output matches PATTERN (grep -E), at most
# CAP_S s; the last output in $out.
eventually() {
    local pat=$1 end=$((SECONDS + CAP_S))
    shift
    while :; do
        out=$(mb "$@")
        grep -qE -- "$pat" <<<"$out" && return 0
        [ $SECONDS -ge $end ] && return 1
        sleep 0.05
    done
}
reg=$("$a" params --modbus-map | awk '$4 == "pid.kp" { print $1 + 1 }')
[ -n "$reg" ] || { echo "hmi: FAIL: pid.kp not in the map"; exit 1; }
start
eventually "^\[1\]:[[:space:]]*2$" -t 3 -r 1 -c 1 && ok || bad "state register: $out"
in_range() { # the tension and the pressure of $out
    t=$(sed -n 's/^\[5\]:[[:space:]]*//p' <<<"$out")
    p=$(sed -n 's/^\[7\]:[[:space:]]*//p' <<<"$out")
    awk -v t="$t" -v p="$p" 'BEGIN { exit !(t > 1140 && t < 1190 && p > 770 && p < 790) }'
}
end=$((SECONDS + CAP_S))
until out=$(mb -t 3:float -B -r 5 -c 2); in_range || [ $SECONDS -ge $end ]; do sleep 0.05; done
in_range && ok || bad "tension $t lbf, pressure $p psi over Modbus: $out"
eventually "0\.0022" -t 4:float -B -r "$reg" -c 1 && ok || bad "pid.kp holding register: $out"
out=$(mbw -t 4:float -B -r "$reg" 127.0.0.1 0.003)
grep -q "Illegal function" <<<"$out" && ok || bad "a write with hmi.write off: $out"
"$a" get pid.kp --socket "$sock" | grep -q "0.0022 1/psi" && ok || bad "the refused write changed pid.kp"
kill $sim; wait $sim 2>/dev/null
start --set hmi.write=on
out=$(mbw -t 4:float -B -r "$reg" 127.0.0.1 0.003)
grep -qi "fail\|illegal" <<<"$out" && bad "a write with hmi.write on: $out" || ok
"$a" get pid.kp --socket "$sock" | grep -q "0.003 1/psi" && ok || bad "the write did not set pid.kp"
eventually "0\.003" -t 4:float -B -r "$reg" -c 1 && ok || bad "pid.kp read back over Modbus: $out"
out=$(mbw -t 4:float -B -r "$reg" -- 127.0.0.1 -1)
grep -q "Illegal data value" <<<"$out" && ok || bad "an out-of-range write: $out"
end=$((SECONDS + CAP_S))
# The set's source: the HMI client's address and port.
until "$a" log --socket "$sock" | grep -q "SET pid.kp = 0.003 1/psi (HMI 127.0.0.1:[0-9]*)" ||
    [ $SECONDS -ge $end ]; do sleep 0.05; done
"$a" log --socket "$sock" | grep -q "SET pid.kp = 0.003 1/psi (HMI 127.0.0.1:[0-9]*)" && ok ||
    bad "the HMI's set is not in the event log"
kill $sim; wait $sim 2>/dev/null
echo "hmi: $pass passed, $fails failed"
[ $fails -eq 0 ]
