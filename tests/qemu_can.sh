#!/usr/bin/env bash
# The CAN backend on a real kernel CAN stack: Debian's own kernel booted under qemu (this
# machine's kernel has no CAN), vcan inside, and in it the SocketCAN valve backend against the
# valve simulator: bring-up, a few hundred ticks with a moving set-point, an injected heartbeat
# loss and an EMCY; candump captures the traffic and the guest checks it frame by frame (COB-IDs,
# lengths, the NMT and SDO frames, the control words D -> H -> M in order).
# Never a silent skip: if the kernel cannot be had or qemu cannot start, this fails and says so.
# Last, the closed loop over the real protocols: accumctl run (Modbus TCP sensors, the valve on
# vcan) against accum_devsim --can --lockstep through two short roll changes, whose peak tension
# deviations (their mean) must be within 10 % of the in-process sim runs of the same
# configuration (which model the polls).
# usage: qemu_can.sh TOOLS_DIR WORK_DIR ACCUMCTL
set -u
tools=$1
work=$2
accumctl=$3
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
cp cu/usr/bin/candump root/bin/
for b in can_vm_test can_valvesim accum_devsim qemu_exit; do cp "$tools/$b" root/bin/ || fail "no $tools/$b"; done
cp "$accumctl" root/bin/ || fail "no $accumctl"
# The closed loop's configuration.
# Every signal from one Modbus TCP slave at its poll rate, with a response timeout and a
# reconnect for the emulated CPU (its hiccups pass 20 ms now and then), and the loop's timing
# and age limits relaxed for it (below); the pressure loop's gains
# for a pressure read over a bus (a 200 Hz poll: the defaults are tuned for the in-process 1 kHz
# transducer and ring with the poll's delay); two short roll changes. The drives' speed references
# at 200 Hz: the roll change is seen when a poll brings its start, and at 100 Hz the peak moved
# from 24.4 to 31.5 lbf with the polls' phase (in process, over t_start), at 200 Hz from 24.4
# to 25.5; the measured speeds, filtered over 0.1 s, at 25 Hz (770 reads a second in all, which
# the one bus thread manages under the emulated CPU).
{
    printf '[pid]\nkp = 0.0003\nki = 0.003\n'
    for sr in load_cell:100 pressure:200 position:20 v_p:25 v_e:25 v_p_ref:200 v_e_ref:200; do
        printf '[modbus.%s]\nenabled = on\nport = 1502\nrate = %s\n' "${sr%%:*}" "${sr#*:}"
        printf 'response_timeout = 0.1\nreconnect = 0.05\n'
    done
    printf '[profile]\nt_start = 6\nbc = 5\noverspeed = 400ft/min\ncount = 2\n'
    # The emulated CPU breaks the loop's timing rules now and then (a cycle late, a poll
    # 30 ms late): here they would put the supervisor in its safe state, which is not what
    # this run measures, so they are relaxed (test_runner and test_supervisor test them); and
    # SCHED_FIFO on an emulated CPU buys nothing and can starve the I/O threads.
    printf '[rt]\noverrun_count = 0\noverrun_periods = 0\npolicy = other\n'
    printf '[sensor.pressure]\nmax_age = 0.1\n[sensor.load_cell]\nmax_age = 0.3\n'
} >root/cl.ini
# The shared libraries and the loader the dynamic binaries need.
for b in root/bin/candump root/bin/can_vm_test root/bin/can_valvesim root/bin/accum_devsim root/bin/accumctl; do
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
candump -L vcan0 >/tmp/run.log 2>/tmp/cd.err &
cd=$!
sleep 1 # candump must be listening before the valve's boot-up frame goes out
can_valvesim vcan0 5 4 >/tmp/vs.log 2>&1 &
vs=$!
sleep 0.3
ps | grep -E "candump|valvesim" | grep -v grep | sed 's/^/PS /'
can_vm_test vcan0 2.5 run; r1=$?
wait $vs
kill $cd
sleep 0.2
sed 's/^/VS /' /tmp/vs.log; sed 's/^/CD /' /tmp/cd.err
# One valve on the bus at a time: each run waits for its simulator to end.
can_valvesim vcan0 5 3 --stop-heartbeat-at 1.0 >/dev/null &
vs=$!
sleep 0.3 # the valve is powered before the controller starts
can_vm_test vcan0 2.5 heartbeat; r2=$?
wait $vs
can_valvesim vcan0 5 3 --emcy-at 1.0 >/dev/null &
vs=$!
sleep 0.3
can_vm_test vcan0 2.5 emcy; r3=$?
wait $vs
# The device simulator's valve: the plant's spool driven over CAN.
ip link set lo up
accum_devsim --can vcan0 --node 5 --seconds 3 --port 1502 >/tmp/ds.log 2>&1 &
vs=$!
sleep 0.3
can_vm_test vcan0 2.5 run; r4=$?
wait $vs
sed 's/^/DS /' /tmp/ds.log
grep -q "valve node 5 ended in ACTIVE, CAN rx [1-9]" /tmp/ds.log || { echo "CANTEST devsim: its valve never ran"; r4=1; }
# The capture, frame by frame.
d=0
chk() { if grep -q "$2" /tmp/run.log; then echo "DUMP ok: $1"; else echo "DUMP missing: $1"; d=1; fi; }
chk "boot-up heartbeat 705#00" " 705#00$"
chk "NMT pre-operational to node 5" " 000#8005$"
chk "SDO 0x6042:0 = 1 (device mode)" " 605#2F42600001000000$"
chk "SDO 0x6043:0 = 1 (control mode)" " 605#2F43600001000000$"
chk "SDO 0x1017:0 = 50 ms (producer heartbeat)" " 605#2B17100032000000$"
chk "SDO 0x1016:1 = node 1, 600 ms (consumer)" " 605#2316100158020100$"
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
# Lock-step: the plant steps once per SYNC of the master, so the emulated CPU's hiccups (a
# controller cycle 20 ms late) pause the plant with the controller instead of letting it run on
# under an old command; without it, runs of this configuration spread from 29 to 66 lbf.
accum_devsim --config /cl.ini --can vcan0 --node 5 --lockstep --port 1502 --seconds 120 --csv /tmp/cl_truth.csv >/tmp/cl_ds.log 2>&1 &
vs=$!
sleep 0.5
accumctl run --config /cl.ini --set log.events=/tmp/cl_ev.log --can vcan0 --node 5 --seconds 83 \
    --csv /tmp/cl_run.csv >/tmp/cl_run.log 2>&1; r5=$?
# The simulator outlasts the run (its clock is the master's SYNC, which has stopped): end it.
kill $vs 2>/dev/null
wait $vs
sed 's/^/CL /' /tmp/cl_run.log; sed 's/^/CL /' /tmp/cl_ds.log; sed 's/^/CL ev: /' /tmp/cl_ev.log
# What must hold: the run completes with the valve up and unfaulted, the sensors delivered
# (under the emulated CPU a poll is late past its age limit now and then: 30 to 1,100 stale
# ticks of 45,000 seen; a dead signal would be stale throughout).
nr=$(wc -l </tmp/cl_run.csv 2>/dev/null || echo 0)
head -1 /tmp/cl_run.csv 2>/dev/null | grep -q "^time_s,t_meas_lbf,p_meas_psi" && [ "$nr" -gt 4400 ] ||
    { echo "CL FAIL: the run's --csv log ($nr lines)"; r5=1; }
echo "CL --csv: $nr lines"
grep -q "valve ACTIVE (phase 4, fault 'ok')" /tmp/cl_run.log || { echo "CL FAIL: the valve did not stay up"; r5=1; }
st=$(sed -n 's/.*fresh load cell \([0-9]*\), pressure \([0-9]*\)/\1 \2/p' /tmp/cl_run.log)
set -- $st
[ -n "${2:-}" ] && [ "$1" -lt 8300 ] && [ "$2" -lt 8300 ] || { echo "CL FAIL: stale sensors ($st ticks of 83000)"; r5=1; }
# kill -9 of the controller: the amplifier's heartbeat consumer (600 ms, set by the master at
# bring-up) takes the valve to FAULT_HOLD, its fail-safe, and the event log is intact up to the
# kill (complete lines, the start and the state changes there, no stop line).
up() { cut -d' ' -f1 /proc/uptime; }
r6=0
u0=$(up)
accum_devsim --config /cl.ini --can vcan0 --node 5 --port 1502 --seconds 10 >/tmp/k_ds.log 2>&1 &
kd=$!
sleep 0.5
accumctl run --config /cl.ini --set log.events=/tmp/k_ev.log --can vcan0 --node 5 --seconds 30 \
    >/tmp/k_run.log 2>&1 &
kr=$!
sleep 4
kill -9 $kr
u1=$(up)
wait $kd
sed 's/^/KILL /' /tmp/k_ds.log; sed 's/^/KILL ev: /' /tmp/k_ev.log
tf=$(sed -n 's/^accum_devsim: valve ACTIVE -> FAULT_HOLD at \([0-9.]*\) s$/\1/p' /tmp/k_ds.log)
lag=$(awk -v a="$tf" -v u0="$u0" -v u1="$u1" 'BEGIN { if (a == "") print "none"; else printf "%.2f", a - (u1 - u0) }')
echo "KILL fail-safe $lag s after the kill"
awk -v l="$lag" 'BEGIN { exit !(l != "none" && l >= -0.05 && l <= 1.5) }' ||
    { echo "KILL FAIL: the valve did not reach FAULT_HOLD within 1.5 s of the kill ($lag)"; r6=1; }
grep -q "accumctl run: start" /tmp/k_ev.log && grep -q "STATE RUN" /tmp/k_ev.log ||
    { echo "KILL FAIL: the event log lacks the start or the RUN state"; r6=1; }
grep -q "accumctl run: stop" /tmp/k_ev.log && { echo "KILL FAIL: a stop line after kill -9?"; r6=1; }
[ -z "$(tail -c 1 /tmp/k_ev.log)" ] || { echo "KILL FAIL: the event log ends mid-line"; r6=1; }
if [ $r1 -eq 0 ] && [ $r2 -eq 0 ] && [ $r3 -eq 0 ] && [ $r4 -eq 0 ] && [ $r5 -eq 0 ] && [ $d -eq 0 ] &&
    [ $r6 -eq 0 ]; then
    echo "CANVM RESULT PASS"; qemu_exit 0
else
    echo "CANVM RESULT FAIL run=$r1 heartbeat=$r2 emcy=$r3 devsim=$r4 closed-loop=$r5 dump=$d kill=$r6"
    qemu_exit 1
fi
INIT
chmod +x root/init
(cd root && find . | /bin/busybox cpio -o -H newc 2>/dev/null | gzip -1) >initrd.gz || fail "cannot make the initramfs"
timeout 300 qemu-system-x86_64 -smp 2 -nographic -no-reboot -m 512 -nic none -kernel "$kern" -initrd initrd.gz \
    -append "console=ttyS0 quiet panic=-1" -device isa-debug-exit,iobase=0xf4,iosize=0x04 >console.log 2>&1
rc=$?
grep -E "CANTEST|DUMP|CANVM|insmod|no vcan|^PS|^VS|^CD|^DS|^CL|^KILL" console.log
[ $rc -eq 124 ] && fail "qemu did not finish within 300 s"
[ $rc -eq 0 ] && fail "the guest powered off or panicked without reporting (console in $work/console.log)"
grep -q "CANVM RESULT PASS" console.log || fail "the guest reported a failure (exit $rc)"
[ $rc -eq 1 ] || fail "qemu exit $rc, expected 1"
# The closed loop against the in-process run of the same configuration: the mean of the two
# roll changes' peaks (the second starts from the friction the first adapted).
vm=$(sed -n "s/^CL accum_devsim: mean of the 2 roll changes' peaks \([0-9.]*\) lbf.*/\1/p" console.log)
vm_each=$(sed -n 's/^CL accum_devsim: roll change [0-9] peak \([0-9.]*\) lbf.*/\1/p' console.log | tr '\n' ' ')
# Over the buses the polls fall where they will against each roll change's start; in process
# they are at one phase. The in-process reference is the mean over ten phases (point A moved by
# 0 to 9 ms: the pressure and the references are polled every 5 ms, the load cell every 10).
means=""
for ms in 0 1 2 3 4 5 6 7 8 9; do
    m=$("$accumctl" sim --config root/cl.ini --set profile.t_start=6.00$ms |
        awk '/^  roll change [0-9]/ { s += $4; n++ } END { if (n == 2) printf "%.3f", s / n }')
    [ -n "$m" ] || fail "no roll-change peaks from accumctl sim --config root/cl.ini (t_start 6.00$ms)"
    means="$means $m"
done
ref=$(echo $means | awk '{ for (i = 1; i <= NF; i++) s += $i; printf "%.1f", s / NF }')
span=$(echo $means | awk '{ lo = hi = $1; for (i = 2; i <= NF; i++) { if ($i < lo) lo = $i; if ($i > hi) hi = $i }
    printf "%.1f .. %.1f", lo, hi }')
[ -n "$vm" ] || fail "no peak deviations from the closed loop over the buses"
echo "qemu_can: closed loop over Modbus TCP + CAN: peak deviation $vm lbf (the two roll changes: $vm_each);" \
    "in-process sim $ref lbf (mean over the polls' phase; $span lbf)"
# Asserted: within 10 % of the in-process run.
ratio=$(awk -v a="$vm" -v b="$ref" 'BEGIN { printf "%.3f", a / b }')
awk -v r="$ratio" 'BEGIN { exit !(r >= 0.9 && r <= 1.1) }' ||
    fail "the closed loop over the buses gave $vm lbf, ${ratio}x the in-process $ref lbf (outside 0.9 .. 1.1)"
echo "qemu_can: within 10 % of the sim: yes (${ratio}x)"
echo "qemu_can: 1 passed, 0 failed"
