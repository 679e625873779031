#!/usr/bin/env bash
# The command socket's path is the controller's only if nothing else is there (sim --socket, the
# same code as run's sock.path): a regular file or a FIFO there is refused and left as it is; a
# socket that another controller serves is refused, and that controller keeps its socket and
# answers on; a path longer than a socket's address holds (107 characters) is refused before
# anything is done, and the file at its first 107 characters is left alone; a stale socket
# (nobody answers it) is still taken. And --hmi without --socket is refused.
#
# Timing: a server is ready when it answers "state RUN" (no fixed wait), capped at CAP_S, which
# only a hung controller reaches; every accumctl call runs under `timeout` as a cap for a hang.
# The refused runs would otherwise run their 2 s scenario and end.
# usage: refuse_socket.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
CAP_S=60
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
# expect NAME STATUS "FRAGMENT"... -- ARGS...: accumctl ARGS exits STATUS, printing each fragment.
expect() {
    local name=$1 want=$2
    shift 2
    local frags=()
    while [ "$1" != "--" ]; do frags+=("$1"); shift; done
    shift
    local out rc good=1
    out=$(timeout $CAP_S "$a" "$@" 2>&1 </dev/null)
    rc=$?
    [ "$rc" -eq "$want" ] || good=0
    for f in "${frags[@]}"; do grep -qF -- "$f" <<<"$out" || good=0; done
    if [ $good -eq 1 ]; then ok; else
        bad "$name: accumctl $* -> status $rc (want $want), output:"
        echo "$out" | head -20 | sed 's/^/    /'
    fi
}
# kept NAME FILE: FILE still holds "keep".
kept() { [ "$(cat "$2" 2>/dev/null)" = keep ] && ok || bad "$1: $2 was changed or removed"; }
H=(sim --realtime --scenario hold --set sim.hold_time=2 --quiet)

## a file that is not a socket
echo keep >f
expect sock_path_regular_file 1 "--socket f: is a regular file, not a socket; refused" -- \
    "${H[@]}" --socket f
kept sock_path_regular_file_kept f
rm -f fifo
mkfifo fifo
expect sock_path_fifo 1 "--socket fifo: is a FIFO, not a socket; refused" -- "${H[@]}" --socket fifo
[ -p fifo ] && ok || bad "sock_path_fifo_kept: the FIFO was removed"
mkdir -p adir
expect sock_path_directory 1 "--socket adir: is a directory, not a socket; refused" -- \
    "${H[@]}" --socket adir
# Refused before any output is opened: the CSV there is not emptied.
echo keep >run.csv
expect sock_path_csv_untouched 1 "is a regular file, not a socket" -- "${H[@]}" --socket f \
    --csv run.csv
kept sock_path_csv_untouched_kept run.csv

## a socket another controller serves
sock=$w/s.sock
rm -f "$sock"
"$a" sim --realtime --scenario hold --set sim.hold_time=3600 --socket "$sock" --quiet \
    >first.out 2>&1 &
first=$!
end=$((SECONDS + CAP_S))
until [ -S "$sock" ] && timeout $CAP_S "$a" status --socket "$sock" 2>/dev/null |
    grep -q "^state RUN"; do
    if ! kill -0 $first 2>/dev/null || [ $SECONDS -ge $end ]; then
        echo "refuse_socket: FAIL: no server answering at $sock"
        cat first.out
        kill $first 2>/dev/null
        exit 1
    fi
    sleep 0.05
done
ino=$(stat -c %i "$sock")
expect sock_path_served 1 "--socket $sock: another accumctl serves it (a server answers there)" \
    -- "${H[@]}" --socket "$sock"
[ -S "$sock" ] && [ "$(stat -c %i "$sock")" = "$ino" ] && ok ||
    bad "sock_path_served_kept: the first controller's socket was replaced or removed"
expect sock_path_served_first_answers 0 "state RUN" -- status --socket "$sock"
kill $first
wait $first 2>/dev/null
[ ! -e "$sock" ] && ok || bad "sock_path_served_end: the first controller left its socket"
rm -f "$sock"

## a stale socket (a run that ended without removing it): nobody answers, so it is taken
python3 -c 'import socket, sys
s = socket.socket(socket.AF_UNIX)
s.bind(sys.argv[1])
s.close()' "$sock"
[ -S "$sock" ] || bad "sock_path_stale: could not make a stale socket"
expect sock_path_stale 0 -- sim --realtime --scenario hold --set sim.hold_time=0.2 --quiet \
    --socket "$sock"
[ ! -e "$sock" ] && ok || bad "sock_path_stale_end: the socket was left behind"

## a path longer than sun_path holds: 146 characters, and a file at its first 107
d=$w
[ ${#d} -gt 80 ] && d=$(mktemp -d /tmp/refuse_socket.XXXXXX)
dir=$d/$(printf 'd%.0s' $(seq $((89 - ${#d}))))
mkdir -p "$dir"
long=$dir/$(printf 's%.0s' $(seq 55))
cut=${long:0:107}
echo keep >"$cut"
[ ${#long} -eq 146 ] || bad "sock_path_too_long: the path is ${#long} characters, not 146"
expect sock_path_too_long 2 "146 characters, longer than the 107 a Unix socket's path can hold" \
    -- "${H[@]}" --socket "$long"
kept sock_path_too_long_cut_kept "$cut"
[ ! -e "$long" ] && ok || bad "sock_path_too_long: something was made at the long path"
[ "$d" != "$w" ] && rm -rf "$d"

## --hmi without --socket
expect sim_hmi_without_socket 2 "--hmi needs --socket PATH" -- \
    sim --scenario hold --set sim.hold_time=1 --quiet --hmi

echo "refuse_socket: $pass passed, $fails failed"
[ $fails -eq 0 ]
