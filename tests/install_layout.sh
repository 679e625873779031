#!/usr/bin/env bash
# cmake --install --prefix PREFIX into a DESTDIR lays out, with GNUInstallDirs' rules for that
# prefix: the binary in PREFIX/bin; the example configuration in SYSCONFDIR/accumctl (/etc for
# the prefix /usr, PREFIX/etc otherwise); the templated unit accumctl@.service in systemd's
# unit directory (systemd.pc's for /usr, PREFIX/lib/systemd/system otherwise) and the sysusers.d
# entry for the accumctl user beside it; the README and the docs. The unit runs the installed
# binary on SYSCONFDIR/accumctl/%i.ini with nothing else on its command line (the CAN interface
# and the node ids are the configuration's), as a notify service with the watchdog, as the
# user accumctl with CAP_SYS_NICE and CAP_IPC_LOCK alone, hardened, its directories managed by
# systemd; every @VAR@ was replaced. The installed configuration loads, names a CAN interface,
# and puts its socket and event log in the unit's RuntimeDirectory and LogsDirectory.
# The prefix is given at install time (--prefix), not at configure time: the unit follows it.
# usage: install_layout.sh BUILD_DIR WORK_DIR PREFIX
set -u
b=$1
w=$2
prefix=$3
rm -rf "$w"
mkdir -p "$w/root"
log=$w/install.log
w=$w/root
fail() { echo "install_layout $prefix: FAIL: $*"; exit 1; }
DESTDIR=$w cmake --install "$b" --prefix "$prefix" >"$log" 2>&1 ||
    fail "cmake --install --prefix $prefix (see $log)"
pcvar() { pkg-config --variable="$1" systemd 2>/dev/null; }
if [ "$prefix" = /usr ]; then
    etc=/etc
    unitdir=$(pcvar systemdsystemunitdir)
    unitdir=${unitdir:-/usr/lib/systemd/system}
    sysusersdir=$(pcvar sysusersdir)
    sysusersdir=${sysusersdir:-/usr/lib/sysusers.d}
else
    etc=$prefix/etc
    unitdir=$prefix/lib/systemd/system
    sysusersdir=$prefix/lib/sysusers.d
fi
bin=$w$prefix/bin/accumctl
ini=$w$etc/accumctl/accumctl.ini
unit=$w$unitdir/accumctl@.service
sysusers=$w$sysusersdir/accumctl.conf
[ -x "$bin" ] || fail "no $bin"
[ -x "$w$prefix/bin/accumlab" ] || fail "no accumlab beside accumctl (accumctl sim runs it)"
[ -f "$ini" ] || fail "no $ini ($(cd "$w" && find . -name accumctl.ini))"
[ -f "$unit" ] || fail "no $unit ($(cd "$w" && find . -name 'accumctl*.service'))"
[ -f "$sysusers" ] || fail "no $sysusers"
[ -f "$w$prefix/share/doc/accumctl/README.md" ] || fail "no README under share/doc/accumctl"
[ -f "$w$prefix/share/doc/accumctl/docs/deploying.md" ] || fail "no docs/deploying.md under share/doc/accumctl"
# Nothing outside the prefix but the configuration and (for /usr) systemd's directory.
stray=$(cd "$w" && find . -type f | sed 's/^\.//' | grep -v "^$prefix/" | grep -v "^$etc/accumctl/" |
    grep -v "^$unitdir/" || true)
[ -z "$stray" ] || fail "files outside the prefix: $stray"
grep -q '^u accumctl ' "$sysusers" || fail "the sysusers.d entry makes no user accumctl"
grep -q '@[A-Z_]*@' "$unit" && fail "the unit keeps a placeholder: $(grep '@[A-Z_]*@' "$unit")"
want="ExecStart=$prefix/bin/accumctl run --forever --config $etc/accumctl/%i.ini"
grep -qx "$want" "$unit" ||
    fail "the unit's ExecStart is not '$want': $(grep '^ExecStart=' "$unit")"
for k in "Type=notify" "WatchdogSec=2" "Restart=on-failure" "User=accumctl" "Group=accumctl" \
    "NoNewPrivileges=yes" "ProtectSystem=strict" "ProtectHome=yes" "PrivateTmp=yes" \
    "CapabilityBoundingSet=CAP_SYS_NICE CAP_IPC_LOCK" "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK" \
    "RestrictRealtime=no" "RuntimeDirectory=accumctl" "RuntimeDirectoryMode=0755" \
    "LogsDirectory=accumctl" "StateDirectory=accumctl" "LimitMEMLOCK=infinity" \
    "RestrictAddressFamilies=AF_UNIX AF_CAN AF_INET AF_INET6" "SystemCallFilter=@system-service"; do
    grep -qx "$k" "$unit" || fail "the unit lacks $k"
done
# What the old unit had and must not: a root daemon making its own directories, the whole
# process real-time (every thread FIFO), the CAN interface and node on the command line.
for k in "ExecStartPre=" "CPUSchedulingPolicy=" "CPUSchedulingPriority=" "PrivateNetwork=yes"; do
    grep -q "^$k" "$unit" && fail "the unit has $k"
done
grep '^ExecStart=' "$unit" | grep -qE -- "--can|--node" && fail "the unit's ExecStart names the CAN interface or node"
p=$("$bin" params --config "$ini") || fail "the installed configuration does not load"
val() { echo "$p" | awk -v k="$1" '$1 == k { print $2 }'; }
[ -n "$(val can.interface)" ] || fail "the installed configuration names no can.interface"
case $(val sock.path) in /run/accumctl/*.sock) ;; *) fail "sock.path $(val sock.path) is not in /run/accumctl" ;; esac
case $(val log.events) in /var/log/accumctl/*) ;; *) fail "log.events $(val log.events) is not in /var/log/accumctl" ;; esac
echo "install_layout $prefix: ${bin#$w}, ${ini#$w}, ${unit#$w}, ${sysusers#$w}: ok"
echo "install_layout $prefix: $(grep '^ExecStart=' "$unit")"
echo "install_layout $prefix: 1 passed, 0 failed"
