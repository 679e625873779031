#!/usr/bin/env bash
# identify_csv.sh ACCUMCTL - `accumctl identify` on a log of its own with one bad cell or line
# planted in it: a number with garbage after it (780.5garbage), a hex number (0x30c, 780), a
# number no machine measures (1e300 psi: the fit and the file --write wrote were -nan), a line
# longer than the reader's 4095 characters (fgets once read it as two rows, the second a planted
# 2000 psi), a NUL byte, a row with a field more than the header. Each is refused with exit 2 and
# a message naming the file, the line, the column and the value (or the limit), and --write
# writes nothing. The log unplanted is read and fitted, so a refusal is the planted cell's.
#
# Bounded: one simulated log of 360 s at 100 rows a second (0.4 s here), read eight times.
set -u
accumctl=$1
w=$(mktemp -d)
trap 'rm -rf "$w"' EXIT
fail=0
pass=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }

"$accumctl" sim --csv "$w/good.csv" --set sim.csv_decimation=10 --set profile.count=2 \
    >/dev/null || { echo "FAIL: accumctl sim wrote no log"; exit 1; }
"$accumctl" identify "$w/good.csv" >"$w/out" 2>&1
rc=$?
check "the log as written is read and fitted (exit $rc)" \
    '[ $rc -eq 0 ] && grep -q "up   Coulomb" "$w/out"'

ROW=20000 # a row of the upward slide
# plant FILE COLUMN VALUE: the log with COLUMN's cell on line ROW replaced by VALUE
plant() {
    awk -F, -v OFS=, -v row=$ROW -v col="$2" -v val="$3" \
        'NR == 1 { for (i = 1; i <= NF; i++) if ($i == col) c = i } NR == row { $c = val } 1' \
        "$w/good.csv" >"$w/$1"
}
# refused NAME FILE TEXT: identify --write refuses FILE with exit 2 and TEXT, writing nothing
refused() {
    rm -f "$w/comp.ini"
    "$accumctl" identify --write "$w/comp.ini" "$w/$2" >"$w/out" 2>"$w/err"
    rc=$?
    want=$3
    check "$1: exit 2 (exit $rc) with '$want' ($(head -c 300 "$w/err"))" \
        '[ $rc -eq 2 ] && grep -qF -- "$want" "$w/err"'
    check "$1: nothing written ($(head -c 200 "$w/comp.ini" 2>/dev/null))" '[ ! -e "$w/comp.ini" ]'
}

plant garbage.csv p_meas_psi 780.5garbage
refused "garbage after a number" garbage.csv \
    "garbage.csv:$ROW: pressure column 'p_meas_psi' (number 17): '780.5garbage' is not a number"
plant hex.csv p_meas_psi 0x30c
refused "a hex number" hex.csv \
    "hex.csv:$ROW: pressure column 'p_meas_psi' (number 17): '0x30c' is not a decimal number"
plant huge.csv p_meas_psi 1e300
refused "1e300 psi" huge.csv \
    "huge.csv:$ROW: pressure column 'p_meas_psi' (number 17): '1e300' is outside the plausible -100 .. 20000 psi"
plant tension.csv t_meas_lbf -9e9
refused "-9e9 lbf" tension.csv \
    "tension.csv:$ROW: tension column 't_meas_lbf' (number 10): '-9e9' is outside the plausible -50000 .. 50000 lbf"

# A line of 4096 characters and more: row ROW, its last cell padded with zeros to 4095
# characters, and after them a whole row of 2000 psi between ROW and the next.
awk -F, -v OFS=, -v row=$ROW '
    NR == 1 { for (i = 1; i <= NF; i++) { if ($i == "p_meas_psi") p = i; if ($i == "time_s") t = i } }
    NR == row { a = $0; while (length(a) < 4095) a = a "0"; b = $0 }
    NR == row + 1 { split(b, f, ","); f[t] = sprintf("%.4f", (f[t] + $t) / 2); f[p] = "2000.000"
                    s = f[1]; for (i = 2; i <= NF; i++) s = s "," f[i]; print a s }
    NR != row { print }' "$w/good.csv" >"$w/long.csv"
check "the long line is 4095 characters and a row ($(sed -n "${ROW}p" "$w/long.csv" | wc -c))" \
    '[ "$(sed -n "${ROW}p" "$w/long.csv" | wc -c)" -gt 4200 ]'
refused "a line over 4095 characters" long.csv \
    "long.csv:$ROW: the line is longer than 4095 characters"

{
    head -n $((ROW - 1))
    IFS= read -r l
    printf '%s\0%s\n' "${l:0:20}" "${l:20}"
    cat
} <"$w/good.csv" >"$w/nul.csv"
refused "a NUL byte" nul.csv "nul.csv:$ROW: a NUL byte in the line"

awk -v row=$ROW 'NR == row { $0 = $0 ",42" } 1' "$w/good.csv" >"$w/extra.csv"
refused "a field more than the header" extra.csv "extra.csv:$ROW: 20 fields, the header has 19"

echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
