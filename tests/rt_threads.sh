#!/usr/bin/env bash
# Only the loop is real-time, in a running controller: accumctl sim --realtime --rt (accumctl
# run's real-time set-up, rt_setup, at the same point of the start) with the command socket and
# the HMI, rt.cpu the last CPU. Every thread of the process read back from /proc/PID/task/*:
# the policy (stat field 41), the real-time priority (field 40) and Cpus_allowed_list. The
# loop (the main thread) must be SCHED_FIFO 80 on rt.cpu alone; every other thread (accum-sock,
# accum-hmi, accum-recorder, ...) SCHED_OTHER at 0 on CPUs without rt.cpu (when there is
# another CPU). Without
# the privilege for SCHED_FIFO (not root, no CAP_SYS_NICE) it skips (77) and says so; as root a
# loop that is not FIFO fails. accumctl run itself needs CAN, which this kernel lacks: qemu_can
# checks the same in the VM. --rt without --realtime is refused (exit 2).
# usage: rt_threads.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
fail() { echo "rt_threads: FAIL: $*"; [ -n "${pid:-}" ] && kill "$pid" 2>/dev/null; exit 1; }

"$a" sim --rt --scenario hold >refuse.out 2>&1
r=$?
[ $r -eq 2 ] && grep -q -- "--rt needs --realtime" refuse.out ||
    fail "sim --rt without --realtime: exit $r, $(cat refuse.out)"

# expand LIST: "0-2,5" -> "0 1 2 5"
expand() {
    echo "$1" | tr ',' '\n' | awk -F- 'NF { e = NF > 1 ? $2 : $1; for (c = $1; c <= e; c++) printf "%d ", c }'
}
mine=$(awk '/^Cpus_allowed_list:/ { print $2 }' /proc/self/status)
cpus=$(expand "$mine")
ncpu=$(echo $cpus | wc -w)
loop_cpu=$(echo $cpus | awk '{ print $NF }')
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])') ||
    fail "no free port"
"$a" sim --realtime --rt --scenario hold --set sim.hold_time=3600 --socket "$w/s.sock" --hmi \
    --set hmi.port="$port" --events "$w/ev.log" --set rt.cpu="$loop_cpu" >sim.out 2>sim.err &
pid=$!
# Up: the command socket answers, the HMI's thread is there, and the real-time set-up, which
# comes after both, has said what it did.
up=0
for _ in $(seq 200); do
    if "$a" status --socket "$w/s.sock" >/dev/null 2>&1 && grep -qx accum-hmi /proc/$pid/task/*/comm 2>/dev/null &&
        grep -q '^sim: real-time:' sim.err; then
        up=1
        break
    fi
    kill -0 $pid 2>/dev/null || break
    sleep 0.1
done
[ $up -eq 1 ] || fail "the sim did not come up: $(cat sim.err)"
echo "rt_threads: $(grep '^sim: real-time:' sim.err)"
fifo_ok=1
grep -q "SCHED_FIFO priority 80" sim.err || fifo_ok=0
bad=0
n=0
echo "rt_threads: thread          policy       prio  CPUs (loop CPU $loop_cpu of $mine)"
for t in /proc/$pid/task/*; do
    tid=${t##*/}
    stat=$(cat "$t/stat" 2>/dev/null) || continue
    rest=${stat##*) }
    # After the name: field 3 is the first; policy is field 41, rt_priority field 40.
    pol=$(echo "$rest" | awk '{ print $39 }')
    prio=$(echo "$rest" | awk '{ print $38 }')
    name=$(cat "$t/comm")
    list=$(awk '/^Cpus_allowed_list:/ { print $2 }' "$t/status")
    pname=$([ "$pol" = 0 ] && echo SCHED_OTHER || { [ "$pol" = 1 ] && echo SCHED_FIFO || echo "policy $pol"; })
    printf 'rt_threads: %-15s %-12s %4s  %s\n' "$name" "$pname" "$prio" "$list"
    n=$((n + 1))
    if [ "$tid" = "$pid" ]; then
        if [ $fifo_ok -eq 1 ]; then
            [ "$pol" = 1 ] && [ "$prio" = 80 ] && [ "$list" = "$loop_cpu" ] ||
                { echo "rt_threads: the loop is not SCHED_FIFO 80 on CPU $loop_cpu alone"; bad=1; }
        fi
    else
        [ "$pol" = 0 ] && [ "$prio" = 0 ] || { echo "rt_threads: $name is not SCHED_OTHER 0"; bad=1; }
        if [ "$ncpu" -gt 1 ] && expand "$list" | grep -qw "$loop_cpu"; then
            echo "rt_threads: $name may run on the loop's CPU $loop_cpu"
            bad=1
        fi
    fi
done
for need in accum-sock accum-hmi accum-recorder; do
    grep -qx "$need" /proc/$pid/task/*/comm || { echo "rt_threads: no $need thread"; bad=1; }
done
kill $pid
wait $pid 2>/dev/null
pid=
[ $bad -eq 0 ] || fail "a thread's policy or CPUs (above)"
if [ $fifo_ok -eq 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then
        fail "root, and the loop did not get SCHED_FIFO: $(grep '^sim: real-time:' sim.err)"
    fi
    echo "rt_threads: SKIP: SCHED_FIFO not granted (not root, no CAP_SYS_NICE); the $((n - 1)) other threads are ordinary"
    exit 77
fi
[ "$ncpu" -gt 1 ] || echo "rt_threads: one CPU: the other threads share it with the loop"
echo "rt_threads: $n threads: the loop SCHED_FIFO 80 on CPU $loop_cpu, the $((n - 1)) others SCHED_OTHER 0 off it"
echo "rt_threads: 1 passed, 0 failed"
