#!/usr/bin/env bash
# modbus_hostile.sh ACCUMCTL [HOSTILE_PY] - `accumctl modbus-read` against a Modbus TCP server
# that answers every request with one defect (tests/mb_hostile.py): another device's unit id
# (a gateway's reply for another device), protocol id 0x0100, an MBAP length 50 too long,
# another transaction id, the wrong function code, a byte count too long, an exception, a float
# of 3e38 bar. None of them may read as a good value: the signal is not ok, its line names the
# fault, the bus's counts name it under its own counter and count it as no other, and
# modbus-read exits 1. A healthy server first, so a failure is the defect's, not the harness's.
#
# Bounded: each server exits after 2000 requests or 20 s, and is killed when its read is done;
# each read lasts 1 s (two rounds). Ports are the kernel's choice, named by the server.
set -u
accumctl=$1
hostile=${2:-$(dirname "$0")/mb_hostile.py}
w=$(mktemp -d)
pid=
trap '[ -n "$pid" ] && kill $pid 2>/dev/null; rm -rf "$w"' EXIT
fail=0
pass=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }

# read_with DEFECT: starts the server, reads it for 1 s into $w/out, sets rc.
read_with() {
    /usr/bin/python3 "$hostile" "$1" --requests 2000 --seconds 20 >"$w/srv" 2>&1 &
    pid=$!
    local i port=
    for i in $(seq 100); do
        port=$(sed -n 's/^port \([0-9]*\)$/\1/p' "$w/srv")
        [ -n "$port" ] && break
        sleep 0.05
    done
    if [ -z "$port" ]; then
        echo "FAIL: $1: the server named no port:"
        sed 's/^/    /' "$w/srv"
        exit 1
    fi
    # The Keller map (float32, high word first, bar, at 2), on TCP; a short reconnect wait, for
    # the defects that rebuild the connection.
    printf '[modbus.pressure]\nenabled = on\ndevice = keller-30x\nbus = tcp\nport = %s\n' \
        "$port" >"$w/read.ini"
    printf 'response_timeout = 0.2\nreconnect = 0.05\n' >>"$w/read.ini"
    "$accumctl" modbus-read --config "$w/read.ini" --seconds 1 >"$w/out" 2>&1
    rc=$?
    kill $pid 2>/dev/null
    wait $pid 2>/dev/null
    pid=
}
# count NAME: the bus's counter NAME in $w/out
count() { sed -n "s/.*[:,] $1 \([0-9]*\)[,( ].*/\1/p" "$w/out" | tail -1; }
last() { grep '^  pressure' "$w/out" | tail -1; }

read_with none
check "none: a healthy server reads ok, 780 psi (exit $rc: $(last))" \
    '[ $rc -eq 0 ] && last | grep -q " 780\.0[0-9]* psi *ok "'

counters="timeouts|exceptions|bad unit id|bad protocol id|bad length|bad function|bad byte count"
counters="$counters|bad transaction id|crc|io|not a number|out of range|status bad"
# defect  the fault named on the signal's line  its counter
while IFS=';' read -r defect why counter; do
    read_with "$defect"
    line=$(last)
    n=$(count "$counter")
    check "$defect: not ok, exit 1 (exit $rc: $line)" '[ $rc -eq 1 ] && ! echo "$line" | grep -q " ok "'
    check "$defect: the line names '$why' ($line)" 'echo "$line" | grep -qF "($why)"'
    check "$defect: counted as $counter (${n:-none})" '[ "${n:-0}" -gt 0 ]'
    others=
    IFS='|' read -ra names <<<"$counters"
    for c in "${names[@]}"; do
        [ "$c" = "$counter" ] && continue
        k=$(count "$c")
        [ "${k:-0}" -ne 0 ] && others="$others $c=$k"
    done
    check "$defect: and under no other counter (${others:-none})" '[ -z "$others" ]'
    if [ $fail -gt 0 ] && [ -z "${shown:-}" ]; then
        shown=1
        sed 's/^/    /' "$w/out" | tail -4
    fi
done <<'EOF'
unit;bad unit id;bad unit id
protocol;bad protocol id;bad protocol id
length;bad length;bad length
tid;bad transaction id;bad transaction id
function;bad function;bad function
bytecount;bad byte count;bad byte count
exception:2;exception 2 illegal data address;exceptions
float3e38;out of range;out of range
EOF
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
