#!/usr/bin/env bash
# The device simulator over the real protocol: accumctl's Modbus backend reads the simulated
# pressure transmitter (Keller map), load-cell amplifier (Laumas map) and exit reference; mbpoll,
# a Modbus master not written here, reads the simulated pressure; a silent spell injected in the
# simulator is counted as timeouts and recovered from.
set -u
accumctl=$1
devsim=$2
port=$((25000 + $$ % 10000))
cfg=$(mktemp)
trap 'rm -f "$cfg"; kill $pid 2>/dev/null' EXIT
cat >"$cfg" <<INI
[modbus.pressure]
enabled = on
device = keller-30x
bus = tcp
port = $port
[modbus.load_cell]
enabled = on
device = laumas-tlu
port = $port
scale = 0.1
[modbus.v_e_ref]
enabled = on
port = $port
INI
fail=0
pass=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }

"$devsim" --config "$cfg" --port "$port" --seconds 6 --fault silent@3-3.6 >/dev/null &
pid=$!
for _ in $(seq 50); do (exec 3<>/dev/tcp/127.0.0.1/$port) 2>/dev/null && break; sleep 0.1; done

out=$("$accumctl" modbus-read --config "$cfg" --seconds 1); rc=$?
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

# Through the silent spell (3.0-3.6 s of the simulator's time): timeouts, then fresh again.
out=$("$accumctl" modbus-read --config "$cfg" --seconds 2); rc=$?
to=$(echo "$out" | sed -n 's/.*timeouts \([0-9]*\),.*/\1/p')
echo "$out" | tail -1
check "the silent spell gave timeouts ($to)" '[ "${to:-0}" -gt 0 ]'
check "and the signals recovered (exit $rc)" '[ $rc -eq 0 ]'
wait $pid
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
