#!/usr/bin/env bash
# check_units.sh - no copy of a unit's size outside common/units.h: psi, lbf, inch, foot, pound,
# gallon as bare numbers in C or C headers. A copy can drift from the one definition (a digit
# fewer, 0.00508 for 0.3048 / 60) and the figures with it. Exits 1 listing each copy.
cd "$(dirname "$0")/.." || exit 2
pat='6894\.75|4\.44822|\b0\.0254\b|\b0\.00508\b|\b0\.3048\b|\b25\.4\b|0\.45359|3\.78541|1\.6387'
hits=$(git grep -nE "$pat" -- '*.c' '*.h' ':!common/units.h')
if [ -n "$hits" ]; then
    echo "$hits"
    echo "check_units: a unit's size written out above; use common/units.h (PSI, LBF, INCH, FT, FTMIN, LB, GAL)" >&2
    exit 1
fi
echo "check_units: no unit's size outside common/units.h"
