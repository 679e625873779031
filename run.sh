#!/usr/bin/env bash
# run.sh - set up, build and run accumctl on Debian 12.
#
#   ./run.sh demo    install what is missing, build, run the closed-loop roll change against the
#                    simulated plant (the full strategy, then the paper's practice), print the
#                    summaries, write out/roll-change*.{csv,json,png}
#   ./run.sh test    install what is missing, build (warnings as errors) and run every test, in
#                    the normal build and in the AddressSanitizer + UBSan build; the threads'
#                    exchanges under ThreadSanitizer; each fuzzer for FUZZ_SECONDS (60) with
#                    clang's libFuzzer; check formatting
#   ./run.sh paper   the papers' figures recomputed from the presets, with plots (out/paper/)
#   ./run.sh bench   the simulation benchmark: real-time factor, steps/s, convergence
#   ./run.sh bench-control   the control benchmark: every strategy on every scenario
#   ./run.sh bench-robust    the robustness suite: the strategies on plant-only conditions
#                    (sensors, spans, weight, valve, friction, supply...), three roll changes
#                    each, the targets met/MISSED; plots of the three worst (out/robust/)
#   ./run.sh bench-wiring    the wirings side by side: Modbus or CANopen sensors, the valve in
#                    spool or p/Q control, on the nominal roll change and four mismatches, with
#                    the CAN bus load and the recommended wiring
#   ./run.sh bench-fieldbus  Modbus TCP poll rate vs bare libmodbus; the CAN master's tick cost
#   ./run.sh bench-rt [S]    the loop's wake-up latency beside cyclictest's (rt-tests), S s (20)
#   ./run.sh soak [HOURS]    the simulated soak: HOURS (default 24, at least 0.14) of roll changes,
#                    drifting speed and friction and sensor dropouts at full simulation speed;
#                    figures per hour (under 2 h, per half), the stability verdict (out/soak.csv)
#   ./run.sh deps    only install the Debian packages
#   ./run.sh build   only build (build/)
set -euo pipefail
# Everything below is relative to the clone, whatever the caller's directory; each program makes
# the folder it writes into (out/, out/paper/, out/bench/).
cd "$(dirname "$0")"

# systemd: its pkg-config file names the unit and sysusers.d directories the install uses, and
# systemd-analyze checks the installed unit (unit_hardening).
PKGS_BUILD=(gcc libc6-dev make cmake pkg-config libinih-dev libmodbus-dev libsystemd-dev gnuplot-nox
            systemd)
# python3-pymodbus's server imports serial and serial_asyncio, which it only recommends;
# rt-tests is bench-rt's, which the fresh_clone test runs.
PKGS_TEST=(libcmocka-dev clang-format socat mbpoll python3-pymodbus python3-serial
           python3-serial-asyncio qemu-system-x86 busybox-static valgrind clang libclang-rt-14-dev
           rt-tests)

# The tests whose threads meet the loop's: the Modbus I/O threads (test_modbus, modbus_devsim),
# the command socket's server (test_live, ctlsock, sock_clients, fuzz_ctlsock), the signal
# handlers, run in any thread (sim_signals), the HMI server (hmi, its refusals hmi_*, its panel
# tests hmi_panel_*, test_hmi, fuzz_hmi), the event logger (test_supervisor), the simulated
# Modbus device's thread (bus_lockstep), the flight recorder's readers (test_recorder,
# recorder_record).
TSAN_TESTS='^(test_modbus|modbus_devsim|test_live|ctlsock|sock_clients|sim_signals|fuzz_ctlsock|hmi|hmi_(enum|bool|number|clients|idle|map)|hmi_panel_(export|ack|mode|off)|test_hmi|fuzz_hmi|test_supervisor|bus_lockstep|test_recorder|recorder_record)$'

install_missing() {
    local missing=()
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
            missing+=("$p")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "run.sh: installing ${missing[*]}"
    local sudo=()
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null; then
            sudo=(sudo)
        else
            echo "run.sh: need root (or sudo) to run: apt-get install -y ${missing[*]}" >&2
            exit 1
        fi
    fi
    "${sudo[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
}

build() { # build DIR [cmake options...]
    local dir=$1; shift
    cmake -S . -B "$dir" -DACCUM_WERROR=ON "$@" >/dev/null
    cmake --build "$dir" -j"$(nproc)" >/dev/null
}

cmd=${1:-demo}
case "$cmd" in
deps)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    ;;
build)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ;;
demo)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    echo "== roll change, the full strategy (compensation, adaptation, scheduling) =="
    ./build/firmware/accumctl sim --scenario roll-change --set strategy=full \
        --csv out/roll-change.csv --summary-json out/roll-change.json --plot out/roll-change.png
    echo
    echo "== the same roll change, the paper's practice (780 psi + 165 psi boost) =="
    ./build/firmware/accumctl sim --scenario roll-change --set strategy=paper \
        --csv out/roll-change-paper.csv --summary-json out/roll-change-paper.json \
        --plot out/roll-change-paper.png
    echo
    m=$(sed -n 's/.*"peak_dev_lbf": \([0-9.]*\).*/\1/p' out/roll-change.json)
    p=$(sed -n 's/.*"peak_dev_lbf": \([0-9.]*\).*/\1/p' out/roll-change-paper.json)
    awk -v m="$m" -v p="$p" 'BEGIN { printf "peak tension deviation: full %.1f lbf, paper %.1f lbf (%.1fx lower)\n", m, p, p / m }'
    ;;
paper)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ./build/firmware/accumctl paper --out out/paper
    ;;
bench)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ./build/tools/bench_sim
    ;;
bench-control)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ./build/tools/bench_roll_change out/bench
    ;;
bench-robust)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ./build/tools/bench_roll_change --suite robust out/robust
    ;;
bench-wiring)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    build build
    ./build/tools/bench_roll_change --suite wiring out/wiring
    ;;
bench-fieldbus)
    install_missing "${PKGS_BUILD[@]}"
    build build
    ./build/tools/bench_modbus
    ./build/tools/bench_can
    ;;
bench-rt)
    install_missing "${PKGS_BUILD[@]}" rt-tests
    build build
    tools/bench_rt.sh build/firmware/accumctl "${2:-20}"
    ;;
soak)
    install_missing "${PKGS_BUILD[@]}"
    build build
    ./build/tools/accum_soak --hours "${2:-24}" --check --csv out/soak.csv
    ;;
test)
    install_missing "${PKGS_BUILD[@]}" "${PKGS_TEST[@]}"
    echo "== format check (clang-format) =="
    clang-format --dry-run --Werror $(git ls-files '*.c' '*.h' 2>/dev/null || find . -name '*.[ch]' -not -path './build*')
    echo "== unit sizes only in common/units.h =="
    tools/check_units.sh
    echo "== normal build =="
    build build
    (cd build && ctest --output-on-failure)
    echo "== AddressSanitizer + UndefinedBehaviorSanitizer build =="
    build build-asan -DACCUM_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
    (cd build-asan && ctest --output-on-failure)
    echo "== ThreadSanitizer build: the I/O threads, the command socket and the HMI beside the loop =="
    build build-tsan -DACCUM_TSAN=ON
    (cd build-tsan && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
        ctest --output-on-failure -R "$TSAN_TESTS")
    echo "== fuzzers (clang, libFuzzer, ASan + UBSan), ${FUZZ_SECONDS:-60} s each =="
    CC=clang build build-fuzz -DACCUM_FUZZ=ON -DACCUM_TESTS=OFF
    fuzz/run.sh build-fuzz "${FUZZ_SECONDS:-60}"
    ;;
*)
    echo "usage: ./run.sh demo|test|paper|bench|bench-control|bench-robust|bench-wiring|bench-fieldbus|bench-rt|soak|deps|build" >&2
    exit 2
    ;;
esac
