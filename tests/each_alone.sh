#!/usr/bin/env bash
# each_alone.sh BUILD_DIR [EXCLUDE] - every ctest test run alone (ctest -R '^NAME$'), and every
# case of each cmocka program alone (ACCUM_TEST_FILTER=CASE, tests/check.h), in the test's own
# working directory and environment: no test may need another to have run before it. EXCLUDE
# is a ctest -E regex, by default the tests the normal run leaves out (qemu_can needs a VM,
# fresh_clone and install_deb_package build and install a copy). Prints
#   N tests, M cases, all passed alone
# or names each failure, exit 1. Not a ctest test: it runs the whole suite once more, one test
# at a time (about twice as long as ctest -j2).
set -uo pipefail
build=${1:?usage: each_alone.sh BUILD_DIR [EXCLUDE]}
exclude=${2:-qemu|fresh_clone|deb_package}
build=$(cd "$build" && pwd)
log=$(mktemp -d)
trap 'rm -rf "$log"' EXIT

# The tests, and for each program that is a cmocka test (one of tests/, no arguments): its
# path, working directory and environment, from ctest's own description of them.
ctest --test-dir "$build" --show-only=json-v1 -E "$exclude" >"$log/tests.json" || exit 2
python3 - "$log/tests.json" "$build/tests" >"$log/tests.tsv" <<'EOF' || exit 2
import json, os, sys
doc = json.load(open(sys.argv[1]))
for t in doc["tests"]:
    cmd = t.get("command") or []
    props = {p["name"]: p["value"] for p in t.get("properties", [])}
    env = props.get("ENVIRONMENT", [])
    wd = props.get("WORKING_DIRECTORY", "")
    cmocka = (len(cmd) == 1 and os.path.dirname(cmd[0]) == sys.argv[2]
              and os.path.basename(cmd[0]).startswith("test_"))
    print("\x1f".join([t["name"], cmd[0] if cmocka else "", wd, " ".join(env)]))
EOF

n_tests=0 n_cases=0
failed=()
while IFS=$'\x1f' read -r name prog wd env; do
    n_tests=$((n_tests + 1))
    if ! ctest --test-dir "$build" -R "^${name}\$" --output-on-failure >"$log/t.out" 2>&1 ||
        ! grep -q "tests passed" "$log/t.out"; then
        failed+=("test $name")
        echo "FAILED alone: test $name" >&2
        sed 's/^/    /' "$log/t.out" | tail -40 >&2
    fi
    [ -n "$prog" ] || continue
    # A program whose main is not accum_run_tests ignores ACCUM_TEST_LIST and runs its cases.
    cases=$(cd "${wd:-$build/tests}" && ACCUM_TEST_LIST=1 "$prog" 2>&1)
    if [ $? -ne 0 ] || grep -q '^\[' <<<"$cases"; then
        failed+=("test $name: its cases not listed (its main is not accum_run_tests)")
        continue
    fi
    for c in $cases; do
        n_cases=$((n_cases + 1))
        # shellcheck disable=SC2086 # the environment is ctest's NAME=VALUE list
        if ! (cd "${wd:-$build/tests}" && env $env ACCUM_TEST_FILTER="$c" "$prog") >"$log/c.out" 2>&1 ||
            ! grep -q '\[  PASSED  \] 1 test(s)\.' "$log/c.out"; then
            failed+=("case $name/$c")
            echo "FAILED alone: case $c of $name" >&2
            sed 's/^/    /' "$log/c.out" | tail -40 >&2
        fi
    done
done <"$log/tests.tsv"

if [ ${#failed[@]} -eq 0 ]; then
    echo "$n_tests tests, $n_cases cases, all passed alone"
    exit 0
fi
echo "$n_tests tests, $n_cases cases; failed alone (${#failed[@]}):"
printf '  %s\n' "${failed[@]}"
exit 1
