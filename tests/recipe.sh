#!/usr/bin/env bash
# Named recipes over the command socket of a running sim: recipe list names the NAME.ini files
# of recipe.dir; recipe load NAME sets the live parameters a recipe changes as SIGHUP's reload
# does, all or nothing: two limits that hold only together are set together, a recipe that
# breaks a cross-parameter limit or has a value out of range changes nothing; a restart-only
# parameter is reported, not set; bad names, missing files, a FIFO and a folder are refused
# without waiting; the sets are events in the log; a later SIGHUP reads the configuration's own
# sources again.
# usage: recipe.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w/recipes"
cd "$w" || exit 1
sock=$w/r.sock
ev=$w/events.log
pass=0
fails=0
CAP_S=60
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "recipe: FAIL: $*"; }
check() { # check WANT_STATUS "FRAGMENT"... -- ARGS...
    local want=$1; shift
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc good=1
    out=$(timeout 20 "$a" "$@" --socket "$sock" 2>&1); rc=$?
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "accumctl $* -> status $rc (want $want), output:"
        echo "$out" | sed 's/^/    /'
    fi
}
eventually() { # eventually "FRAGMENT" -- ARGS...: asked again until the output has it (CAP_S)
    local frag=$1
    shift 2
    local end=$((SECONDS + CAP_S))
    until "$a" "$@" --socket "$sock" 2>&1 | grep -qF -- "$frag"; do
        [ $SECONDS -ge $end ] && break
        sleep 0.05
    done
    check 0 "$frag" -- "$@"
}
r=$w/recipes
printf '[pid]\nkp = 0.004\n[tension]\nki = 2\n' >"$r/good.ini"
# the defaults are -200 .. 4000 lbf: min 5000 holds only with max 8000
printf '[sup.load_cell]\nmin = 5000\nmax = 8000\n' >"$r/together.ini"
printf '[plant]\nleakage = 0.006\n[pid]\nkp = 0.005\n' >"$r/restart.ini"
printf 'p_ref_min = 900\np_ref_max = 800\n[pid]\nkp = 0.0066\n' >"$r/crossed.ini"
printf '[pid]\nkp = -1\n' >"$r/range.ini"
printf '[pid]\nkp = 0.001\n' >"$r/.hidden.ini"
printf 'not a recipe\n' >"$r/notes.txt"
mkdir "$r/folder.ini"
mkfifo "$r/fifo.ini"

"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --set "recipe.dir=$r" \
    --socket "$sock" --events "$ev" --quiet >"$w/sim.out" &
sim=$!
end=$((SECONDS + CAP_S))
until [ -S "$sock" ] && "$a" status --socket "$sock" 2>/dev/null | grep -q "^state RUN"; do
    if ! kill -0 $sim 2>/dev/null || [ $SECONDS -ge $end ]; then
        echo "recipe: FAIL: no server answering at $sock"
        kill $sim 2>/dev/null
        exit 1
    fi
    sleep 0.05
done

out=$("$a" recipe list --socket "$sock"); rc=$?
want="crossed
good
range
restart
together
ok 5 recipes in $r"
[ $rc -eq 0 ] && [ "$out" = "$want" ] && ok || bad "recipe list: exit $rc:
$out"
check 0 "recipe good: pid.kp 0.0022 1/psi -> 0.004 1/psi" "recipe good: tension.ki 1.5 psi/(lbf*s) -> 2 psi/(lbf*s)" \
    "recipe good: 2 live parameters set (applied at tick " "ok recipe good loaded" -- recipe load good
check 0 "pid.kp = 0.004 1/psi" -- get pid.kp
check 0 "recipe together: 2 live parameters set (applied at tick " -- recipe load together
check 0 "sup.load_cell.min = 5000 lbf" -- get sup.load_cell.min
check 0 "recipe restart: plant.leakage changed (0.005 in3/(s*psi) -> 0.006 in3/(s*psi)): restart-only, not set" \
    "recipe restart: 1 live parameter set" -- recipe load restart
check 0 "plant.leakage = 0.005 in3/(s*psi)" -- get plant.leakage
check 0 "pid.kp = 0.005 1/psi" -- get pid.kp
# Refused whole: pid.kp keeps 0.005.
check 1 "recipe crossed: refused, nothing changed (p_ref_min, p_ref_max, pid.kp): p_ref_min: must be below p_ref_max" \
    "error: recipe crossed: refused" -- recipe load crossed
check 1 "recipe range: refused, nothing changed" "range.ini:2: pid.kp: -1 1/psi is out of range" \
    -- recipe load range
check 0 "pid.kp = 0.005 1/psi" -- get pid.kp
check 1 "recipe no-such: $r/no-such.ini: No such file or directory" -- recipe load no-such
check 1 "not a recipe name: only letters, digits" -- recipe load sub/range
check 1 "not a recipe name: it begins with '.'" -- recipe load ../range
check 1 "not a recipe name: it begins with '.'" -- recipe load .hidden
check 1 "folder.ini: not a regular file" -- recipe load folder
check 1 "fifo.ini: not a regular file" -- recipe load fifo
check 2 "recipe takes 'list' or 'load NAME'" -- recipe
check 2 "recipe takes 'list' or 'load NAME'" -- recipe load
check 2 "recipe takes 'list' or 'load NAME'" -- recipe load a b
check 2 "recipe takes 'list' or 'load NAME'" -- recipe unload good
# The dump shows what the recipes set.
out=$("$a" dump --socket "$sock")
grep -qx 'kp = 0.005 1/psi' <<<"$out" && grep -qx 'ki = 2 psi/(lbf\*s)' <<<"$out" && ok ||
    bad "dump after the recipes: $(grep -E '^(kp|ki) =' <<<"$out")"
# Each set is an event.
eventually "SET pid.kp = 0.004 1/psi (recipe good, socket, user $(id -un) uid $(id -u))" -- log 64
eventually "SET sup.load_cell.max = 8000 lbf" -- log 64
# SIGHUP reads the configuration's sources again: the recipes' values go.
kill -HUP $sim
eventually "pid.kp = 0.0022 1/psi" -- get pid.kp
kill $sim
wait $sim 2>/dev/null
echo "recipe: $pass passed, $fails failed"
[ $fails -eq 0 ]
