#!/usr/bin/env bash
# Every subcommand's --help is its own: each command main.c dispatches (read from its source,
# so a new command without its help fails here) prints a usage naming itself and its own
# options, exit 0, not the top-level text; 'accumctl help X' is 'accumctl X --help'. And
# accumctl --version / -V: the project's version and the source's git revision, "unknown"
# outside a git checkout (firmware/version.cmake run on a folder that is none).
# usage: cli_help.sh ACCUMCTL MAIN_C PROJECT_VERSION SOURCE_DIR CMAKE WORK_DIR
set -u
a=$1
main_c=$2
version=$3
src=$4
cmake=$5
w=$6
rm -rf "$w"
mkdir -p "$w"
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "cli_help: FAIL: $*"; }

# Each command's own options, which its --help must name.
declare -A opts=(
    [sim]="--scenario --preset --config --set --csv --plot --summary-json --realtime --quiet --events --socket --hmi --bus"
    [params]="--ini --modbus-map --can-budget --preset --config --set"
    [paper]="--out --preset --config --set"
    [identify]="--col --si --write --boost-sweep --preset --config --set"
    [tune]="--loop --write --preset --config --set"
    [modbus-read]="--seconds --config --set"
    [run]="--can --node --seconds --config --set --csv --forever --check-rt"
    [status]="--socket" [get]="--socket" [set]="--socket" [ack]="--socket" [mode]="--socket"
    [log]="--socket" [dump]="--socket" [recipe]="--socket list load"
    [record]="--seconds --socket" [watch]="--socket --interval" [trend]="--socket --seconds --png"
    [diff]="--preset"
)
# The commands run_command dispatches, as main.c names them.
cmds=$(sed -n '/^static int run_command/,/^}/p' "$main_c" | grep -o 'strcmp(cmd, "[^"]*")' |
    sed 's/.*"\(.*\)")/\1/' | grep -v -e '^-' -e '^help$' | sort -u)
[ -n "$cmds" ] && ok || bad "no commands found in $main_c"
top=$("$a" --help)
for c in $cmds; do
    if [ -z "${opts[$c]+x}" ]; then
        bad "command '$c' is not in this test's table of options: add it"
        continue
    fi
    out=$("$a" "$c" --help 2>&1)
    rc=$?
    [ $rc -eq 0 ] || bad "accumctl $c --help: exit $rc"
    grep -q "usage: accumctl $c\b" <<<"$out" && ok || bad "accumctl $c --help does not say 'usage: accumctl $c'"
    [ "$out" != "$top" ] && ok || bad "accumctl $c --help prints the top-level help"
    for o in ${opts[$c]}; do
        grep -qF -- "$o" <<<"$out" && ok || bad "accumctl $c --help does not name $o"
    done
    [ "$("$a" "$c" -h 2>&1)" = "$out" ] && ok || bad "accumctl $c -h differs from --help"
    [ "$("$a" help "$c" 2>&1)" = "$out" ] && ok || bad "accumctl help $c differs from $c --help"
done
# The top-level help names every command.
for c in $cmds; do
    grep -qE "(^|[ |])$c( |$)" <<<"$top" && ok || bad "accumctl --help does not name '$c'"
done
"$a" help >/dev/null && [ "$("$a" help)" = "$top" ] && ok || bad "accumctl help differs from --help"
out=$("$a" help no-such 2>&1)
[ $? -eq 2 ] && grep -qF "unknown command 'no-such'" <<<"$out" && ok || bad "help no-such: $out"

# --version and -V.
v=$("$a" --version)
[ $? -eq 0 ] && ok || bad "--version: exit status"
[ "$("$a" -V)" = "$v" ] && ok || bad "-V differs from --version"
re="^accumctl ${version//./\\.} \(git ([^ ]+)\)$"
if [[ $v =~ $re ]]; then
    ok
    rev=${BASH_REMATCH[1]}
    # The revision of this source tree, if it is a checkout of its own (the -dirty mark may
    # have changed since the build).
    top_dir=$(git -C "$src" rev-parse --show-toplevel 2>/dev/null)
    if [ -n "$top_dir" ] && [ "$(realpath "$top_dir")" = "$(realpath "$src")" ]; then
        want=$(git -C "$src" describe --always)
        [ "${rev%-dirty}" = "$want" ] && ok || bad "--version's revision $rev, the tree's $want"
    else
        [ "$rev" = unknown ] && ok || bad "--version's revision $rev outside a checkout"
    fi
else
    bad "--version printed '$v', want 'accumctl $version (git REVISION)'"
fi
# Outside a git checkout, and in a folder inside one that is not its top: "unknown".
mkdir -p "$w/plain"
for d in "$w/plain" "$src/docs"; do
    "$cmake" -DSRC="$d" -DOUT="$w/v.c" -DVERSION=9.8.7 -DGIT="$(command -v git)" \
        -P "$src/firmware/version.cmake" || bad "version.cmake on $d: exit $?"
    grep -qx 'const char accum_revision\[\] = "unknown";' "$w/v.c" && ok ||
        bad "version.cmake on $d: $(grep accum_revision "$w/v.c")"
    grep -qx 'const char accum_version\[\] = "9.8.7";' "$w/v.c" && ok || bad "version.cmake: no 9.8.7"
    rm -f "$w/v.c"
done
# Without git at all.
"$cmake" -DSRC="$src" -DOUT="$w/v.c" -DVERSION=9.8.7 -P "$src/firmware/version.cmake" &&
    grep -qx 'const char accum_revision\[\] = "unknown";' "$w/v.c" && ok || bad "version.cmake without git"

echo "cli_help: $pass passed, $fails failed"
[ $fails -eq 0 ]
