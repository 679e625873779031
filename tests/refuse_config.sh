#!/usr/bin/env bash
# Values refused whole, at configuration time (the bad-input table, docs/hardening.md):
# - cfg_continuation*: an indented line after a key, which the INI parser takes for more of the
#   key's value ("safe_pressure = 600 psi" then "    1200" set 1200 psi), is refused at its line;
# - host_*: a Modbus TCP host that the client cannot connect to (empty, "a b", 256.1.1.1, a
#   host name, an IPv6 address: libmodbus's TCP client takes an IPv4 address only) is refused
#   by name, with what is allowed, on the command line and in a file;
# - value_*: every number whole and in range, choices and booleans exactly as written: trailing
#   garbage, hex, nan and inf, beyond the range, a choice by its prefix or in capitals, a
#   boolean in capitals or as 7.5, a whole number too long for any limit.
# Each answers exit 2 with a message naming the value and the limit; a good value next to each
# is taken (nothing lost).
# usage: refuse_config.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
# expect NAME STATUS "FRAGMENT"... -- ARGS...: accumctl ARGS exits STATUS, printing each fragment.
expect() {
    local name=$1 want=$2
    shift 2
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc
    out=$(timeout 300 "$a" "$@" 2>&1 </dev/null)
    rc=$?
    local good=1
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "$name: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | head -20 | sed 's/^/    /'
    fi
}
# value NAME PARAM WANT -- ARGS...: accumctl params ARGS shows PARAM = WANT.
value() {
    local name=$1 param=$2 want=$3
    shift 4
    local got
    got=$(timeout 300 "$a" params "$@" 2>/dev/null | awk -v p="$param" '$1 == p { print $2 " " $3 }')
    [ "$got" = "$want" ] && ok || bad "$name: $param is '$got', want '$want'"
}

## continuation lines
printf '[sup]\nsafe_pressure = 600 psi\n    1200\n' >cont.ini
expect cfg_continuation 2 \
    "cont.ini:3: an indented line after the key sup.safe_pressure ('1200'): the parser would take it for more of that value" \
    -- params --config cont.ini
# after a blank line and comments (the parser keeps its last key over them), with a tab
printf 'pid.kp = 0.003\n\n; a comment\n  ; an indented comment\n\t0.009\n' >cont_tab.ini
expect cfg_continuation_tab 2 "cont_tab.ini:5: an indented line after the key pid.kp ('0.009')" -- \
    params --config cont_tab.ini
# an indented key after a key is a continuation to the parser too ("tension.ki = 2" as pid.kp's)
printf 'pid.kp = 0.003\n  tension.ki = 2\n' >cont_key.ini
expect cfg_continuation_key 2 "cont_key.ini:2: an indented line after the key pid.kp ('tension.ki = 2')" -- \
    params --config cont_key.ini
# an indented section header, the same
printf 'pid.kp = 0.003\n  [sup]\nsafe_pressure = 700\n' >cont_section.ini
expect cfg_continuation_section 2 "cont_section.ini:2: an indented line after the key pid.kp ('[sup]')" -- \
    params --config cont_section.ini
# an indented first key of a section follows no key: it is a key, taken
printf '[sup]\n  safe_pressure = 700\n' >indented_first.ini
value cfg_indented_first_key sup.safe_pressure "700 psi" -- --config indented_first.ini
# the error of the first bad line wins over a later continuation
printf 'pid.kp = -1\n  0.003\n' >cont_after_error.ini
expect cfg_continuation_after_error 2 "cont_after_error.ini:1: pid.kp: -1 1/psi is out of range" -- \
    params --config cont_after_error.ini

## Modbus hosts
allowed="allowed: an IPv4 address, four numbers 0 .. 255 (e.g. 192.168.10.21)"
expect host_empty 2 "modbus.pressure.host: empty: the Modbus device's address is needed; $allowed" -- \
    params --set modbus.pressure.host=
expect host_space 2 "modbus.pressure.host: 'a b' is neither an address nor a host name (' ' is not allowed in one); $allowed" -- \
    params --set "modbus.pressure.host=a b"
expect host_octet 2 "modbus.pressure.host: '256.1.1.1' is not an IPv4 address: 256 is above 255; $allowed" -- \
    params --set modbus.pressure.host=256.1.1.1
expect host_three_parts 2 "modbus.pressure.host: '10.0.1' is not an IPv4 address: 3 parts, not 4" -- \
    params --set modbus.pressure.host=10.0.1
expect host_leading_zero 2 "modbus.pressure.host: '010.0.0.1' is not an IPv4 address: 010 has a leading zero" -- \
    params --set modbus.pressure.host=010.0.0.1
expect host_empty_label 2 "modbus.load_cell.host: 'plc..local' is neither an address nor a host name (an empty label" -- \
    params --set modbus.load_cell.host=plc..local
expect host_name 2 "modbus.load_cell.host: 'plc-1.local' is a host name: the Modbus TCP client (libmodbus modbus_new_tcp) resolves no names; $allowed" -- \
    params --set modbus.load_cell.host=plc-1.local
expect host_ipv6 2 "modbus.position.host: '::1' is an IPv6 address: the Modbus TCP client connects over IPv4 only" -- \
    params --set modbus.position.host=::1
printf '[modbus.pressure]\nhost = 256.1.1.1\n' >host.ini
expect host_in_file 2 "host.ini:2: modbus.pressure.host: '256.1.1.1' is not an IPv4 address: 256 is above 255" -- \
    params --config host.ini
value host_good modbus.pressure.host "192.168.10.21 text," -- --set modbus.pressure.host=192.168.10.21

## values taken whole
expect value_trailing_garbage 2 "sup.safe_pressure: unit 'garbage' is not a pressure unit (accepted: Pa, kPa, MPa, bar, psi)" -- \
    params --set sup.safe_pressure=780.5garbage
expect value_hex 2 "sup.safe_pressure: '0x30c' is not a decimal number" -- params --set sup.safe_pressure=0x30c
expect value_nan 2 "sup.safe_pressure: 'nan' is not a finite number" -- params --set sup.safe_pressure=nan
expect value_inf 2 "sup.safe_pressure: '-inf' is not a finite number" -- params --set sup.safe_pressure=-inf
expect value_beyond_range 2 "sup.safe_pressure: 5000.5 psi is out of range: must be <= 5000 psi (range 0 .. 5000 psi)" -- \
    params --set sup.safe_pressure=5000.5
expect value_int_hex 2 "modbus.pressure.port: '0x1f6' is not a whole number" -- params --set modbus.pressure.port=0x1f6
expect value_int_fraction 2 "modbus.pressure.port: '502.0' is not a whole number" -- params --set modbus.pressure.port=502.0
expect value_int_overflow 2 "modbus.pressure.port: '99999999999999999999' is out of range: must be <= 65535 (range 1 .. 65535)" -- \
    params --set modbus.pressure.port=99999999999999999999
expect value_enum_case 2 "sup.on_pressure: 'HOLD' is not one of: hold, ramp, disable" -- params --set sup.on_pressure=HOLD
expect value_enum_prefix 2 "sup.on_pressure: 'ra' is not one of: hold, ramp, disable" -- params --set sup.on_pressure=ra
expect value_enum_index 2 "sup.on_pressure: '1' is not one of: hold, ramp, disable" -- params --set sup.on_pressure=1
expect value_bool_number 2 "sup.auto_run: '7.5' is not a boolean (use on/off, true/false, 1/0)" -- params --set sup.auto_run=7.5
expect value_bool_case 2 "sup.auto_run: 'ON' is not a boolean (use on/off, true/false, 1/0)" -- params --set sup.auto_run=ON
expect value_bool_case_true 2 "sup.auto_run: 'True' is not a boolean" -- params --set sup.auto_run=True
printf '[sup]\nauto_run = Off\n' >bool.ini
expect value_bool_case_file 2 "bool.ini:2: sup.auto_run: 'Off' is not a boolean" -- params --config bool.ini
value value_bool_good sup.auto_run "off on|off" -- --set sup.auto_run=off
value value_good sup.safe_pressure "780.5 psi" -- --set "sup.safe_pressure=780.5 psi"

echo "refuse_config: $pass passed, $fails failed"
[ $fails -eq 0 ]
