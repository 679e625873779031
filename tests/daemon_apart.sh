#!/usr/bin/env bash
# The daemon apart from the lab: accumctl (the program accumctl run is) defines none of the
# functions or data of the lab's library (sim scenarios, replay, paper, tune, identify, trend,
# the gnuplot runner) nor of the simulated plant's binding and the device simulators, read from
# the libraries themselves with nm; and the lab's commands still run, through accumlab.
# usage: daemon_apart.sh ACCUMCTL LIBACCUMLABLIB.a LIBACCUMSIMBIND.a LIBPLANT.a
a=$1
pass=0 failn=0
ok() { pass=$((pass + 1)); }
bad() { echo "daemon_apart: FAIL: $*"; failn=$((failn + 1)); }
defined() { nm --defined-only -g "$@" 2>/dev/null | awk 'NF == 3 { print $3 }' | sort -u; }
have=$(defined "$a")
[ -n "$have" ] && ok || bad "no symbols read from $a"
for lib in "$2" "$3" "$4"; do
    syms=$(defined "$lib")
    [ -n "$syms" ] && ok || { bad "no symbols read from $lib"; continue; }
    both=$(comm -12 <(echo "$have") <(echo "$syms"))
    if [ -z "$both" ]; then
        ok
        echo "daemon_apart: $(basename "$lib"): none of its $(echo "$syms" | wc -l) symbols in accumctl"
    else
        bad "accumctl links $(basename "$lib"): $(echo "$both" | head -5 | tr '\n' ' ')"
    fi
done
# No program started by the daemon but accumlab in its own place (execv): no gnuplot runner
# (posix_spawnp), no shell (system, popen).
spawn=$(nm -u "$a" | grep -wE "posix_spawnp?|system|popen" | tr '\n' ' ')
[ -z "$spawn" ] && ok || bad "accumctl starts programs: $spawn"
# The lab's commands run through accumctl (it hands them to accumlab beside it).
out=$("$a" sim --set profile.count=1 --quiet 2>&1) && ok || bad "accumctl sim: $out"
"$a" paper --help | grep -q "usage: accumctl paper" && ok || bad "accumctl paper --help"
"$a" help tune | grep -q "usage: accumctl tune" && ok || bad "accumctl help tune"
# Without accumlab beside it, a lab command says where it looked, exit 1.
t=$(mktemp -d)
cp "$a" "$t/accumctl"
out=$("$t/accumctl" sim 2>&1)
rc=$?
[ "$rc" -eq 1 ] && grep -q "sim is the lab's command, run by $t/accumlab" <<<"$out" && ok ||
    bad "accumctl sim without accumlab: exit $rc: $out"
"$t/accumctl" params >/dev/null 2>&1 && ok || bad "accumctl params without accumlab"
rm -rf "$t"
echo "daemon_apart: $pass passed, $failn failed"
[ "$failn" -eq 0 ]
