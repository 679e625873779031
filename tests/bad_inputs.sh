#!/usr/bin/env bash
# Bad inputs, tried: configuration files (missing, a directory, unreadable, a FIFO, a device,
# truncated, over-long lines, NUL bytes, garbage), command-line values of each kind, output
# files that cannot be written, identify's logs, and the command socket (malformed lines,
# clients that send nothing or hang up early). Each answers with its exit status and a message
# naming the value and the limit; nothing hangs (every call under timeout), and the server
# answers the next client. The bad-input table (docs/hardening.md) lists these cases by name.
#
# Timing: the server is ready when it answers "state RUN" (no fixed wait), and runs until the
# test ends it. Each call's `timeout` is a cap for a hang, not a measure: 300 s for accumctl
# (the slowest call, paper --out a_file, computes the figures before it finds it cannot write
# them: 3.0 s in the normal build and 20.2 s under ASan with two cores kept busy), 60 s for a
# socket client (the slowest, a python3 client, took 1.7 s with two cores busy; the idle
# client below takes its 2 s), and socat waits up to 30 s (-t 30) for the answer after its
# input ends (a set waits for the loop's tick, milliseconds). The two clients that test the
# server's 1 s for a whole line send slower than that by their own sleeps, which are minimums:
# one is silent for 2 s; one trickles "status\n" a byte every 0.4 s (2.4 s at least for the
# line), and its answer is judged on the refusal whatever part of the line came in the
# server's second.
# usage: bad_inputs.sh ACCUMCTL WORK_DIR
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
# value NAME PARAM WANT -- ARGS...: accumctl params ARGS shows PARAM = WANT (nothing lost).
value() {
    local name=$1 param=$2 want=$3
    shift 4
    local got
    got=$(timeout 300 "$a" params "$@" 2>/dev/null | awk -v p="$param" '$1 == p { print $2 " " $3 }')
    [ "$got" = "$want" ] && ok || bad "$name: $param is '$got', want '$want'"
}

## configuration files
expect cfg_missing 2 "/nonexistent/accum.ini: cannot open config: No such file or directory" -- \
    params --config /nonexistent/accum.ini
mkdir -p cfgdir.ini
expect cfg_directory 2 "cfgdir.ini: cannot read config: Is a directory" -- params --config cfgdir.ini
printf 'pid.kp = 0.003\n' >unreadable.ini
chmod 000 unreadable.ini
if [ "$(id -u)" -ne 0 ]; then
    expect cfg_unreadable 2 "unreadable.ini: cannot open config: Permission denied" -- \
        params --config "$w/unreadable.ini"
elif command -v setpriv >/dev/null && setpriv --reuid=65534 --regid=65534 --clear-groups "$a" \
    --help >/dev/null 2>&1; then
    # root reads a mode-000 file: try it as nobody.
    out=$(timeout 300 setpriv --reuid=65534 --regid=65534 --clear-groups "$a" params \
        --config "$w/unreadable.ini" 2>&1)
    rc=$?
    [ $rc -eq 2 ] && grep -qF "unreadable.ini: cannot open config: Permission denied" <<<"$out" &&
        ok || bad "cfg_unreadable: as nobody: status $rc: $out"
else
    echo "bad_inputs: SKIP cfg_unreadable: root, and no setpriv to drop to nobody"
fi
rm -f cfg.fifo
mkfifo cfg.fifo
expect cfg_fifo 2 "cfg.fifo: cannot read config: not a regular file (a FIFO)" -- \
    params --config cfg.fifo
expect cfg_device 2 "/dev/zero: cannot read config: not a regular file (a character device)" -- \
    params --config /dev/zero
printf 'pid.kp' >cut_key.ini
expect cfg_cut_in_key 2 "cut_key.ini:1: syntax error (expected [section] or name = value)" -- \
    params --config cut_key.ini
printf '[pid\nkp = 0.003\n' >cut_section.ini
expect cfg_section_no_bracket 2 "cut_section.ini:1: syntax error" -- params --config cut_section.ini
printf 'pid.kp\npid.kp = -1\n' >two_errors.ini
expect cfg_first_error_line 2 "two_errors.ini:1: syntax error" -- params --config two_errors.ini
printf 'pid.kp =\n' >empty_value.ini
expect cfg_empty_value 2 "empty_value.ini:1: pid.kp: empty value" -- params --config empty_value.ini
printf 'sim.fault =\n' >empty_enum.ini
expect cfg_empty_enum 2 "empty_enum.ini:1: sim.fault: '' is not one of: none," -- \
    params --config empty_enum.ini
printf 'pid.kp = 0.00' >cut_value.ini # cut mid-number: a valid number, taken as written
value cfg_cut_in_value pid.kp "0 1/psi" -- --config cut_value.ini
# A comment longer than the parser's line: its tail must not be read as a setting.
printf '# %s pid.kp = 0.009\n' "$(printf 'x%.0s' $(seq 197))" >long_comment.ini
expect cfg_long_comment 2 "long_comment.ini:1: line too long (at most 199 characters a line)" -- \
    params --config long_comment.ini
printf 'p_ref = 780%188s\n' '' >line199.ini
value cfg_line_199 p_ref "780 psi" -- --config line199.ini
printf 'modbus.pressure.host = %s\n' "$(printf 'a%.0s' $(seq 100))" >long_string.ini
expect cfg_long_string 2 "modbus.pressure.host: 'aaaa" "is 100 characters, at most 63" -- \
    params --config long_string.ini
printf '\0pid.kp = 0.005\n' >nul_start.ini
expect cfg_nul_byte 2 "nul_start.ini:1: a NUL byte in the line" -- params --config nul_start.ini
printf 'pid.kp = 0.005\0 junk\n' >nul_mid.ini
expect cfg_nul_mid_line 2 "nul_mid.ini:1: a NUL byte in the line" -- params --config nul_mid.ini
printf '\xde\xad\xbe\xef\x01\x02\xff = \xfe\n' >garbage.ini
expect cfg_garbage 2 "garbage.ini:1:" "unknown parameter" -- params --config garbage.ini
printf 'pid.kp = 0.004\r\n[tension]\r\nki = 3\r\n' >crlf.ini
value cfg_crlf pid.kp "0.004 1/psi" -- --config crlf.ini
value cfg_crlf_section tension.ki "3 psi/(lbf*s)" -- --config crlf.ini
printf 'pid.kp = 0.004\npid.kp = 0.005\n' >dup.ini
value cfg_duplicate_key pid.kp "0.005 1/psi" -- --config dup.ini
printf '[nosuch]\nkp = 1\n' >unknown_section.ini
expect cfg_unknown_section 2 "unknown_section.ini:2: nosuch.kp: unknown parameter" -- \
    params --config unknown_section.ini
printf 'pid.kp = 0.004;comment\n' >inline_comment.ini
expect cfg_comment_no_space 2 "pid.kp: unit ';comment' is not a" "(accepted: 1/Pa, 1/bar, 1/psi)" -- \
    params --config inline_comment.ini
: >empty.ini
value cfg_empty_file pid.kp "0.0022 1/psi" -- --config empty.ini

## command-line values
expect cli_real_huge 2 "p_ref: '1e999' is not a finite number" -- params --set p_ref=1e999
expect cli_real_nan 2 "p_ref: 'nan' is not a finite number" -- params --set p_ref=nan
expect cli_real_inf 2 "p_ref: 'inf' is not a finite number" -- params --set p_ref=inf
expect cli_real_hex 2 "p_ref: '0x10' is not a decimal number" -- params --set p_ref=0x10
expect cli_real_empty 2 "p_ref: empty value" -- params --set p_ref=
expect cli_real_negative 2 "p_ref: -780 psi is out of range: must be >= 200 psi" -- \
    params --set p_ref=-780
expect cli_can_timeouts 2 "can.valve_timeout 60 ms must be at least twice can.valve_heartbeat 50 ms" -- \
    params --set can.valve_timeout=60ms
expect cli_real_bad_unit 2 "p_ref: unit 'psix' is not a pressure unit" "psi)" -- \
    params --set p_ref=780psix
expect cli_real_tiny 2 "p_ref: '1e-400' is not a finite number" -- params --set p_ref=1e-400
expect cli_int_hex 2 "sim.csv_decimation: '0x10' is not a whole number" -- \
    params --set sim.csv_decimation=0x10
expect cli_int_exponent 2 "sim.csv_decimation: '1e3' is not a whole number" -- \
    params --set sim.csv_decimation=1e3
expect cli_int_overflow 2 "sim.csv_decimation: '99999999999999999999' is out of range: must be <= 1000000" -- \
    params --set sim.csv_decimation=99999999999999999999
expect cli_int_negative 2 "sim.csv_decimation: -1 is out of range: must be >= 1 (range 1 .. " -- \
    params --set sim.csv_decimation=-1
expect cli_bool_bad 2 "hmi.write: 'maybe' is not a boolean (use on/off, true/false, 1/0)" -- \
    params --set hmi.write=maybe
expect cli_no_name 2 "'=5': expected name=value" -- params --set =5
expect cli_missing_config_arg 2 "--config needs a value" -- params --config
expect cli_missing_preset_arg 2 "--preset needs a value" -- sim --preset
expect cli_missing_csv_arg 2 "--csv needs a value" -- sim --csv
expect cli_missing_socket_arg 2 "--socket needs a value" -- status --socket
expect cli_unknown_option_params 2 "unknown option '--frobnicate' (see accumctl params --help)" -- \
    params --frobnicate
expect cli_unknown_option_identify 2 "unknown option '--frobnicate' (see accumctl identify --help)" \
    -- identify --frobnicate x.csv
expect cli_seconds_nan 2 "--seconds nan: must be a number in 0 .. 86400" -- \
    run --can vcan0 --seconds nan
expect cli_seconds_huge 2 "--seconds 1e999: must be a number in 0 .. 86400" -- \
    run --can vcan0 --seconds 1e999
expect cli_seconds_hex 2 "--seconds 0x10: must be a number in 0 .. 86400" -- \
    run --can vcan0 --seconds 0x10
expect cli_seconds_empty 2 "--seconds : must be a number in 0 .. 86400" -- \
    run --can vcan0 --seconds ""
expect cli_seconds_garbage 2 "--seconds 5s: must be a number in 0 .. 86400" -- \
    run --can vcan0 --seconds 5s
expect cli_modbus_seconds_hex 2 "--seconds 0x10: must be a number in 0 .. 3600" -- \
    modbus-read --seconds 0x10
expect cli_node_hex 2 "--node 0x5: a CANopen node id is 1 .. 127" -- run --can vcan0 --node 0x5
expect cli_node_empty 2 "--node : a CANopen node id is 1 .. 127" -- run --can vcan0 --node ""
expect cli_loop_bad 2 "--loop both3: not one of pressure, both" -- tune --loop both3
expect cli_col_unknown 2 "--col foo=bar: unknown key (time, position, velocity" -- \
    identify --col foo=bar x.csv
expect cli_col_no_eq 2 "--col time: expected KEY=COLUMN" -- identify --col time x.csv
expect cli_socket_log_n 2 "log takes 1 argument, got 2" -- log 1 2 --socket "$w/none.sock"
expect cli_socket_line_break 2 "a line break in" -- set pid.kp $'0.003\nmode standby' \
    --socket "$w/none.sock"
expect cli_socket_too_long 2 "the command is longer than 510 characters" -- \
    set pid.kp "$(printf '1%.0s' $(seq 520))" --socket "$w/none.sock"

## output files
H=(sim --scenario hold --set sim.hold_time=1 --quiet)
# A missing folder is made (out/ in a fresh clone); one that cannot be made is named, with why.
: >a_file
expect out_csv_no_dir 0 -- "${H[@]}" --csv new_csv/dir/x.csv
[ -s new_csv/dir/x.csv ] && ok || bad "out_csv_no_dir: new_csv/dir/x.csv not written"
expect out_csv_dir_blocked 1 "--csv a_file/dir/x.csv: a_file/dir: cannot create: Not a directory" \
    -- "${H[@]}" --csv a_file/dir/x.csv
expect out_csv_is_dir 1 "cfgdir.ini: cannot write CSV: Is a directory" -- "${H[@]}" --csv cfgdir.ini
expect out_json_no_dir 0 -- "${H[@]}" --summary-json new_json/dir/x.json
[ -s new_json/dir/x.json ] && ok || bad "out_json_no_dir: new_json/dir/x.json not written"
expect out_json_dir_blocked 1 "--summary-json a_file/x.json: a_file: Not a directory" -- \
    "${H[@]}" --summary-json a_file/x.json
expect out_json_is_dir 1 "--summary-json cfgdir.ini: cannot write: Is a directory" -- \
    "${H[@]}" --summary-json cfgdir.ini
expect out_plot_is_dir 1 "--plot cfgdir.ini: cannot write: Is a directory" -- \
    "${H[@]}" --plot cfgdir.ini
expect out_plot_quote 2 "it's.png: a path with a ' cannot be plotted" -- "${H[@]}" --plot "it's.png"
[ ! -e "it's.png.csv" ] && ok || bad "out_plot_quote: a CSV was written for the refused plot"
expect out_plot_no_dir 0 -- "${H[@]}" --plot new_plot/dir/x.png
[ -s new_plot/dir/x.png ] && ok || bad "out_plot_no_dir: new_plot/dir/x.png not written"
expect out_events_is_dir 1 "event log cfgdir.ini: Is a directory" -- "${H[@]}" --events cfgdir.ini
expect out_events_no_dir 0 -- "${H[@]}" --events new_events/dir/ev.log
[ -e new_events/dir/ev.log ] && ok || bad "out_events_no_dir: new_events/dir/ev.log not made"
expect out_events_dir_blocked 1 "--events a_file/ev.log: a_file: Not a directory" -- \
    "${H[@]}" --events a_file/ev.log
expect out_run_csv_dir_blocked 1 "--csv a_file/run.csv: a_file: Not a directory" -- \
    run --can vcan0 --set modbus.pressure.enabled=on --set modbus.load_cell.enabled=on \
    --csv a_file/run.csv
expect out_paper_not_dir 1 "a_file: Not a directory" -- paper --out a_file
expect out_paper_dir_blocked 1 "a_file/dir/p: cannot create a_file/dir: Not a directory" -- \
    paper --out a_file/dir/p

## identify's logs
expect id_missing 2 "/nonexistent.csv: cannot open log: No such file or directory" -- \
    identify /nonexistent.csv
: >empty.csv
expect id_empty 2 "empty.csv: empty file (expected a header row)" -- identify empty.csv
expect id_directory 2 "cfgdir.ini: cannot read log: Is a directory" -- identify cfgdir.ini
"$a" sim --scenario hold --set sim.hold_time=2 --set sim.csv_decimation=1 --csv full.csv --quiet
# Cut in the middle of a line's third field (a cut elsewhere could leave all its fields).
{ head -n 200 full.csv; sed -n 201p full.csv | cut -d, -f1-3 | head -c -3; } >cut.csv
line=$(wc -l <cut.csv)
expect id_truncated 2 "cut.csv:$((line + 1)): " "fields, the position column is number 18" -- \
    identify cut.csv
# (No NUL bytes: a NUL is refused as such, "a NUL byte in the header", before the columns.)
head -c 400 /dev/urandom | tr -d '\n\000' >garbage.csv
expect id_garbage 2 "garbage.csv: no time column 'time_s' in the header" -- identify garbage.csv
printf 'time_s\n' >header_only.csv
expect id_header_only 2 "header_only.csv: no position column 'x_meas_in' in the header" -- \
    identify header_only.csv

## the command socket
command -v socat >/dev/null || { echo "bad_inputs: FAIL: socat missing (package socat)"; exit 1; }
sock=$w/b.sock
rm -f "$sock"
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" \
    --events "$w/ev.log" --quiet >"$w/sim.out" 2>&1 &
sim=$!
end=$((SECONDS + 60))
until [ -S "$sock" ] && timeout 60 "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"
do
    if ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; then
        echo "bad_inputs: FAIL: no server answering at $sock"
        cat "$w/sim.out"
        kill $sim 2>/dev/null
        exit 1
    fi
    sleep 0.05
done
# raw NAME "FRAGMENT" TEXT: TEXT sent as it is (with its newline or without); the answer has
# FRAGMENT.
raw() {
    local out
    out=$(printf '%s' "$3" | timeout 60 socat -t 30 - "UNIX-CONNECT:$sock" 2>&1)
    grep -qF -- "$2" <<<"$out" && ok || { bad "$1: answer:"; echo "$out" | sed 's/^/    /'; }
}
getp() { timeout 60 "$a" get "$1" --socket "$sock" 2>&1 | head -1; }
alive() { # the server still answers
    local out
    out=$(timeout 60 "$a" status --socket "$sock" 2>&1)
    grep -q "^state RUN" <<<"$out" && ok || { bad "$1: the server no longer answers: $out"; }
}
raw sock_empty_line "error: empty command" $'\n'
# A NUL byte would end the command early ("set pid.kp 0.00" of "set pid.kp 0.00\0" "3"): refused.
out=$(printf 'set pid.kp 0.00\0003\n' | timeout 60 socat -t 30 - "UNIX-CONNECT:$sock" 2>&1)
grep -qF "error: a NUL byte in the command" <<<"$out" && ok ||
    { bad "sock_nul_byte: answer:"; echo "$out" | sed 's/^/    /'; }
raw sock_blank_line "error: empty command" $'   \t \n'
raw sock_unknown "error: unknown command 'frobnicate' (status, get, set, ack, mode, log, dump, recipe)" \
    $'frobnicate\n'
raw sock_long_command "error: command 'xxxx" "$(printf 'x%.0s' $(seq 40))"$'\n'
raw sock_long_name "is longer than 127 characters" "get $(printf 'x%.0s' $(seq 300))"$'\n'
raw sock_set_no_value "error: usage: set NAME VALUE" $'set pid.kp\n'
raw sock_set_restart_only "error: plant.leakage is restart-only" $'set plant.leakage 0.01\n'
raw sock_set_out_of_range "error: pid.kp: 5 1/psi is out of range: must be <= 0.1 1/psi" \
    $'set pid.kp 5\n'
raw sock_get_unknown "error: get nosuch: unknown parameter" $'get nosuch\n'
raw sock_get_no_name "error: get (no name): unknown parameter" $'get\n'
raw sock_mode_bad "error: mode sideways: must be run or standby" $'mode sideways\n'
raw sock_mode_none "error: mode (none): must be run or standby" $'mode\n'
raw sock_log_word "error: log abc: N must be a whole number 1 .. 64" $'log abc\n'
raw sock_log_zero "error: log 0: N must be a whole number 1 .. 64" $'log 0\n'
raw sock_log_negative "error: log -3: N must be a whole number 1 .. 64" $'log -3\n'
raw sock_extra_word "error: get: unexpected 'extra'" $'get pid.kp extra\n'
# A value longer than the server's word is refused, not cut to 0.
raw sock_long_value "longer than 127 characters" "set pid.kp 0.$(printf '0%.0s' $(seq 140))3"$'\n'
raw sock_long_value_kept "pid.kp = 0.0022 1/psi" $'get pid.kp\n'
# A unit after a space is kept: 5 kN, not 5 lbf.
raw sock_value_with_space "ok t_ref = 1124.04 lbf" $'set t_ref 5 kN\n'
# A line longer than the server reads: refused whole, not its first 511 characters run.
raw sock_line_too_long "error: command longer than 510 characters" \
    "set pid.kp 0.003$(printf ' %.0s' $(seq 600))junk"$'\n'
raw sock_line_too_long_kept "pid.kp = 0.0022 1/psi" $'get pid.kp\n'
# A line without its newline (the client hung up mid-line) is not run.
raw sock_no_newline "error: incomplete command (no newline): 'set pid.kp 0.00'" 'set pid.kp 0.00'
raw sock_no_newline_kept "pid.kp = 0.0022 1/psi" $'get pid.kp\n'
# Clients that connect and send nothing: hang up at once, or stay silent past the server's 1 s.
timeout 60 socat -u /dev/null "UNIX-CONNECT:$sock" >/dev/null 2>&1
alive sock_hangup_silent
out=$( (sleep 2) | timeout 60 socat -t 30 - "UNIX-CONNECT:$sock" 2>&1)
grep -qF "error: empty command" <<<"$out" && ok || bad "sock_idle_client: answer: $out"
alive sock_idle_client_next
# A client that trickles "status\n" a byte every 0.4 s: the line must come whole within the
# server's 1 s (not 1 s a read, which let one client hold the server for minutes).
out=$(timeout 60 /usr/bin/python3 -c 'import socket, sys, time
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
try:
    for b in b"status\n":
        s.send(bytes([b]))
        time.sleep(0.4)
except OSError:
    pass
print(s.recv(4096).decode(errors="replace"))' "$sock" 2>&1)
grep -qF "error: incomplete command (no newline): 's" <<<"$out" && ok ||
    bad "sock_trickle: answer: $out"
alive sock_trickle_next
# A client that sends a command and hangs up before the answer: the controller must live on.
# (close() without shutdown(), the line without its newline: the server reads on to the
# hang-up, and its answer always meets a closed socket. socat shuts its side down first, and
# the answer can slip in before its close.)
command -v python3 >/dev/null || { echo "bad_inputs: FAIL: python3 missing"; kill $sim; exit 1; }
for text in status 'log 64'; do
    timeout 60 python3 -c 'import socket, sys
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
s.sendall(sys.argv[2].encode())
s.close()' "$sock" "$text"
done
# The server reads those two, connected first, no later than the next client: once it answers
# that one, it has answered them.
alive sock_hangup_before_answer_next
if kill -0 $sim 2>/dev/null; then ok; else
    wait $sim
    bad "sock_hangup_before_answer: the controller died (status $?): $(cat "$w/sim.out")"
fi
kill $sim 2>/dev/null
wait $sim 2>/dev/null

echo "bad_inputs: $pass passed, $fails failed"
[ $fails -eq 0 ]
