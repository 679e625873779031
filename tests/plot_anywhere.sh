#!/usr/bin/env bash
# The gnuplot scripts kept beside the plots run from anywhere: sim --plot and paper --out, given
# relative paths in a folder whose name has a ' in it, write scripts that name their data and
# images by absolute paths; run from / with gnuplot, each draws its PNG again (exit 0, a whole
# PNG: its signature and its end chunk).
# usage: plot_anywhere.sh ACCUMCTL WORK_DIR
set -u
a=$1
w=$2
rm -rf "$w"
d="$w/it's here"
mkdir -p "$d"
cd "$d" || exit 1
pass=0
fails=0
ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "plot_anywhere: FAIL: $*"; }
# redraw SCRIPT PNG...: the PNGs removed, the script run by gnuplot from /, the PNGs whole again
redraw() {
    local gp=$1 png
    shift
    grep -q "set output '/" "$gp" && ok || bad "$gp: its output is not an absolute path"
    if grep -E "^plot '[^/']" "$gp"; then bad "$gp: a relative data path"; else ok; fi
    rm -f "$@"
    if (cd / && gnuplot "$gp" 2>"$w/gnuplot.err"); then ok; else
        bad "gnuplot $gp from /: exit $?: $(head -5 "$w/gnuplot.err")"
    fi
    for png in "$@"; do
        if [ -s "$png" ] && [ "$(head -c 8 "$png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] &&
            tail -c 8 "$png" | grep -q IEND; then ok; else bad "$png: not drawn again by $gp"; fi
    done
}
"$a" sim --quiet --scenario hold --set sim.hold_time=2 --plot plots/hold.png ||
    bad "sim --plot: exit $?"
redraw "$d/plots/hold.png.gp" "$d/plots/hold.png"
# With --csv elsewhere: the script reads it there.
"$a" sim --quiet --scenario hold --set sim.hold_time=2 --plot plots/h2.png --csv logs/h2.csv ||
    bad "sim --plot --csv: exit $?"
grep -qF "plot '$(sed "s/'/''/g" <<<"$d")/logs/h2.csv'" "$d/plots/h2.png.gp" && ok ||
    bad "plots/h2.png.gp does not read $d/logs/h2.csv"
redraw "$d/plots/h2.png.gp" "$d/plots/h2.png"
"$a" paper --out paper >/dev/null || bad "paper --out paper: exit $?"
redraw "$d/paper/table1.gp" "$d/paper/table1.png"
redraw "$d/paper/spans.gp" "$d/paper/spans.png"
redraw "$d/paper/heave.gp" "$d/paper/heave_pressure.png" "$d/paper/heave_volume.png" \
    "$d/paper/heave_amplification.png"
echo "plot_anywhere: $pass passed, $fails failed"
[ $fails -eq 0 ]
