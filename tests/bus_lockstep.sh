#!/usr/bin/env bash
# The closed loop over the real protocol stacks, on the host, in lock-step on the synthetic
# clock (accumctl sim --bus): the controller's Modbus client reads the simulated devices over
# loopback TCP and over a pseudo-terminal (RTU), its CiA 408 master drives the simulated
# amplifier over a socketpair. What must hold:
#  - two TCP runs write byte-identical CSV logs (the lock-step makes the exchange the same);
#  - the RTU run writes the same bytes as the TCP run (the transport changes nothing the
#    controller sees);
#  - every poll was answered and the valve stayed ACTIVE;
#  - the peak tension deviation, overall and of each roll change, is within 2 % of the
#    in-process run of the same configuration, which models the same polls (a poll at the
#    plant's tick 0, then every 1/rate; the CAN set-point's 1/16384 resolution is the rest).
# Nothing here depends on the machine's speed: the time is the rig's.
# usage: bus_lockstep.sh ACCUMCTL INI WORK_DIR
set -u
a=$1
ini=$2
work=$3
rm -rf "$work"
mkdir -p "$work"
cd "$work" || exit 1
fail=0
pass=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }

run() { # run NAME [options]: the summary in NAME.out, the JSON in NAME.json, the CSV in NAME.csv
    local name=$1; shift
    "$a" sim --config "$ini" "$@" --csv "$name.csv" --summary-json "$name.json" >"$name.out" 2>&1
    local rc=$?
    sed "s/^/$name: /" "$name.out" | grep -E "buses|peak|roll change|RMS deviation|accumctl"
    return $rc
}
json() { sed -n "s/.*\"$2\": \\([-0-9.e+]*\\).*/\\1/p" "$1.json"; }
peaks() { sed -n 's/.*"roll_change_peak_lbf": \[\(.*\)\].*/\1/p' "$1.json" | tr -d ' '; }

run tcp1 --bus tcp; r1=$?
run tcp2 --bus tcp; r2=$?
run rtu --bus rtu; r3=$?
run inproc; r4=$?
check "the runs exit 0 ($r1 $r2 $r3 $r4)" '[ $r1 -eq 0 ] && [ $r2 -eq 0 ] && [ $r3 -eq 0 ] && [ $r4 -eq 0 ]'
check "the two TCP runs' CSV logs are byte-identical" 'cmp -s tcp1.csv tcp2.csv'
check "the RTU run's CSV log is the TCP run's, byte for byte" 'cmp -s tcp1.csv rtu.csv'
check "the CSV log has the whole run ($(wc -l <tcp1.csv) lines)" '[ "$(wc -l <tcp1.csv)" -gt 8000 ]'
for n in tcp1 rtu; do
    np=$(sed -n 's/.* \([0-9]*\) polls ([0-9]* ok).*/\1/p' $n.out)
    nok=$(sed -n 's/.* [0-9]* polls (\([0-9]*\) ok).*/\1/p' $n.out)
    check "$n: every poll answered (${np:-?} polls, ${nok:-?} ok)" \
        '[ -n "$np" ] && [ "$np" -gt 50000 ] && [ "$np" = "$nok" ]'
    check "$n: the valve ACTIVE at the end" 'grep -q "valve ACTIVE" $n.out'
done
within() { # within A B: |A/B - 1| <= 2 %
    awk -v a="$1" -v b="$2" 'BEGIN { r = a / b; exit !(b > 0 && r >= 0.98 && r <= 1.02) }'
}
pb=$(json tcp1 peak_dev_lbf)
pi=$(json inproc peak_dev_lbf)
echo "bus_lockstep: peak deviation over the buses $pb lbf, in process $pi lbf;" \
    "roll changes $(peaks tcp1) against $(peaks inproc) lbf;" \
    "RMS $(json tcp1 rms_dev_lbf) against $(json inproc rms_dev_lbf) lbf"
check "the peak over the buses ($pb lbf) within 2 % of the in-process run's ($pi lbf)" "within '$pb' '$pi'"
IFS=, read -r -a pkb <<<"$(peaks tcp1)"
IFS=, read -r -a pki <<<"$(peaks inproc)"
check "two roll changes each (${#pkb[@]}, ${#pki[@]})" '[ ${#pkb[@]} -eq 2 ] && [ ${#pki[@]} -eq 2 ]'
for i in 0 1; do
    check "roll change $((i + 1)): ${pkb[$i]:-?} lbf within 2 % of ${pki[$i]:-?} lbf" \
        "within '${pkb[$i]:-0}' '${pki[$i]:-0}'"
done
# The valve in p/Q over the same bus: remapped at bring-up, it closes the pressure loop in the
# plant on its own transducer, whose reading (0x6381 in TPDO1) is the loop's; its noise is a
# function of the plant's time, so the RMS is within 2 % of the in-process p/Q run's. A roll
# change's peak is within 3 %: the flow limit and the actual spool cross the bus in INT16
# increments the in-process valve does not have, and a peak set by a few milliseconds of the
# carriage sticking moves with them.
run pqtcp --bus tcp --set valve.control_mode=pq; r5=$?
run pqin --set valve.control_mode=pq; r6=$?
check "the p/Q runs exit 0 ($r5 $r6)" '[ $r5 -eq 0 ] && [ $r6 -eq 0 ]'
check "pqtcp: the valve ACTIVE at the end" 'grep -q "valve ACTIVE" pqtcp.out'
near() { awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { r = a / b; exit !(b > 0 && r >= 1 - t && r <= 1 + t) }'; }
IFS=, read -r -a pqb <<<"$(peaks pqtcp)"
IFS=, read -r -a pqi <<<"$(peaks pqin)"
rb=$(json pqtcp rms_dev_lbf)
ri=$(json pqin rms_dev_lbf)
echo "bus_lockstep: p/Q roll changes $(peaks pqtcp) over the bus against $(peaks pqin) lbf;" \
    "RMS $rb against $ri lbf"
check "p/Q RMS $rb lbf within 2 % of $ri lbf" "near '$rb' '$ri' 0.02"
for i in 0 1; do
    check "p/Q roll change $((i + 1)): ${pqb[$i]:-?} lbf within 3 % of ${pqi[$i]:-?} lbf" \
        "near '${pqb[$i]:-0}' '${pqi[$i]:-0}' 0.03"
done
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
