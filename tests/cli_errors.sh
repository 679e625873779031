#!/usr/bin/env bash
# accumctl refuses bad parameters with exit status 2 and a message that names the parameter and
# the limit; good ones run.
set -u
bin=$1
fails=0
pass=0
expect() { # expect STATUS "FRAGMENT..." -- ARGS...
    local want=$1; shift
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc
    out=$("$bin" "$@" 2>&1); rc=$?
    local ok=1
    [ "$rc" -eq "$want" ] || ok=0
    for f in "${frags[@]}"; do
        grep -qF -- "$f" <<<"$out" || ok=0
    done
    if [ $ok -eq 1 ]; then
        pass=$((pass + 1))
    else
        fails=$((fails + 1))
        echo "FAIL: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | sed 's/^/    /'
    fi
}
expect 2 "no.such" "unknown parameter" -- sim --set no.such=1
expect 2 "run needs --can IFNAME" -- run --seconds 1
expect 2 "--node 200" "1 .. 127" -- run --can vcan0 --node 200
expect 2 "--seconds 0" "0 .. 86400" -- run --can vcan0 --seconds 0
expect 2 "modbus.pressure.enabled or can.pressure.node" "must each have a device" -- run --can vcan0
expect 2 "modbus.load_cell.enabled or can.load_cell.node" -- run --can vcan0 --set can.pressure.node=11 \
    --set can.bitrate=1000000
# The CAN settings: --can and --node are settings like the others, checked with them.
expect 2 "run needs --can IFNAME or can.interface" -- run --set can.valve.node=7
expect 2 "can.valve.node 1 is also can.node" "--node sets can.valve.node" -- run --can vcan0 --node 1
expect 2 "--can a-name-longer-than-ifnamsiz" "at most 15" -- run --can a-name-longer-than-ifnamsiz
expect 2 "can.sync_period 1.5 ms" "whole multiple of loop.period 1 ms" -- run --can vcan0 --set can.sync_period=1.5ms
expect 2 "CAN bus load 99.0 %" "can.max_load 70 %" "valve node 5 RPDO1 38.0 %" -- run --can vcan0 --set can.bitrate=250000
expect 2 "CAN bus load 99.0 %" -- run --set can.interface=vcan0 --set can.bitrate=250000
expect 2 "CAN bus load 99.0 %" -- sim --set can.interface=vcan0 --set can.bitrate=250000
# Without an interface the controller is on no bus: the simulation is not refused for one.
expect 0 "peak deviation" -- sim --scenario hold --set sim.hold_time=1 --set can.bitrate=250000
# The budget printed: every frame, the total against the limit, and whether it is enforced.
expect 0 "bit rate 500000 bit/s" "SYNC every 1 ms" "valve node 5 RPDO1" "controller node 1 heartbeat" \
    "49.52 %" "limit can.max_load 70 %: within it" "CAN not in use" -- params --can-budget
expect 0 "99.04 %" "accumctl run would refuse it" -- params --can-budget --set can.bitrate=250000
expect 0 "load cell node 10 TPDO1" "SYNC every 1 ms" "CAN in use on can0" -- params --can-budget \
    --set can.interface=can0 --set can.bitrate=1000000 --set can.load_cell.node=10
expect 2 "can.sync_period 2 ms with can.load_cell.node 10" "can.sync_period = 0" -- params \
    --can-budget --set can.sync_period=2ms --set can.load_cell.node=10
expect 2 "CAN bus load 99.0 %" -- params --can-budget --set can.interface=can0 --set can.bitrate=250000
expect 2 "one of --ini, --markdown, --modbus-map and --can-budget" -- params --can-budget --modbus-map
expect 2 "params --format xml: not one of text, csv, json" -- params --modbus-map --format xml
expect 2 "params --format csv: only with --modbus-map" -- params --format csv
expect 2 "--format needs a value" -- params --modbus-map --format
expect 0 "address,register_type,name,data_type,unit,scale,access,description,legend" -- params \
    --modbus-map --format csv
expect 2 "pid.kp" "out of range" ">= 0" -- sim --set pid.kp=-1
expect 2 "sup.load_cell.min 5000 lbf must be below sup.load_cell.max 4000 lbf" -- sim --set sup.load_cell.min=5000lbf
expect 2 "sim.fault: 'explode' is not one of" "load_cell_nan" -- sim --set sim.fault=explode
# An event log whose folder cannot be made (a file stands where it would go).
notdir=$(mktemp)
expect 1 "--events $notdir/ev.log: $notdir: Not a directory" -- sim --events "$notdir/ev.log"
rm -f "$notdir"
expect 2 "p_ref" "<= 1200 psi" -- sim --set p_ref=2000
expect 2 "p_ref" "parsec" "psi" -- sim --set p_ref=780parsec
expect 2 "p_ref" "not a number" -- sim --set p_ref=lots
expect 2 "name=value" -- sim --set p_ref
expect 2 "needs a value" -- sim --set
expect 2 "unknown option" -- sim --frobnicate
expect 2 "unknown command" -- launch
expect 2 "roll-change, hold, step" -- sim --scenario sideways
expect 2 "cannot open config" "/nonexistent.ini" -- sim --config /nonexistent.ini
expect 2 "unknown preset" -- sim --preset mars
expect 0 "usage: accumctl sim" -- sim --help
expect 0 "commands:" -- --help
expect 0 "pid.kp" "t_ref" "1165.8 lbf" -- params
expect 0 "peak deviation" -- sim --scenario hold --set sim.hold_time=1
echo "$pass passed, $fails failed"
[ $fails -eq 0 ]
