#!/usr/bin/env bash
# The Debian package: cpack -G DEB builds accumctl_VERSION_ARCH.deb with the files where
# `cmake --install --prefix /usr` puts them (/usr/bin/accumctl, /etc/accumctl/accumctl.ini a
# conffile, accumctl@.service in systemd's unit directory with /usr's paths, the sysusers.d
# entry), and dpkg installs it into an empty root (dpkg --root, the maintainer scripts run
# with DPKG_ROOT there, --force-depends since the root holds no other package): installed, the
# postinst made the user accumctl in dialout (with systemd-sysusers --root), the installed
# binary loads the installed configuration; then purged, nothing of it left. Skips (77)
# without cpack or dpkg.
# usage: deb_package.sh BUILD_DIR WORK_DIR
set -u
b=$1
w=$2
for t in cpack dpkg dpkg-deb; do
    command -v $t >/dev/null || { echo "deb_package: SKIP: no $t"; exit 77; }
done
rm -rf "$w"
mkdir -p "$w/out"
fail() { echo "deb_package: FAIL: $*"; exit 1; }
(cd "$b" && cpack -G DEB -B "$w/out") >"$w/cpack.log" 2>&1 || fail "cpack -G DEB (see $w/cpack.log)"
deb=$(ls "$w"/out/accumctl_*.deb 2>/dev/null | head -1)
[ -n "$deb" ] || fail "no .deb in $w/out"
echo "deb_package: $(basename "$deb"): $(dpkg-deb -f "$deb" Depends)"
files=$(dpkg-deb -c "$deb" | awk '{ print $6 }' | sed 's|^\./|/|')
unitdir=$(pkg-config --variable=systemdsystemunitdir systemd 2>/dev/null)
unitdir=${unitdir:-/usr/lib/systemd/system}
for f in /usr/bin/accumctl /etc/accumctl/accumctl.ini "$unitdir/accumctl@.service" \
    /usr/lib/sysusers.d/accumctl.conf /usr/share/doc/accumctl/README.md; do
    echo "$files" | grep -qx "$f" || fail "the package lacks $f"
done
echo "$files" | grep -q '^/usr/local' && fail "the package has files under /usr/local"
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles | grep -qx /etc/accumctl/accumctl.ini ||
    fail "/etc/accumctl/accumctl.ini is not a conffile"
dpkg-deb --fsys-tarfile "$deb" | tar -xO ".$unitdir/accumctl@.service" |
    grep -qx 'ExecStart=/usr/bin/accumctl run --forever --config /etc/accumctl/%i.ini' ||
    fail "the packaged unit's ExecStart is not /usr's"
r=$w/root
mkdir -p "$r/var/lib/dpkg/info" "$r/var/lib/dpkg/updates" "$r/var/lib/dpkg/triggers"
touch "$r/var/lib/dpkg/status" "$r/var/lib/dpkg/available"
dpkg --root="$r" --force-script-chrootless --force-depends -i "$deb" >"$w/dpkg-i.log" 2>&1 ||
    fail "dpkg -i: $(cat "$w/dpkg-i.log")"
st=$(dpkg --root="$r" -s accumctl | sed -n 's/^Status: //p')
[ "$st" = "install ok installed" ] || fail "dpkg -s: '$st'"
echo "deb_package: dpkg --root -i: $st; $(grep -c . <<<"$(dpkg --root="$r" -L accumctl)") paths"
if command -v systemd-sysusers >/dev/null; then
    grep -q '^accumctl:' "$r/etc/passwd" || fail "the postinst made no user accumctl"
    grep -q '^dialout:.*[:,]accumctl' "$r/etc/group" || fail "accumctl is not in dialout"
    echo "deb_package: postinst: $(grep '^accumctl:' "$r/etc/passwd"); $(grep '^dialout:' "$r/etc/group")"
else
    echo "deb_package: no systemd-sysusers: the user is not checked"
fi
"$r/usr/bin/accumctl" params --config "$r/etc/accumctl/accumctl.ini" >/dev/null ||
    fail "the installed binary does not load the installed configuration"
dpkg --root="$r" --force-script-chrootless -P accumctl >"$w/dpkg-P.log" 2>&1 || fail "dpkg -P: $(cat "$w/dpkg-P.log")"
left=$(cd "$r" && find . -path ./var/lib/dpkg -prune -o -type f -print | grep -v '^\./etc/\(passwd\|group\|shadow\|gshadow\|\.pwd\.lock\)' || true)
[ -z "$left" ] || fail "left after purge: $left"
echo "deb_package: dpkg --root -P: nothing left but the user"
echo "deb_package: 1 passed, 0 failed"
