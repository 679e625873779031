#!/usr/bin/env bash
# The device simulator over the real protocol: accumctl's Modbus backend reads the simulated
# pressure transmitter (Keller map), load-cell amplifier (Laumas map) and exit reference; mbpoll,
# a Modbus master not written here, reads the simulated pressure; a silent spell injected in the
# simulator is counted as timeouts and recovered from.
#
# Nothing here is placed by the machine's speed. The simulator serves on a free port it names
# (--port 0). The silent spell is the test's: --fault silent@signal, on at SIGUSR1 and off at
# SIGUSR2, each sent when the step before it is seen (the reader's first round; the simulator's
# "fault silent on"; a round of the reader with a value 500 ms old, the silence seen). Every wait
# is for a condition, with a cap (CAP_S) that only a hung process reaches. The one margin: the
# reader runs READ_S seconds (two rounds a second) and judges freshness on its last round, so
# the rounds after the fault's end are the time it has to recover; the test asserts that at
# least MIN_ROUNDS_AFTER of them came (a reader too slow for that fails here, named, instead of
# judging recovery too early). Recovery takes the request in flight at the fault's end (at
# most one response timeout, 0.1 s) and one poll; MIN_ROUNDS_AFTER is 6 rounds, 3 s.
# Measured, the fault's end came after at most 3 of the 20 rounds (80 runs in the normal
# build, quiet and with one core kept busy; 5 under TSan with one busy), leaving 17.
# The reader's response timeout is 0.1 s and its reconnect wait 0.05 s (the defaults are 20 ms
# and 1 s). With the defaults, on a machine busy with other work, the simulator's answer came
# later than 20 ms now and then (3 runs in 30, each once): a timeout, and the late answer
# arrives during the next request (it carries the earlier transaction id, and is dropped while
# the backend waits on for its own). A response timeout of 0.1 s keeps a busy machine's late
# answers inside the timeout, so the rounds stay within the 500 ms that modbus-read calls
# fresh; the reconnect wait bounds a dropped connection's cost the same way.
set -u
accumctl=$1
devsim=$2
READ_S=10
MIN_ROUNDS_AFTER=6
CAP_S=60
w=$(mktemp -d)
pid=
rd=
trap 'kill $pid $rd 2>/dev/null; rm -rf "$w"' EXIT
fail=0
pass=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }
# wait_for WHAT COMMAND: until COMMAND succeeds, at most CAP_S s; 1 (named) if it never does.
wait_for() {
    local end=$((SECONDS + CAP_S))
    until eval "$2"; do
        if [ $SECONDS -ge $end ]; then
            echo "FAIL: no $1 within ${CAP_S} s" >&2
            return 1
        fi
        sleep 0.05
    done
}
# The configuration of the three signals on PORT, with the reader's timing for a loaded
# machine (see above).
mkcfg() {
    local s
    for s in pressure load_cell v_e_ref; do
        printf '[modbus.%s]\n' "$s"
        case $s in # the device preset first: later keys override it
        pressure) printf 'device = keller-30x\nbus = tcp\n' ;;
        load_cell) printf 'device = laumas-tlu\nscale = 0.1\n' ;;
        esac
        printf 'enabled = on\nport = %s\nresponse_timeout = 0.1\nreconnect = 0.05\n' "$1"
    done
}
mkcfg 1502 >"$w/devsim.ini"
# The reads check the rest pressure, which the breakaway probe walks away from in the run's
# first seconds.
printf '[comp]\nprobe = off\n' >>"$w/devsim.ini"
rounds() { # the rounds of modbus-read in FILE so far (each ends with an empty line)
    local n
    n=$(grep -c '^$' "$1" 2>/dev/null)
    echo "${n:-0}"
}
# devsim_port FILE: the port the simulator names on its start-up line in FILE (matched whole:
# it may be mid-write). Each simulator has a file of its own: a `>FILE &` truncates FILE in the
# background, so a file reused could still show the last one's line.
devsim_port() {
    wait_for "port from the simulator" \
        "grep -q 'signals on 127.0.0.1:[0-9]*, the plant' '$1'" || return 1
    sed -n 's/.*signals on 127.0.0.1:\([0-9]*\), the plant.*/\1/p' "$1"
}
bail() {
    echo "FAIL: $1"
    cat "$w"/devsim*.out | sed 's/^/    /'
    echo "$pass passed, $((fail + 1)) failed"
    exit 1
}

# The fault's forms: a bad one is refused; a window of the simulator's time (KIND@T0-T1) that
# covers the whole run leaves the reader nothing fresh.
"$devsim" --fault silent@sometimes >/dev/null 2>"$w/err"; rc=$?
check "--fault silent@sometimes refused (exit $rc)" \
    '[ $rc -eq 2 ] && grep -q "expected KIND@T0-T1 or KIND@signal" "$w/err"'
# Lock-step steps the plant one tick per SYNC: a longer SYNC period is refused, named, before
# any interface is opened.
"$devsim" --can vcan0 --lockstep --set can.sync_period=2ms >/dev/null 2>"$w/err"; rc=$?
check "--lockstep with can.sync_period 2 ms refused (exit $rc)" \
    '[ $rc -eq 2 ] && grep -q "needs can.sync_period 0 (a SYNC every tick), not 2 ms" "$w/err"'
"$devsim" --config "$w/devsim.ini" --port 0 --seconds 3600 --fault silent@0-3600 \
    >"$w/devsim-window.out" &
pid=$!
port=$(devsim_port "$w/devsim-window.out") || bail "the simulator did not start"
mkcfg "$port" >"$w/read.ini"
out=$("$accumctl" modbus-read --config "$w/read.ini" --seconds 1); rc=$?
to=$(echo "$out" | sed -n 's/.*timeouts \([0-9]*\),.*/\1/p')
check "silent@0-3600: timeouts ($to) and nothing fresh (exit $rc)" \
    '[ "${to:-0}" -gt 0 ] && [ $rc -eq 1 ]'
kill $pid; wait $pid

"$devsim" --config "$w/devsim.ini" --port 0 --seconds 3600 --fault silent@signal \
    >"$w/devsim.out" &
pid=$!
port=$(devsim_port "$w/devsim.out") || bail "the simulator did not start"
mkcfg "$port" >"$w/read.ini"
echo "accum_devsim on port $port"

out=$("$accumctl" modbus-read --config "$w/read.ini" --seconds 1); rc=$?
echo "$out" | tail -5
check "modbus-read exits 0 on healthy devices" '[ $rc -eq 0 ]'
p=$(echo "$out" | awk '$1 == "pressure" { v = $2 } END { print v }')
t=$(echo "$out" | awk '$1 == "load_cell" { v = $2 } END { print v }')
check "pressure near 780 psi ($p)" "awk -v v=$p 'BEGIN { exit !(v > 775 && v < 785) }'"
check "load cell near 1165.8 lbf ($t)" "awk -v v=$t 'BEGIN { exit !(v > 1150 && v < 1180) }'"

mb=$(mbpoll -m tcp -p "$port" -a 1 -r 3 -c 1 -t 4:float -B -1 127.0.0.1 2>&1)
bar=$(echo "$mb" | awk -F'\t' '/^\[3\]/ { print $2 }')
echo "mbpoll: [3] = $bar bar"
check "mbpoll reads the simulated pressure, ~53.8 bar ($bar)" \
    "awk -v v=$bar 'BEGIN { exit !(v > 53.4 && v < 54.2) }'"

# The silent spell, while the reader runs: on after its first round, off once it has seen it.
"$accumctl" modbus-read --config "$w/read.ini" --seconds $READ_S >"$w/read.out" &
rd=$!
wait_for "first round of the reader" '[ "$(rounds "$w/read.out")" -ge 1 ]' ||
    bail "the reader printed no round"
kill -USR1 $pid
wait_for "'fault silent on' from the simulator" 'grep -q "fault silent on" "$w/devsim.out"' ||
    bail "the simulator did not turn the fault on"
# A round with a value at least 500 ms old: the reader has seen the silence.
wait_for "stale value in the reader's rounds" \
    "awk '/ age / && \$(NF - 1) + 0 >= 500 { f = 1 } END { exit !f }' \"$w/read.out\"" ||
    bail "the reader never saw the silence"
kill -USR2 $pid
wait_for "'fault silent off' from the simulator" 'grep -q "fault silent off" "$w/devsim.out"' ||
    bail "the simulator did not turn the fault off"
r_off=$(rounds "$w/read.out")
wait $rd
rc=$?
rd=
r_all=$(rounds "$w/read.out")
out=$(cat "$w/read.out")
to=$(echo "$out" | sed -n 's/.*timeouts \([0-9]*\),.*/\1/p')
echo "$out" | tail -1
echo "the fault ended after round $r_off of $r_all"
check "the reader ran $MIN_ROUNDS_AFTER rounds or more after the fault's end ($((r_all - r_off)))" \
    '[ $((r_all - r_off)) -ge $MIN_ROUNDS_AFTER ]'
check "the silent spell gave timeouts ($to)" '[ "${to:-0}" -gt 0 ]'
check "and the signals recovered (exit $rc)" '[ $rc -eq 0 ]'
kill $pid
wait $pid
pid=
if [ $fail -gt 0 ]; then
    echo "the reader's last rounds:"
    tail -16 "$w/read.out" | sed 's/^/    /'
    echo "the simulator:"
    sed 's/^/    /' "$w/devsim.out"
fi
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
