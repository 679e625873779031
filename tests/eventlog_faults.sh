#!/bin/bash
# eventlog_faults.sh ACCUMCTL WORKDIR - faults provoked in sim runs (sim.fault at 1 s): each
# FAULT line in the event log carries its value in its signal's display unit: the pressure's in
# psi, the load cell's in lbf, a stale reading's age in ms; the valve's none.
set -u
a=$1
w=$2
rm -rf "$w" && mkdir -p "$w" && cd "$w" || exit 1
pass=0 fails=0
run() { # run FAULT: a 2 s hold with the fault from 1 s, its event log FAULT.log
    "$a" sim --scenario hold --set sim.hold_time=2 --set sim.fault="$1" --set sim.fault_at=1 \
        --events "$1.log" --quiet >"$1.out" 2>&1
}
expect() { # expect FAULT REGEX: a line of FAULT's log matches (grep -E)
    if grep -Eq "$2" "$1.log"; then
        pass=$((pass + 1))
        echo "ok $1: $(grep -E "$2" "$1.log" | head -1 | cut -d' ' -f2-)"
    else
        fails=$((fails + 1))
        echo "FAIL: $1: no line matching '$2' in:"
        sed 's/^/    /' "$1.log"
    fi
}
for f in pressure_stale pressure_range load_cell_range load_cell_stale load_cell_nan valve; do
    run $f
done
# max_age 50 ms: stale at its first tick past it
expect pressure_stale ' FAULT pressure\.stale \(value 5[0-9](\.[0-9]+)? ms\) -> hold the pressure$'
expect load_cell_stale ' FAULT load_cell\.stale \(value 1[0-9][0-9](\.[0-9]+)? ms\) -> '
# the injected out-of-range readings, 100 MPa and 100 kN
expect pressure_range ' FAULT pressure\.range \(value 14504 psi\) -> hold the pressure$'
expect load_cell_range ' FAULT load_cell\.range \(value 22481 lbf\) -> pressure-only regulation'
expect load_cell_nan ' FAULT load_cell\.nan \(value nan\) -> '
expect valve ' FAULT valve -> disable the valve$'
# no raw SI left
if grep -h ' FAULT ' ./*.log | grep -Eq 'e\+0|\(value [^)]*[0-9]\)'; then
    fails=$((fails + 1)); echo "FAIL: a FAULT value without its unit:"; grep -h ' FAULT ' ./*.log
else pass=$((pass + 1)); fi
echo "eventlog_faults: $pass passed, $fails failed"
[ $fails -eq 0 ]
