#!/usr/bin/env bash
# The installed accumctl@.service under systemd's own checks, the instance accumctl@accumctl
# with the per-instance drop-in docs/deploying.md gives (BindsTo= and After= its CAN device):
# `systemd-analyze verify` prints nothing (no unknown key, no bad value, ExecStart's binary
# there: the unit is copied with the DESTDIR in front of the installed binary's path, since the
# binary is not in /usr/bin here), and `systemd-analyze security --offline=yes` rates its
# exposure at most 3.0; the score and what is still exposed are printed. A copy with a key
# systemd does not know must make verify speak (the check can fail). Without systemd-analyze
# (Debian: the systemd package) it skips (77) and says so.
# usage: unit_hardening.sh BUILD_DIR WORK_DIR
set -u
b=$1
w=$2
command -v systemd-analyze >/dev/null || {
    echo "unit_hardening: SKIP: no systemd-analyze (Debian: apt-get install systemd)"
    exit 77
}
rm -rf "$w"
mkdir -p "$w/root" "$w/units/accumctl@accumctl.service.d"
fail() { echo "unit_hardening: FAIL: $*"; exit 1; }
DESTDIR=$w/root cmake --install "$b" --prefix /usr >"$w/install.log" 2>&1 ||
    fail "cmake --install --prefix /usr (see $w/install.log)"
unit=$(find "$w/root" -name 'accumctl@.service' | head -1)
[ -n "$unit" ] || fail "no accumctl@.service installed"
[ -x "$w/root/usr/bin/accumctl" ] || fail "no usr/bin/accumctl installed"
sed "s#^ExecStart=/usr/bin/accumctl #ExecStart=$w/root/usr/bin/accumctl #" "$unit" >"$w/units/accumctl@.service"
grep -q "^ExecStart=$w/root/usr/bin/accumctl run " "$w/units/accumctl@.service" || fail "ExecStart not rewritten"
cat >"$w/units/accumctl@accumctl.service.d/can.conf" <<'EOF'
[Unit]
BindsTo=sys-subsystem-net-devices-can0.device
After=sys-subsystem-net-devices-can0.device
EOF
cd "$w" || exit 1
# The unit path: these units first, then systemd's (the trailing colon).
export SYSTEMD_UNIT_PATH=$w/units:
systemd-analyze verify accumctl@accumctl.service >verify.out 2>&1
r=$?
echo "unit_hardening: systemd-analyze verify accumctl@accumctl.service: exit $r, $(wc -l <verify.out) lines"
sed 's/^/unit_hardening:   /' verify.out
[ $r -eq 0 ] && [ ! -s verify.out ] || fail "systemd-analyze verify is not clean"
# The same check on a copy with an unknown key: verify must say so.
mkdir -p bad/accumctl@accumctl.service.d
cp units/accumctl@.service bad/
printf '[Service]\nProtectEverything=yes\n' >bad/accumctl@accumctl.service.d/bad.conf
SYSTEMD_UNIT_PATH=$w/bad: systemd-analyze verify accumctl@accumctl.service >bad.out 2>&1
grep -q "ProtectEverything" bad.out || fail "verify did not report an unknown key: $(cat bad.out)"
systemd-analyze security --offline=yes accumctl@accumctl.service >security.out 2>&1
score=$(sed -n 's/.*Overall exposure level for accumctl@accumctl.service: \([0-9.]*\) .*/\1/p' security.out)
[ -n "$score" ] || fail "no exposure score: $(tail -3 security.out)"
echo "unit_hardening: still exposed:"
grep '✗' security.out | sed 's/  */ /g; s/^/unit_hardening:   /'
echo "unit_hardening: $(grep 'Overall exposure level' security.out | sed 's/^→ //')"
awk -v s="$score" 'BEGIN { exit !(s <= 3.0) }' || fail "exposure $score above 3.0"
systemd-analyze security --offline=yes --threshold=30 accumctl@accumctl.service >/dev/null 2>&1 ||
    fail "systemd-analyze security --threshold=30 refuses it"
echo "unit_hardening: 1 passed, 0 failed"
