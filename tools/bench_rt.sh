#!/usr/bin/env bash
# bench_rt.sh - the loop's wake-up latency beside cyclictest's, on the same machine in the same
# run: `accumctl run --check-rt` (the bare loop at 1 kHz, SCHED_FIFO 80, memory locked) and
# `cyclictest -m -p 80 -i 1000` for the same number of cycles. Prints both, and the ratios of
# p99 and max (the target: within 1.2x of cyclictest's). A benchmark: it reports, it does not fail
# on a slow machine.
# usage: bench_rt.sh ACCUMCTL [SECONDS]
set -u
a=$1
s=${2:-20}
command -v cyclictest >/dev/null || { echo "bench_rt: cyclictest missing (package rt-tests)"; exit 1; }
echo "== accumctl run --check-rt --seconds $s =="
out=$("$a" run --check-rt --seconds "$s")
echo "$out" | grep -v "^   \|histogram"
lp99=$(sed -n 's/^  wake-up latency .* p99  *\([0-9.]*\)  p99.9.*/\1/p' <<<"$out")
lmax=$(sed -n 's/^  wake-up latency .* max *\([0-9.]*\) us/\1/p' <<<"$out")
echo "== cyclictest -m -p 80 -i 1000 -l $((s * 1000)) -h 2000 =="
cy=$(cyclictest -m -p 80 -i 1000 -l $((s * 1000)) -h 2000 -q 2>&1)
# The histogram: "NNNNNN count" lines, 1 us bins; p99 from them, max from its summary.
read -r cp99 cmax cavg cmin < <(awk '
    /^[0-9]+ +[0-9]+/ { bin[$1 + 0] = $2; n += $2; if ($1 + 0 > top) top = $1 + 0 }
    /^# Max Latencies/ { mx = $4 + 0 }
    /^# Avg Latencies/ { av = $4 + 0 }
    /^# Min Latencies/ { mn = $4 + 0 }
    END { acc = 0; p = 0; for (i = 0; i <= top; i++) { acc += bin[i]; if (acc >= 0.99 * n) { p = i + 1; break } }
          print p, mx, av, mn }' <<<"$cy")
echo "  wake-up latency        min $cmin  avg $cavg  p99 $cp99  max $cmax us"
echo "== the loop against cyclictest =="
awk -v lp="$lp99" -v lm="$lmax" -v cp="$cp99" -v cm="$cmax" 'BEGIN {
    printf "  p99: loop %.1f us, cyclictest %.1f us: %.2fx (target <= 1.2x: %s)\n", lp, cp, lp / cp, lp <= 1.2 * cp ? "met" : "not met"
    printf "  max: loop %.1f us, cyclictest %.1f us: %.2fx (target <= 1.2x: %s)\n", lm, cm, lm / cm, lm <= 1.2 * cm ? "met" : "not met" }'
echo "  machine: $(nproc) CPUs, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1), kernel $(uname -r)"
