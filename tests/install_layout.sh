#!/usr/bin/env bash
# cmake --install lays out the binary, the example configuration under etc/accumctl/, the
# systemd unit and the README; the unit starts the installed binary on the installed
# configuration, as a notify service with the watchdog, FIFO scheduling and unlimited memlock;
# the installed configuration loads.
# usage: install_layout.sh BUILD_DIR WORK_DIR
set -u
b=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
fail() { echo "install_layout: FAIL: $*"; exit 1; }
DESTDIR=$w cmake --install "$b" >"$w/install.log" 2>&1 || fail "cmake --install (see $w/install.log)"
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$b/CMakeCache.txt")
etc=$prefix/etc
[ "$prefix" = /usr ] && etc=/etc
bin=$w$prefix/bin/accumctl
ini=$w$etc/accumctl/accumctl.ini
unit=$w$prefix/lib/systemd/system/accumctl.service
[ -x "$bin" ] || fail "no $bin"
[ -f "$ini" ] || fail "no $ini"
[ -f "$unit" ] || fail "no $unit"
[ -f "$w$prefix/share/doc/accumctl/README.md" ] || fail "no README under share/doc/accumctl"
grep -q "^ExecStart=$prefix/bin/accumctl run --forever .*--config $etc/accumctl/accumctl.ini" "$unit" ||
    fail "the unit's ExecStart does not run the installed binary on the installed config"
for k in "Type=notify" "WatchdogSec=" "CPUSchedulingPolicy=fifo" "LimitMEMLOCK=infinity" \
    "Restart=on-failure"; do
    grep -q "^$k" "$unit" || fail "the unit lacks $k"
done
"$bin" params --config "$ini" >/dev/null || fail "the installed configuration does not load"
echo "install_layout: $bin, $ini, $unit: ok"
echo "install_layout: 1 passed, 0 failed"
