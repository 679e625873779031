#!/usr/bin/env bash
# The CAN backend on a real kernel CAN stack: Debian's own kernel booted under qemu (this
# machine's kernel has no CAN), vcan inside, and in it the SocketCAN valve backend against the
# valve simulator: bring-up, a few hundred ticks with a moving set-point, an injected heartbeat
# loss and an EMCY; candump captures the traffic and the guest checks it frame by frame (COB-IDs,
# lengths, the NMT and SDO frames, the control words D -> H -> M in order).
# Never a silent skip: if the kernel cannot be had or qemu cannot start, this fails and says so.
# Then a bus-off error frame through the backend's error filter; the device simulator's valve;
# the closed loop over the real protocols (accumctl run: Modbus TCP sensors, the valve on vcan,
# against accum_devsim --can --lockstep, two short roll changes); kill -9 of accumctl run,
# after which the valve must reach its fail-safe and the event log be intact; a closed loop with
# the valve in p/Q and the load cell and the transmitter as CiA 404 sensors on vcan, captured
# and checked frame by frame (the p/Q bring-up with its PDO remapping, the sensors' bring-up,
# TPDOs and heartbeats); and a load cell's lost heartbeat, its fault and the supervisor's
# disable seen in the event log and on the wire; and accumctl run's threads with rt.policy fifo
# and rt.cpu 1: only the loop SCHED_FIFO, on CPU 1, the other threads SCHED_OTHER on CPU 0.
# What is asserted is what only a kernel shows, as outcomes: the frames, the faults, the valve
# up through the closed loop and the run finished, the fail-safe. The closed loop's tension
# figure is printed, not asserted: on an emulated CPU the loop's timing is the emulator's, and
# the comparison with the in-process run is bus_lockstep's, on the synthetic clock.
# Every wait is for a condition (a line in a log), with a cap that holds when the emulated CPU
# runs three times slower than it does on a quiet 2-core machine; no step is placed by a fixed
# sleep.
# usage: qemu_can.sh TOOLS_DIR WORK_DIR ACCUMCTL
set -u
tools=$1
work=$2
accumctl=$3
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$work"
cd "$work" || exit 1
fail() { echo "qemu_can: FAIL: $*"; exit 1; }
command -v qemu-system-x86_64 >/dev/null || fail "qemu-system-x86_64 missing (package qemu-system-x86)"
[ -x /bin/busybox ] || fail "/bin/busybox missing (package busybox-static)"
# Debian's kernel: the one linux-image-amd64 points at, downloaded, not installed.
kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ { print $2; exit }')
[ -n "$kpkg" ] || fail "cannot find Debian's kernel package (apt-get update first?)"
if ! ls ${kpkg}_*.deb >/dev/null 2>&1; then
    apt-get download "$kpkg" >/dev/null 2>&1 || fail "apt-get download $kpkg failed"
fi
if ! ls can-utils_*.deb >/dev/null 2>&1; then
    apt-get download can-utils >/dev/null 2>&1 || fail "apt-get download can-utils failed"
fi
rm -rf k cu root
dpkg -x ${kpkg}_*.deb k || fail "cannot unpack $kpkg"
dpkg -x can-utils_*.deb cu || fail "cannot unpack can-utils"
kver=${kpkg#linux-image-}
kern=k/boot/vmlinuz-$kver
mods=k/lib/modules/$kver/kernel
mkdir -p root/bin root/m root/proc root/sys root/tmp root/dev
cp /bin/busybox root/bin/
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
    [ -f "$mods/$m" ] || fail "module $m not in $kpkg"
    cp "$mods/$m" root/m/
done
cp cu/usr/bin/candump cu/usr/bin/cansend root/bin/
for b in can_vm_test can_valvesim accum_devsim qemu_exit; do cp "$tools/$b" root/bin/ || fail "no $tools/$b"; done
cp "$accumctl" root/bin/ || fail "no $accumctl"
# The closed loop's configuration: bus_lockstep's (every signal on Modbus at a rate a real bus
# manages, the pressure loop's gains for a polled pressure, two short roll changes), on the
# simulator's port, with a response timeout and a reconnect for the emulated CPU (its hiccups
# pass 20 ms now and then), and the loop's timing rules relaxed for it: the emulated CPU breaks
# them now and then (a cycle late, a poll 30 ms late), which would put the supervisor in its
# safe state, not what this run is for (test_runner and test_supervisor test them); and
# SCHED_FIFO on an emulated CPU buys nothing and can starve the I/O threads.
{
    cat "$here/bus_lockstep.ini" || fail "no bus_lockstep.ini in $here"
    for sig in load_cell pressure position v_p v_e v_p_ref v_e_ref; do
        printf '[modbus.%s]\nport = 1502\nresponse_timeout = 0.1\nreconnect = 0.05\n' "$sig"
    done
    printf '[rt]\noverrun_count = 0\noverrun_periods = 0\npolicy = other\n'
    # A stall of the emulator is a heartbeat loss to the protocol: 3 s each way here.
    printf '[can]\nvalve_timeout = 3s\nconsumer_timeout = 3s\n'
} >root/cl.ini
# The closed loop in p/Q with both sensors on CAN: bus_lockstep_can's wiring (the load cell and
# the transmitter as CiA 404 nodes 10 and 11, the position and the line speeds on Modbus), the
# valve in p/Q, the bus at 1 Mbit/s (the valve's 6-byte PDOs and the two sensors' TPDOs every
# tick are 100 % of the default 500 kbit/s, half of 1 Mbit/s), and the same allowances for the
# emulated CPU as above: a stall is a heartbeat loss to the sensors' masters too, and a sensor
# stale after 300 unanswered SYNCs, the load cell's 0.3 s of age (the default, 2, is a TPDO
# three ticks late, which the emulated CPU is now and then).
{
    cat "$here/bus_lockstep_can.ini" || fail "no bus_lockstep_can.ini in $here"
    printf '[valve]\ncontrol_mode = pq\n'
    for sig in position v_p v_e v_p_ref v_e_ref; do
        printf '[modbus.%s]\nport = 1502\nresponse_timeout = 0.1\nreconnect = 0.05\n' "$sig"
    done
    printf '[rt]\noverrun_count = 0\noverrun_periods = 0\npolicy = other\n'
    # In p/Q the loop's pressure is the valve's TPDO1, which in lock-step comes with the
    # simulator's plant step: on the emulated CPU it stalls past 0.1 s now and then.
    printf '[sensor.pressure]\nmax_age = 0.3\n'
    printf '[can]\nbitrate = 1000000\nvalve_timeout = 3s\nconsumer_timeout = 3s\nsensor_timeout = 3s\nsensor_stale = 300\n'
} >root/cl_pq.ini
# The bus-load budget accepts it (accumctl run --can would refuse it otherwise, but the reason
# is clearer here, before the boot).
budget=$("$accumctl" params --config root/cl_pq.ini --set can.interface=vcan0 --can-budget 2>&1) ||
    fail "the p/Q configuration's CAN budget: $budget"
echo "$budget" | grep -q "limit can.max_load .*: within it" || fail "the p/Q configuration's CAN budget: $budget"
echo "qemu_can: p/Q CAN budget: $(echo "$budget" | grep '^total')"
# The shared libraries and the loader the dynamic binaries need.
for b in root/bin/candump root/bin/cansend root/bin/can_vm_test root/bin/can_valvesim root/bin/accum_devsim root/bin/accumctl; do
    ldd "$b" | awk '/=>/ { print $3 } /ld-linux/ { print $1 }' | while read -r lib; do
        [ -f "$lib" ] && mkdir -p "root$(dirname "$lib")" && cp -L "$lib" "root$lib"
    done
done
cat >root/init <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev 2>/dev/console || mknod /dev/null c 1 3
for m in can can-raw can-dev vcan; do insmod /m/$m.ko || echo "insmod $m failed"; done
ip link add dev vcan0 type vcan && ip link set vcan0 up || echo "no vcan0"
ip link set lo up
# wait_for FILE PATTERN SECONDS: 0 as soon as PATTERN is in FILE, 1 after SECONDS without it.
wait_for() {
    n=0
    while [ $n -lt $(($3 * 10)) ]; do
        grep -q "$2" "$1" 2>/dev/null && return 0
        sleep 0.1
        n=$((n + 1))
    done
    echo "WAIT: '$2' not in $1 after $3 s"
    return 1
}
up() { cut -d' ' -f1 /proc/uptime; }
# The heartbeat timeouts can_vm_test's master uses: the valve's consumer timeout and ours for the
# valve's heartbeat, in ms. accumctl run's defaults (600 and 400) are what the protocol needs on
# a real box; an emulated CPU under load stalls for longer now and then, which to the protocol
# is a heartbeat loss, so here they are 3 s and 2 s (test_supervisor tests the defaults on the
# synthetic clock).
TMO="3000 2000"
candump -L vcan0 >/tmp/run.log 2>/tmp/cd.err &
cd=$!
# candump must be listening before the valve's boot-up frame goes out: a marker frame, sent
# until the capture has it.
n=0
while [ $n -lt 300 ] && ! grep -q " 7FF#01$" /tmp/run.log; do cansend vcan0 7FF#01; sleep 0.1; n=$((n + 1)); done
grep -q " 7FF#01$" /tmp/run.log && echo "DUMP capture listening" || echo "DUMP capture never saw its marker"
# One valve on the bus at a time: each simulator is started, waited for, and ended after its run.
valve() { # valve LOG [can_valvesim options]: a valve simulator, ready
    log=$1; shift
    can_valvesim vcan0 5 120 "$@" >"$log" 2>&1 &
    vs=$!
    wait_for "$log" "ready" 60
}
endsim() { kill $vs 2>/dev/null; wait $vs; }
valve /tmp/vs.log
ps | grep -E "candump|valvesim" | grep -v grep | sed 's/^/PS /'
can_vm_test vcan0 3 run $TMO; r1=$?
endsim
kill $cd
sleep 0.2
sed 's/^/VS /' /tmp/vs.log; sed 's/^/CD /' /tmp/cd.err
# The faults, each injected 1 s after the valve is first ACTIVE; can_vm_test ends at the fault.
valve /tmp/vs2.log --stop-heartbeat-at 1.0
can_vm_test vcan0 20 heartbeat $TMO; r2=$?
endsim
valve /tmp/vs3.log --emcy-at 1.0
can_vm_test vcan0 20 emcy $TMO; r3=$?
endsim
valve /tmp/vs4.log
can_vm_test vcan0 20 busoff $TMO; r7=$?
endsim
# The device simulator's valve: the plant's spool driven over CAN.
accum_devsim --can vcan0 --node 5 --seconds 120 --port 1502 >/tmp/ds.log 2>&1 &
vs=$!
wait_for /tmp/ds.log "signals on" 60
can_vm_test vcan0 3 run $TMO; r4=$?
endsim
sed 's/^/DS /' /tmp/ds.log
grep -q "valve ACTIVE .* after start; the plant runs" /tmp/ds.log && grep -q "CAN rx [1-9]" /tmp/ds.log ||
    { echo "CANTEST devsim: its valve never ran"; r4=1; }
# The capture, frame by frame.
d=0
chk() { if grep -q "$2" /tmp/run.log; then echo "DUMP ok: $1"; else echo "DUMP missing: $1"; d=1; fi; }
chk "boot-up heartbeat 705#00" " 705#00$"
chk "NMT pre-operational to node 5" " 000#8005$"
chk "SDO 0x6042:0 = 1 (device mode)" " 605#2F42600001000000$"
chk "SDO 0x6043:0 = 1 (control mode)" " 605#2F43600001000000$"
chk "SDO 0x1017:0 = 50 ms (producer heartbeat)" " 605#2B17100032000000$"
chk "SDO 0x1016:1 = node 1, 3000 ms (consumer)" " 605#23161001B80B0100$"
chk "SDO confirmations 585#60" " 585#60"
chk "NMT start" " 000#0105$"
chk "SYNC" " 080#$"
chk "our heartbeat 701#05" " 701#05$"
chk "valve heartbeat operational 705#05" " 705#05$"
chk "TPDO1 status ACTIVE 185#0F00" " 185#0F00"
bad_len=$(awk '{ split($3, a, "#"); id = a[1]; n = length(a[2]) / 2;
                 if ((id == "205" || id == "185") && n != 4) print;
                 if ((id == "605" || id == "585") && n != 8) print }' /tmp/run.log | wc -l)
[ "$bad_len" -eq 0 ] && echo "DUMP ok: PDO and SDO lengths" || { echo "DUMP bad lengths: $bad_len"; d=1; }
l1=$(grep -n " 205#0100" /tmp/run.log | head -1 | cut -d: -f1)
l2=$(grep -n " 205#0300" /tmp/run.log | head -1 | cut -d: -f1)
l3=$(grep -n " 205#0700" /tmp/run.log | head -1 | cut -d: -f1)
if [ -n "$l1" ] && [ -n "$l2" ] && [ -n "$l3" ] && [ "$l1" -lt "$l2" ] && [ "$l2" -lt "$l3" ]; then
    echo "DUMP ok: control words D -> H -> M in order (lines $l1, $l2, $l3)"
else
    echo "DUMP bad control word order: $l1 $l2 $l3"; d=1
fi
echo "DUMP $(wc -l </tmp/run.log) frames captured"
# The closed loop over Modbus TCP and CAN: the plant in accum_devsim, the controller in accumctl.
# Lock-step: the plant steps once per SYNC of the master, so a late controller cycle pauses the
# plant with it instead of letting it run on under an old command.
accum_devsim --config /cl.ini --can vcan0 --node 5 --lockstep --port 1502 --seconds 600 --csv /tmp/cl_truth.csv >/tmp/cl_ds.log 2>&1 &
vs=$!
wait_for /tmp/cl_ds.log "signals on" 60
accumctl run --config /cl.ini --set log.events=/tmp/cl_ev.log --can vcan0 --node 5 --seconds 83 \
    --csv /tmp/cl_run.csv >/tmp/cl_run.log 2>&1; r5=$?
[ $r5 -eq 0 ] || echo "CL FAIL: accumctl run exited $r5"
# The simulator outlasts the run (its clock is the master's SYNC, which has stopped): end it.
endsim
sed 's/^/CL /' /tmp/cl_run.log; sed 's/^/CL /' /tmp/cl_ds.log; sed 's/^/CL ev: /' /tmp/cl_ev.log
# What must hold: the run finished with its log written, and the valve stayed up (ACTIVE, no
# fault) to its end. The stale-sensor counts and the tension figures are the emulator's and
# only printed.
nr=$(wc -l </tmp/cl_run.csv 2>/dev/null || echo 0)
head -1 /tmp/cl_run.csv 2>/dev/null | grep -q "^time_s,t_meas_lbf,p_meas_psi" && [ "$nr" -gt 100 ] ||
    { echo "CL FAIL: the run's --csv log ($nr lines)"; r5=1; }
echo "CL --csv: $nr lines"
grep -q "valve ACTIVE (phase 4, fault 'ok')" /tmp/cl_run.log || { echo "CL FAIL: the valve did not stay up"; r5=1; }
# kill -9 of the controller: the amplifier's heartbeat consumer (600 ms, set by the master at
# bring-up) takes the valve to FAULT_HOLD, its fail-safe, and the event log is intact up to the
# kill (complete lines, the start and the state changes there, no stop line). The kill comes
# once the log says RUN. The valve's consumer timeout is 1 s here: the fail-safe must come no
# sooner than that less a heartbeat period and a little, and within 2 s more (the simulator's
# tick on an emulated CPU three times slower than a quiet machine's; there, 1.0 to 1.1 s).
r6=0
accum_devsim --config /cl.ini --can vcan0 --node 5 --port 1502 --seconds 300 >/tmp/k_ds.log 2>&1 &
vs=$!
wait_for /tmp/k_ds.log "signals on" 60
accumctl run --config /cl.ini --set log.events=/tmp/k_ev.log --set can.consumer_timeout=1s \
    --can vcan0 --node 5 --seconds 300 >/tmp/k_run.log 2>&1 &
kr=$!
wait_for /tmp/k_ev.log "STATE RUN" 120 || { echo "KILL FAIL: accumctl run never reached RUN"; r6=1; }
sleep 1
kill -9 $kr
u1=$(up)
wait_for /tmp/k_ds.log "ACTIVE -> FAULT_HOLD" 30
endsim
sed 's/^/KILL /' /tmp/k_ds.log; sed 's/^/KILL ev: /' /tmp/k_ev.log
tf=$(sed -n 's/^accum_devsim: valve ACTIVE -> FAULT_HOLD at .* (monotonic clock \([0-9.]*\) s)$/\1/p' /tmp/k_ds.log)
lag=$(awk -v a="$tf" -v u1="$u1" 'BEGIN { if (a == "") print "none"; else printf "%.2f", a - u1 }')
echo "KILL fail-safe $lag s after the kill"
awk -v l="$lag" 'BEGIN { exit !(l != "none" && l >= 0.8 && l <= 3.0) }' ||
    { echo "KILL FAIL: the valve did not reach FAULT_HOLD 0.8 to 3 s after the kill ($lag)"; r6=1; }
grep -q "accumctl run: start" /tmp/k_ev.log && grep -q "STATE RUN" /tmp/k_ev.log ||
    { echo "KILL FAIL: the event log lacks the start or the RUN state"; r6=1; }
grep -q "accumctl run: stop" /tmp/k_ev.log && { echo "KILL FAIL: a stop line after kill -9?"; r6=1; }
[ -z "$(tail -c 1 /tmp/k_ev.log)" ] || { echo "KILL FAIL: the event log ends mid-line"; r6=1; }
# capture FILE MARKER: candump into FILE, listening (its marker frame seen) before it returns;
# a receive buffer for a second of the bus at 1 kHz should the emulator stall it, and a line
# for each drop there still is (DROPCOUNT), so that a check can tell a frame dropped from one
# not sent.
capture() {
    candump -r 4194304 -d -L vcan0 >"$1" 2>"$1.err" &
    cd=$!
    n=0
    while [ $n -lt 300 ] && ! grep -q " 7FF#$2$" "$1"; do cansend vcan0 "7FF#$2"; sleep 0.1; n=$((n + 1)); done
    grep -q " 7FF#$2$" "$1" || echo "DUMP capture $1 never saw its marker"
}
endcapture() { kill $cd; wait $cd 2>/dev/null; sleep 0.2; sed 's/^/CD /' "$1.err"; }
# fchk FILE WHAT PATTERN: the frame PATTERN is in the capture FILE.
fchk() { if grep -q "$3" "$1"; then echo "PQDUMP ok: $2"; else echo "PQDUMP missing: $2"; dq=1; fi; }
# sdo_seq FILE ID WHAT EXPECTED...: the SDO requests to COB-ID ID in the capture, a resend
# counted once, are exactly EXPECTED, in that order.
sdo_seq() {
    f=$1; id=$2; what=$3; shift 3
    got=$(awk -v id="$id" '{ split($3, a, "#"); if (a[1] == id) print a[2] }' "$f" | uniq | tr '\n' ' ')
    want="$* "
    if [ "$got" = "$want" ]; then
        echo "PQDUMP ok: $what: the $# SDO downloads in order"
    else
        echo "PQDUMP bad $what SDO sequence: got '$got', expected '$want'"; dq=1
    fi
}
# tpdo_sync FILE NODEHEX NAME: NAME's TPDO1 (0x180 + node) 5 bytes, each answering a SYNC after
# the node's NMT start: never more TPDOs than SYNCs since then (but for frames the capture
# dropped, and one in flight), and most SYNCs answered. One in flight: the kernel hands the
# master's SYNC to each socket in turn from the master's CPU, and the sensor, woken on the
# other CPU, can have its answer handed to the capture before the SYNC itself is; so a TPDO
# may be seen one frame ahead of the SYNC it answers, never two.
tpdo_sync() {
    awk -v n="$2" -v name="$3" '
        /DROPCOUNT/ { for (i = 1; i < NF; i++) if ($i == "dropped") drops += $(i + 1); next }
        { split($3, a, "#") }
        a[1] == "000" && a[2] == "010" n { started = 1; syncs = 0; tp = 0; next }
        !started { next }
        a[1] == "080" { syncs++ }
        a[1] == "18" n { tp++; if (length(a[2]) != 10) bad++; if (tp - syncs > early) early = tp - syncs }
        END {
            ok = started && tp > 0 && !bad && early <= drops + 1 && tp <= syncs + drops &&
                 tp >= syncs / 2
            printf "PQDUMP %s: %s TPDO1 %d on %d SYNCs since its NMT start (%d not 5 bytes, %d seen ahead of its SYNC at most, %d frames dropped by the capture)\n",
                   ok ? "ok" : "bad", name, tp, syncs, bad, early, drops
            exit !ok
        }' "$1" || dq=1
}
# The closed loop in p/Q with the load cell and the transmitter on CAN, captured: the valve's
# bring-up in control mode 5 with both PDOs remapped, the sensors' bring-up, their TPDO1 on the
# SYNCs and their heartbeats, the valve ACTIVE to the end. Long enough for the loop to run past
# the first roll change's start, not through it (the spool-mode loop above does that).
r8=0
dq=0
capture /tmp/pq.log 02
accum_devsim --config /cl_pq.ini --can vcan0 --node 5 --can-load-cell 10 --can-pressure 11 --lockstep \
    --port 1502 --seconds 600 >/tmp/pq_ds.log 2>&1 &
vs=$!
wait_for /tmp/pq_ds.log "signals on" 60
accumctl run --config /cl_pq.ini --set log.events=/tmp/pq_ev.log --can vcan0 --node 5 --seconds 15 \
    >/tmp/pq_run.log 2>&1 || { echo "PQ FAIL: accumctl run exited $?"; r8=1; }
endsim
endcapture /tmp/pq.log
sed 's/^/PQ /' /tmp/pq_run.log; sed 's/^/PQ /' /tmp/pq_ds.log; sed 's/^/PQ ev: /' /tmp/pq_ev.log
grep -q "valve ACTIVE (phase 4, fault 'ok')" /tmp/pq_run.log || { echo "PQ FAIL: the valve did not stay up"; r8=1; }
# Each sensor up to the end: TPDOs taken, and no latched fault of its own (a tick of emulator lag
# may leave it stale at the last one, which its next TPDO clears).
for s in "load cell node 10" "pressure node 11"; do
    l=$(grep -E "CAN ${s% node*} +node ${s##* }: " /tmp/pq_run.log)
    n=$(echo "$l" | sed -n 's/.*: [a-z-]*, \([0-9]*\) TPDOs.*/\1/p')
    if [ -n "$n" ] && [ "$n" -gt 1000 ] && ! echo "$l" | grep -qE "heartbeat lost|SDO|EMCY|left OPERATIONAL|bus error"; then
        echo "PQ ok: CAN $s: $n TPDOs, no fault of its own"
    else
        echo "PQ FAIL: CAN $s: '$l'"; r8=1
    fi
done
grep -q "faults latched: .*valve" /tmp/pq_run.log && { echo "PQ FAIL: a valve fault latched"; r8=1; }
sdo_seq /tmp/pq.log 605 "valve p/Q bring-up" 2F42600001000000 2F43600005000000 2B17100032000000 \
    23161001B80B0100 2300140105020080 2F00160000000000 2300160110004060 2300160210010063 \
    2300160310018063 2F00160003000000 2300140105020000 2300180185010080 2F001A0000000000 \
    23001A0110004160 23001A0210010163 23001A0310018163 2F001A0003000000 2300180185010000
for n in A B; do
    sdo_seq /tmp/pq.log 60$n "sensor node 0x0$n bring-up" 230018018${n}010080 2F00180201000000 \
        2F001A0000000000 23001A0120013061 23001A0208015061 2F001A0002000000 230018018${n}010000 \
        2B17100032000000
    fchk /tmp/pq.log "sensor node 0x0$n: boot-up 70$n#00" " 70$n#00$"
    fchk /tmp/pq.log "sensor node 0x0$n: NMT pre-operational, start" " 000#800$n$"
    fchk /tmp/pq.log "sensor node 0x0$n: NMT start" " 000#010$n$"
    fchk /tmp/pq.log "sensor node 0x0$n: SDO confirmations 58$n#60" " 58$n#60"
    fchk /tmp/pq.log "sensor node 0x0$n: heartbeat operational 70$n#05" " 70$n#05$"
done
tpdo_sync /tmp/pq.log A "load cell node 10"
tpdo_sync /tmp/pq.log B "pressure node 11"
fchk /tmp/pq.log "valve SDO confirmations 585#60" " 585#60"
grep -qE " 58[5AB]#80" /tmp/pq.log && { echo "PQDUMP bad: an SDO abort: $(grep -E -m1 ' 58[5AB]#80' /tmp/pq.log)"; dq=1; }
fchk /tmp/pq.log "valve TPDO1 status ACTIVE 185#0F00" " 185#0F00"
bad_len=$(awk '{ split($3, a, "#"); id = a[1]; n = length(a[2]) / 2;
                 if ((id == "205" || id == "185") && n != 6) print;
                 if (id ~ /^(60|58)[5AB]$/ && n != 8) print }' /tmp/pq.log | wc -l)
np=$(grep -c " 205#" /tmp/pq.log)
[ "$bad_len" -eq 0 ] && [ "$np" -gt 1000 ] && echo "PQDUMP ok: valve RPDO1 and TPDO1 6 bytes ($np RPDOs), SDOs 8" ||
    { echo "PQDUMP bad lengths: $bad_len ($np RPDOs)"; dq=1; }
l1=$(grep -n " 205#0100" /tmp/pq.log | head -1 | cut -d: -f1)
l2=$(grep -n " 205#0300" /tmp/pq.log | head -1 | cut -d: -f1)
l3=$(grep -n " 205#0700" /tmp/pq.log | head -1 | cut -d: -f1)
if [ -n "$l1" ] && [ -n "$l2" ] && [ -n "$l3" ] && [ "$l1" -lt "$l2" ] && [ "$l2" -lt "$l3" ]; then
    echo "PQDUMP ok: control words D -> H -> M in order (lines $l1, $l2, $l3)"
else
    echo "PQDUMP bad control word order: $l1 $l2 $l3"; dq=1
fi
echo "PQDUMP $(wc -l </tmp/pq.log) frames captured"
# A lost heartbeat of the load cell on the real stack, with sup.on_load_cell = disable: the master
# faults it can.sensor_timeout after its last beat, the supervisor raises load_cell.stale and
# enters FAULT, and in p/Q its disable is a zero flow limit in RPDO1 (the control word stays M:
# the valve itself is sound, and closed it holds the oil). The timeout is 1 s here, as the
# consumer's in the kill test; the reaction must come no sooner than that after the last beat on
# the wire (the master counts from the beat it received, which was on the wire before), and
# within 2 s more (the loop's ticks on the emulated CPU). The fault comes 2 s of the plant's time
# after the valve is ACTIVE.
r9=0
capture /tmp/hb.log 03
accum_devsim --config /cl_pq.ini --can vcan0 --node 5 --can-load-cell 10 --can-pressure 11 --lockstep \
    --can-fault load_cell_heartbeat@2 --port 1502 --seconds 600 >/tmp/hb_ds.log 2>&1 &
vs=$!
wait_for /tmp/hb_ds.log "signals on" 60
accumctl run --config /cl_pq.ini --set log.events=/tmp/hb_ev.log --set sup.on_load_cell=disable \
    --set can.sensor_timeout=1s --can vcan0 --node 5 --seconds 10 >/tmp/hb_run.log 2>&1 ||
    { echo "HB FAIL: accumctl run exited $?"; r9=1; }
endsim
endcapture /tmp/hb.log
sed 's/^/HB /' /tmp/hb_run.log; sed 's/^/HB /' /tmp/hb_ds.log; sed 's/^/HB ev: /' /tmp/hb_ev.log
grep -q "CAN fault load_cell_heartbeat on at" /tmp/hb_ds.log || { echo "HB FAIL: the heartbeat never stopped"; r9=1; }
grep -q "FAULT load_cell.stale .*-> disable the valve" /tmp/hb_ev.log && grep -q "STATE FAULT" /tmp/hb_ev.log ||
    { echo "HB FAIL: the event log lacks load_cell.stale with disable, or FAULT"; r9=1; }
grep -q "CAN load cell node 10: fault, .*sensor heartbeat lost: none for more than 1000 ms" /tmp/hb_run.log ||
    { echo "HB FAIL: the load cell's reason is not its lost heartbeat"; r9=1; }
grep -q "valve ACTIVE (phase 4, fault 'ok')" /tmp/hb_run.log || { echo "HB FAIL: the valve itself faulted"; r9=1; }
# From the capture (candump's stamps, the wall clock, UTC) and the event log (its stamps, the
# same clock): the sensor's last beat, the first RPDO1 after it with the flow limit 0 and the
# control word M, that every RPDO1 after stays so, and the event log's raise.
ev=$(sed -n 's/^[0-9-]*T\([0-9]*\):\([0-9]*\):\([0-9.]*\)Z .*FAULT load_cell.stale.*/\1 \2 \3/p' /tmp/hb_ev.log | head -1)
awk -v ev="$ev" '
    { split($3, a, "#"); t = substr($1, 2, length($1) - 2) + 0 }
    a[1] == "70A" { hb = t; q0 = ""; nz_after = 0; next }
    a[1] == "205" && substr(a[2], 1, 4) == "0700" {
        if (substr(a[2], 5, 4) == "0000") { if (hb != "" && q0 == "") q0 = t }
        else { if (q0 != "") nz_after++; else nz_before++ }
    }
    END {
        split(ev, e, " ")
        tev = e[1] * 3600 + e[2] * 60 + e[3]
        if (hb == "" || q0 == "") { print "HB FAIL: no last beat or no zero flow limit after it in the capture"; exit 1 }
        lq = q0 - hb
        le = ev == "" ? "none" : tev - (hb % 86400)
        if (le != "none" && le < -43200) le += 86400
        les = le == "none" ? "none" : sprintf("%.3f", le)
        printf "HB load cell node 10: last heartbeat at %.3f; RPDO1 flow limit 0, control word M, %.3f s after it", hb, lq
        printf " (%d RPDOs with flow before, %d after); event log load_cell.stale %s s after it\n", nz_before, nz_after, les
        ok = nz_before > 0 && nz_after == 0 && lq >= 0.98 && lq <= 3.0
        ok = ok && les != "none" && le >= 0.98 && le <= 3.0
        if (!ok) print "HB FAIL: the reaction not 1 to 3 s after the last beat, or the flow limit not held at 0"
        exit !ok
    }' /tmp/hb.log || r9=1
echo "HBDUMP $(wc -l </tmp/hb.log) frames captured"
# Only the loop is real-time in accumctl run itself (CAN is here, the host has none): with
# rt.policy fifo and rt.cpu 1 (the VM has 2 CPUs), every thread of the running daemon read from
# /proc/PID/task/*: the loop (the main thread) SCHED_FIFO 80 on CPU 1 alone; the Modbus I/O
# threads, the event logger, the command socket, the HMI and sd_notify's SCHED_OTHER 0 on CPU 0.
# The device simulator as in the kill test; the run is ended once read.
r10=0
accum_devsim --config /cl.ini --can vcan0 --node 5 --port 1502 --seconds 300 >/tmp/th_ds.log 2>&1 &
vs=$!
wait_for /tmp/th_ds.log "signals on" 60
accumctl run --config /cl.ini --set log.events=/tmp/th_ev.log --set rt.policy=fifo --set rt.cpu=1 \
    --can vcan0 --node 5 --seconds 300 >/tmp/th_run.log 2>&1 &
tr=$!
wait_for /tmp/th_ev.log "STATE RUN" 120 || { echo "TH FAIL: accumctl run never reached RUN"; r10=1; }
n=0
while [ $n -lt 100 ] && ! grep -qx accum-notify /proc/$tr/task/*/comm 2>/dev/null; do sleep 0.1; n=$((n + 1)); done
for t in /proc/$tr/task/*; do
    tid=${t##*/}
    st=$(cat $t/stat 2>/dev/null) || continue
    rest=${st##*) }
    pol=$(echo "$rest" | awk '{ print $39 }')
    prio=$(echo "$rest" | awk '{ print $38 }')
    cpus=$(awk '/^Cpus_allowed_list:/ { print $2 }' $t/status)
    name=$(cat $t/comm)
    echo "TH thread $name: policy $pol priority $prio CPUs $cpus"
    if [ "$tid" = "$tr" ]; then
        [ "$pol" = 1 ] && [ "$prio" = 80 ] && [ "$cpus" = 1 ] || { echo "TH FAIL: the loop is not SCHED_FIFO 80 on CPU 1"; r10=1; }
    else
        [ "$pol" = 0 ] && [ "$prio" = 0 ] && [ "$cpus" = 0 ] || { echo "TH FAIL: $name is not SCHED_OTHER 0 on CPU 0"; r10=1; }
    fi
done
for need in accum-modbus accum-log accum-sock accum-notify; do
    grep -qx $need /proc/$tr/task/*/comm || { echo "TH FAIL: no thread $need"; r10=1; }
done
kill $tr
wait $tr
endsim
grep "^run: real-time:" /tmp/th_run.log | sed 's/^/TH /'
[ $r10 -eq 0 ] && echo "TH ok: accumctl run: only the loop SCHED_FIFO, on CPU 1; the others ordinary on CPU 0"
if [ $r1 -eq 0 ] && [ $r2 -eq 0 ] && [ $r3 -eq 0 ] && [ $r7 -eq 0 ] && [ $r4 -eq 0 ] && [ $r5 -eq 0 ] &&
    [ $d -eq 0 ] && [ $r6 -eq 0 ] && [ $r8 -eq 0 ] && [ $dq -eq 0 ] && [ $r9 -eq 0 ] && [ $r10 -eq 0 ]; then
    echo "CANVM RESULT PASS"; qemu_exit 0
else
    echo "CANVM RESULT FAIL run=$r1 heartbeat=$r2 emcy=$r3 busoff=$r7 devsim=$r4 closed-loop=$r5 dump=$d kill=$r6" \
        "pq=$r8 pq-dump=$dq sensor-heartbeat=$r9 threads=$r10"
    qemu_exit 1
fi
INIT
chmod +x root/init
(cd root && find . | /bin/busybox cpio -o -H newc 2>/dev/null | gzip -1) >initrd.gz || fail "cannot make the initramfs"
timeout 900 qemu-system-x86_64 -smp 2 -nographic -no-reboot -m 512 -nic none -kernel "$kern" -initrd initrd.gz \
    -append "console=ttyS0 quiet panic=-1" -device isa-debug-exit,iobase=0xf4,iosize=0x04 >console.log 2>&1
rc=$?
grep -E "CANTEST|DUMP|CANVM|WAIT|insmod|no vcan|^PS|^VS|^CD|^DS|^CL|^KILL|^PQ|^HB|^TH" console.log
[ $rc -eq 124 ] && fail "qemu did not finish within 900 s"
[ $rc -eq 0 ] && fail "the guest powered off or panicked without reporting (console in $work/console.log)"
grep -q "CANVM RESULT PASS" console.log || fail "the guest reported a failure (exit $rc)"
[ $rc -eq 1 ] || fail "qemu exit $rc, expected 1"
# The closed loop's figure, printed beside the in-process run of the same configuration (the
# emulator's timing is in the first: compare them on the synthetic clock in bus_lockstep).
vm=$(sed -n "s/^CL accum_devsim: mean of the 2 roll changes' peaks \([0-9.]*\) lbf.*/\1/p" console.log)
vm_each=$(sed -n 's/^CL accum_devsim: roll change [0-9] peak \([0-9.]*\) lbf.*/\1/p' console.log | tr '\n' ' ')
ref=$("$accumctl" sim --config root/cl.ini | awk '/^  roll change [0-9]/ { s += $4; n++ } END { if (n == 2) printf "%.1f", s / n }')
stale=$(sed -n 's/^CL   ticks without a fresh load cell \([0-9]*\), pressure \([0-9]*\)/load cell \1, pressure \2/p' console.log)
echo "qemu_can: closed loop over Modbus TCP + CAN in the VM: mean peak deviation ${vm:-?} lbf" \
    "(roll changes: ${vm_each:-?}); ticks without a fresh reading: ${stale:-?};" \
    "the in-process sim of the same configuration: ${ref:-?} lbf (printed, not compared)"
echo "qemu_can: 1 passed, 0 failed"
