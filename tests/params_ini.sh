#!/usr/bin/env bash
# The configuration as an INI file: accumctl params --ini read back by --config gives the same
# file (the defaults, and a configuration of values entered in other units); accumctl diff of
# two files (exit 0 the same, 1 different, 2 a file refused, named); accumctl dump of a running
# sim --socket is params --ini of the same configuration, and shows a set.
# usage: params_ini.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "params_ini: FAIL: $*"; }
# expect STATUS "FRAGMENT"... -- ARGS...: the exit status and each fragment in the output
expect() {
    local want=$1; shift
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc good=1
    out=$("$a" "$@" 2>&1); rc=$?
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "accumctl $* -> status $rc (want $want), output:"
        echo "$out" | sed 's/^/    /'
    fi
}
same() { # same A B WHAT: the two files are byte for byte the same
    if cmp -s "$1" "$2"; then ok; else bad "$3: $1 and $2 differ:"; diff "$1" "$2" | head -20; fi
}

# The defaults: written, read back, written again: the same file; and nothing differs.
"$a" params --ini >defaults.ini || bad "params --ini exit $?"
"$a" params --config defaults.ini --ini >defaults2.ini || bad "params --config --ini exit $?"
same defaults.ini defaults2.ini "the defaults"
expect 0 -- diff defaults.ini defaults2.ini
# The 3-level names: [modbus.load_cell] response_timeout.
grep -qx '\[modbus.load_cell\]' defaults.ini && grep -qx 'response_timeout = 0.02 s' defaults.ini &&
    ok || bad "no [modbus.load_cell] response_timeout = 0.02 s in the defaults' file"

# Values entered in other units and with more digits than %g shows, in a file and by --set.
cat >x.ini <<'EOF'
strategy = pid
t_ref = 5189.1234567891 N
[pid]
kp = 0.00314159265358979
[modbus.load_cell]
response_timeout = 33.3 ms
host = 10.1.2.3
[sensor.pressure]
max_age = 0.0123456789
EOF
sets=(--set p_ref=5.4MPa --set boost=1.23456789bar --set tension.rest_speed=0.1234567mm/s
    --set sock.path=/run/x.sock --set modbus.pressure.max=2e7Pa)
"$a" params --config x.ini "${sets[@]}" --ini >x-full.ini || bad "params --config x.ini --ini exit $?"
"$a" params --config x-full.ini --ini >x-full2.ini || bad "params --config x-full.ini exit $?"
same x-full.ini x-full2.ini "x.ini and the --set values"
# Bit for bit: each value read back is the one set (diff compares the doubles' bits).
expect 0 -- diff x-full.ini x-full2.ini
# In the display unit with the digits it takes: 33.3 ms is not 0.0333 s.
grep -qx 'response_timeout = 0.033299999999999996 s' x-full.ini && ok ||
    bad "33.3 ms written as $(grep '^response_timeout =' x-full.ini | head -1)"

# diff: what differs, by name, both values with their units; exit 1.
expect 1 "strategy: full -> pid" "p_ref: 780 psi -> 783.2037837431708 psi" \
    "modbus.load_cell.response_timeout: 0.02 s -> 0.033299999999999996 s" \
    'sock.path: "accumctl.sock" -> "/run/x.sock"' -- diff defaults.ini x-full.ini
n=$("$a" diff defaults.ini x-full.ini | wc -l)
[ "$n" -eq 11 ] && ok || bad "diff defaults.ini x-full.ini: $n lines, want 11 (the 11 values set)"
# A partial file is read over the defaults, as --config reads it.
printf '[pid]\nkp = 0.0022\n' >partial.ini
expect 0 -- diff defaults.ini partial.ini
# From standard input.
out=$("$a" params --set pid.kp=0.003 --ini | "$a" diff - defaults.ini); rc=$?
[ $rc -eq 1 ] && [ "$out" = "pid.kp: 0.003 1/psi -> 0.0022 1/psi" ] && ok ||
    bad "diff - defaults.ini: exit $rc, '$out'"
# From pipes (FIFOs are read to their end).
out=$("$a" diff <("$a" params --ini) <("$a" params --set p_ref=800 --ini)); rc=$?
[ $rc -eq 1 ] && [ "$out" = "p_ref: 780 psi -> 800 psi" ] && ok || bad "diff <(...) <(...): exit $rc, '$out'"
# Files refused, named, exit 2; nothing compared.
printf '[pid]\nkp = -1\n' >range.ini
printf '[pid]\nkp\n' >syntax.ini
printf 'p_ref_min = 900\np_ref_max = 800\n' >cross.ini
expect 2 "range.ini:2: pid.kp: -1 1/psi is out of range" -- diff defaults.ini range.ini
expect 2 "syntax.ini:2: syntax error" -- diff syntax.ini defaults.ini
expect 2 "cross.ini: p_ref_min: must be below p_ref_max" -- diff defaults.ini cross.ini
expect 2 "no-such.ini: cannot open config" -- diff defaults.ini no-such.ini
expect 2 "not a regular file" -- diff defaults.ini /dev/null
expect 2 "takes two files" -- diff defaults.ini
expect 2 "takes two files, got a third: 'c.ini'" -- diff defaults.ini x.ini c.ini
expect 2 "for one file only" -- diff - -
expect 2 "unknown option '--bogus'" -- diff --bogus defaults.ini x.ini
expect 2 "unknown preset" -- diff --preset nope defaults.ini x.ini
# The loop's period and log decimation under their own names; the names they had are still taken
# (a configuration written before), and what is written names them by their names now.
printf '[sim]\ntick = 2 ms\ncsv_decimation = 5\n' >old-names.ini
expect 0 "[loop]" "period = 0.002 s" "[log]" "decimation = 5" -- params --config old-names.ini --ini
expect 0 "loop.period" "0.0005 s" -- params --set sim.tick=0.5ms
# params --ini with another printout is refused; a text the INI reader cannot carry too.
expect 2 "one of --ini, --markdown, --modbus-map and --can-budget" -- params --ini --can-budget
expect 2 "log.events: 'a ;b' has a ';' after white space" -- params --set "log.events=a ;b" --ini

# dump: a running sim's configuration is params --ini of the same sources. sim --socket PATH
# stands for sock.path; the scenario and its length are set as parameters on both sides.
sock=$w/s.sock
run_sets=(--set sim.scenario=hold --set sim.hold_time=3600)
"$a" sim --realtime --socket "$sock" --config x.ini "${sets[@]}" "${run_sets[@]}" --quiet &
sim=$!
end=$((SECONDS + 60))
until [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; do
    if ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; then
        bad "no server answering at $sock"
        kill $sim 2>/dev/null
        echo "params_ini: $pass passed, $fails failed"
        exit 1
    fi
    sleep 0.05
done
"$a" dump --socket "$sock" >dump.ini || bad "dump exit $?"
"$a" params --config x.ini "${sets[@]}" "${run_sets[@]}" --set "sock.path=$sock" --ini >want.ini
same want.ini dump.ini "dump of the running sim"
expect 0 -- diff want.ini dump.ini
# A live set shows in the next dump, and only it.
"$a" set pid.kp 0.0042 --socket "$sock" >/dev/null || bad "set pid.kp exit $?"
"$a" dump --socket "$sock" >dump2.ini || bad "dump exit $?"
out=$("$a" diff dump.ini dump2.ini); rc=$?
[ $rc -eq 1 ] && [ "$out" = "pid.kp: 0.00314159265358979 1/psi -> 0.0042 1/psi" ] && ok ||
    bad "diff of the dumps around a set: exit $rc, '$out'"
expect 2 "dump: unexpected 'extra'" -- dump extra --socket "$sock"
kill $sim
wait $sim 2>/dev/null
expect 2 "no-such.sock" -- dump --socket "$w/no-such.sock"

echo "params_ini: $pass passed, $fails failed"
[ $fails -eq 0 ]
