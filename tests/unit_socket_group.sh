#!/usr/bin/env bash
# The command socket's permissions as the unit sets them up: the daemon an unprivileged user
# (uid 65534) in group G, its socket in a directory it owns with the unit's
# RuntimeDirectoryMode=0755, sock.group = G. The socket is 0660 and G's; a client of another uid
# in G connects (accumctl status), one outside G gets "Permission denied". With the old unit's
# 0750 directory (here the daemon's own group, as root:root was), the member of G is refused
# too: the mode that defeated sock.group. G is dialout (the accumctl user is in it). Needs root
# for setpriv; skips (77) without.
# usage: unit_socket_group.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
[ "$(id -u)" -eq 0 ] && command -v setpriv >/dev/null || {
    echo "unit_socket_group: SKIP: needs root and setpriv (util-linux) to play the users"
    exit 77
}
g=dialout
gid=$(getent group $g | cut -d: -f3)
[ -n "$gid" ] || { echo "unit_socket_group: SKIP: no group $g"; exit 77; }
rm -rf "$w"
mkdir -p "$w/bin" "$w/run0755" "$w/run0750" "$w/cwd"
chmod 0755 "$w"
cp "$a" "$w/bin/accumctl"
cp "$(dirname "$a")/accumlab" "$w/bin/accumlab" # accumctl sim runs it from its own folder
chmod 0755 "$w/bin" "$w/bin/accumctl" "$w/bin/accumlab"
# The daemon's user must reach its programs and its socket's directory: under a folder only
# root may enter (a clone in mktemp -d's 0700 folder) it cannot, and the test cannot tell it.
setpriv --reuid=65534 --regid=65534 --clear-groups -- test -x "$w/bin/accumlab" || {
    echo "unit_socket_group: SKIP: uid 65534 cannot reach $w (a folder above it is closed to it)"
    exit 77
}
chown 65534:65534 "$w/run0755" "$w/run0750" "$w/cwd"
chmod 0755 "$w/run0755"
chmod 0750 "$w/run0750"
fail() { echo "unit_socket_group: FAIL: $*"; for p in ${pids:-}; do kill "$p" 2>/dev/null; done; exit 1; }
daemon() { # daemon DIR: the controller as uid 65534 in G, its socket DIR/accumctl.sock
    (cd "$w/cwd" && exec setpriv --reuid=65534 --regid=65534 --groups="$gid" -- "$w/bin/accumctl" sim \
        --realtime --scenario hold --set sim.hold_time=3600 --socket "$1/accumctl.sock" \
        --set sock.group=$g >"$1.out" 2>&1) &
    pids="${pids:-} $!"
    for _ in $(seq 100); do
        [ -S "$1/accumctl.sock" ] && return 0
        sleep 0.1
    done
    fail "no socket in $1: $(cat "$1.out")"
}
client() { # client DIR GROUPS...: accumctl status as uid 65533
    local d=$1
    shift
    setpriv --reuid=65533 --regid=65533 "$@" -- "$w/bin/accumctl" status --socket "$d/accumctl.sock" 2>&1
}
daemon "$w/run0755"
daemon "$w/run0750"
sleep 0.5
m=$(stat -c '%a %G' "$w/run0755/accumctl.sock")
echo "unit_socket_group: the socket: mode $m; its directory $(stat -c '%a %U:%G' "$w/run0755")"
[ "$m" = "660 $g" ] || fail "the socket is '$m', not '660 $g'"
out=$(client "$w/run0755" --groups="$gid") || fail "a member of $g cannot connect: $out"
echo "unit_socket_group: member of $g, directory 0755: connects ($(echo "$out" | head -1))"
out=$(client "$w/run0755" --clear-groups) && fail "a user outside $g connected: $out"
echo "$out" | grep -q "Permission denied" || fail "outside $g: not 'Permission denied': $out"
echo "unit_socket_group: outside $g, directory 0755: $(echo "$out" | head -1)"
out=$(client "$w/run0750" --groups="$gid") && fail "the old 0750 directory let a member in?"
echo "$out" | grep -q "Permission denied" || fail "0750: not 'Permission denied': $out"
echo "unit_socket_group: member of $g, directory 0750 (the old unit): $(echo "$out" | head -1)"
for p in $pids; do kill "$p" 2>/dev/null; done
wait 2>/dev/null
echo "unit_socket_group: 1 passed, 0 failed"
