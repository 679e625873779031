#!/usr/bin/env bash
# fuzz/run.sh BUILD_DIR [SECONDS] [NAME...] - runs each libFuzzer target of BUILD_DIR (configured
# with clang and -DACCUM_FUZZ=ON) for SECONDS (60) on its seed corpus, with ASan and UBSan (and
# libFuzzer's leak check). New inputs go to BUILD_DIR/fuzz-corpus/NAME, never to the checked-in
# corpus. A crash, a leak, a timeout or a sanitizer report fails the run; the input that caused
# it is kept in BUILD_DIR/fuzz-artifacts/ and its path printed, to be added to
# fuzz/regressions/NAME/ (replayed by ctest from then on) once the bug is fixed.
set -u
here=$(cd "$(dirname "$0")" && pwd)
build=$1
secs=${2:-60}
shift $(($# >= 2 ? 2 : $#))
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(ini param ctlsock can modbus regmap_cfg hmi identify)
fails=0
for n in "${names[@]}"; do
    bin=$build/fuzz/fuzz_$n
    if [ ! -x "$bin" ]; then
        echo "fuzz: $bin is missing (configure with CC=clang -DACCUM_FUZZ=ON)" >&2
        exit 2
    fi
    work=$build/fuzz-corpus/$n
    art=$build/fuzz-artifacts/$n
    mkdir -p "$work" "$art"
    log=$build/fuzz-$n.log
    dict=()
    [ -f "$here/dict/$n.dict" ] && dict=(-dict="$here/dict/$n.dict")
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
        "$bin" "${dict[@]}" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
        -print_final_stats=1 -artifact_prefix="$art/" "$work" "$here/corpus/$n" >"$log" 2>&1
    rc=$?
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1)
    if [ $rc -eq 0 ]; then
        echo "fuzz_$n: ${secs} s, ${runs:-?} inputs, ${cov:-cov: ?}, no finding"
    else
        fails=$((fails + 1))
        echo "fuzz_$n: FAILED (status $rc) after ${runs:-?} inputs; the log's end:"
        grep -E "ERROR|SUMMARY|invariant|runtime error|Test unit written|leak" "$log" | head -20 |
            sed 's/^/    /'
        ls "$art" | sed "s|^|    reproducer: $art/|"
    fi
done
[ $fails -eq 0 ] && echo "fuzz: ${#names[@]} targets, no finding" || echo "fuzz: $fails of ${#names[@]} targets failed"
[ $fails -eq 0 ]
