#!/usr/bin/env bash
# sim --replay: a roll change recorded by sim --csv and replayed with the same settings gives the
# same tension trace within the log's resolution; with another tuning it runs and differs; bad
# logs are refused with exit 2 and a message naming the file, the line, the column and the value.
#
# The bound: the log prints the drives' references to 1e-4 ft/min and the plant starts from the
# first row's position (1e-5 in) and pressure (1e-3 psi); the replay interpolates the 10 ms rows
# at the 1 ms tick, exact for the roll change's piecewise-linear references except within 10 ms
# of a breakpoint. The sensors' noise is the same (same seed, same ticks). The tension then
# agrees to a few tenths of a lbf (0.1 lbf measured, the log's own print resolution is 0.001): held
# at 0.5 lbf everywhere and the roll change's peak deviation within 2 %.
# usage: replay.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
mkdir -p "$w"
cd "$w" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() {
    fails=$((fails + 1))
    echo "FAIL: $*"
}

# cmp_tension A B: "max_abs_diff peak_a peak_b" of t_true_lbf against the set-point, row by row.
cmp_tension() {
    awk -F, -v ref="$3" '
        FNR == 1 { for (i = 1; i <= NF; i++) if ($i == "t_true_lbf") c = i; next }
        NR == FNR { ta[$1] = $c; d = $c - ref; if (d < 0) d = -d; if (d > pa) pa = d; next }
        { if (!($1 in ta)) { miss++; next }
          d = $c - ta[$1]; if (d < 0) d = -d; if (d > m) m = d
          e = $c - ref; if (e < 0) e = -e; if (e > pb) pb = e; n++ }
        END { printf "%.4f %.3f %.3f %d %d\n", m, pa, pb, n, miss }' "$1" "$2"
}

"$a" sim --set profile.count=1 --csv a.csv --quiet || { bad "the recorded run failed"; exit 1; }
out=$("$a" sim --set profile.count=1 --replay a.csv --csv b.csv 2>&1)
rc=$?
[ $rc -eq 0 ] && grep -q '^replay, strategy' <<<"$out" && ok || bad "replay: status $rc: $out"
rows_a=$(($(wc -l <a.csv) - 1))
rows_b=$(($(wc -l <b.csv) - 1))
[ "$rows_a" -eq "$rows_b" ] && ok || bad "replay: $rows_b rows, the log has $rows_a"
ref=$(awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) if (h[i] == "t_true_lbf") print $i } NR == 1 { for (i = 1; i <= NF; i++) h[i] = $i }' a.csv)
read -r m pa pb n miss <<<"$(cmp_tension a.csv b.csv "$ref")"
echo "same settings: max |dT| $m lbf over $n rows ($miss unmatched); peak deviation $pa lbf recorded, $pb replayed"
awk -v m="$m" -v miss="$miss" 'BEGIN { exit !(m < 0.5 && miss == 0) }' && ok ||
    bad "replay: max |dT| $m lbf (bound 0.5), $miss rows unmatched"
awk -v a="$pa" -v b="$pb" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(a > 5 && d <= 0.02 * a) }' && ok ||
    bad "replay: roll-change peak $pb lbf against $pa recorded (within 2 %)"
# Deterministic: the same replay twice gives the same bytes.
"$a" sim --set profile.count=1 --replay a.csv --csv b2.csv --quiet && cmp -s b.csv b2.csv && ok ||
    bad "replay: two runs differ"

# Another tuning on the same history: it runs, and the tension is not the same.
"$a" sim --set profile.count=1 --set tension.kp=0.03 --replay a.csv --csv c.csv --quiet ||
    bad "replay with tension.kp=0.03 failed"
read -r m2 pa2 pc n2 miss2 <<<"$(cmp_tension a.csv c.csv "$ref")"
echo "tension.kp 0.02 -> 0.03: max |dT| $m2 lbf; peak deviation $pc lbf (recorded $pa2)"
awk -v m="$m2" 'BEGIN { exit !(m > 1.0) }' && ok || bad "replay with kp 0.03: max |dT| only $m2 lbf"

# A log from before v_p_ref_ftmin: the process speed stands for its reference, with a warning.
cut -d, -f1-18 a.csv >old.csv
out=$("$a" sim --replay old.csv --quiet 2>&1)
[ $? -eq 0 ] && grep -qF "no column v_p_ref_ftmin" <<<"$out" && ok || bad "old log: $out"

# refused FILE FRAGMENT: exit 2 and the message.
refused() {
    local out rc
    out=$("$a" sim --replay "$1" --quiet 2>&1)
    rc=$?
    if [ $rc -eq 2 ] && grep -qF -- "$2" <<<"$out"; then ok; else bad "$1: status $rc, '$out' (want '$2')"; fi
}
cut -d, -f1-3,5-19 a.csv >nocol.csv
refused nocol.csv "--replay nocol.csv:1: no column 'v_e_ref_ftmin' in the header"
awk -F, -v OFS=, 'NR == 100 { $4 = "fast" } 1' a.csv >garbage.csv
refused garbage.csv "--replay garbage.csv:100: column 'v_e_ref_ftmin' (number 4): 'fast' is not a number"
awk -F, -v OFS=, 'NR == 100 { $2 = "0x230" } 1' a.csv >hex.csv
refused hex.csv "--replay hex.csv:100: column 'v_p_ftmin' (number 2): '0x230' is not a decimal number"
awk -F, -v OFS=, 'NR == 100 { $19 = "nan" } 1' a.csv >nan.csv
refused nan.csv "--replay nan.csv:100: column 'v_p_ref_ftmin' (number 19): 'nan' is not a decimal number"
awk -F, -v OFS=, 'NR == 100 { $5 = "1e6" } 1' a.csv >far.csv
refused far.csv "--replay far.csv:100: column 'x_c_in' (number 5): '1e6' is outside the plausible -2000 .. 2000"
awk -F, -v OFS=, 'NR == 101 { $1 = "0.5000" } 1' a.csv >back.csv
refused back.csv "--replay back.csv:101: column 'time_s': 0.5000 does not increase"
awk -v OFS=, 'NR == 50 { $0 = $0 ",1" } 1' a.csv >extra.csv
refused extra.csv "--replay extra.csv:50: 20 fields, the header has 19"
awk 'NR == 50 { a = $0; while (length(a) < 4200) a = a "0"; $0 = a } 1' a.csv >long.csv
refused long.csv "--replay long.csv:50: the line is too long"
: >empty.csv
refused empty.csv "--replay empty.csv:1: empty file (expected a header row)"
head -2 a.csv >one.csv
refused one.csv "--replay one.csv: 1 rows of data, 2 at least are needed"
printf 'time_s,t_meas_lbf,p_meas_psi,p_ref_psi,p_comp_psi,p_trim_psi,spool_cmd,spool_actual,v_hat_ins,t_ok,p_ok,v_ref_ok,mode\n0.0000,1165.00,780.00,780.00,0.00,0.00,0.000000,0.000000,0.0000,1,1,1,cascade\n' >run.csv
refused run.csv "this is accumctl run --csv's log, which has no line speeds"
refused missing.csv "--replay missing.csv: cannot open: No such file or directory"
out=$("$a" sim --scenario step --replay a.csv --quiet 2>&1)
[ $? -eq 2 ] && grep -qF "not with the step scenario" <<<"$out" && ok || bad "step: $out"

echo "replay: $pass passed, $fails failed"
[ $fails -eq 0 ]
