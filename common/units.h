/* units.h - the size of each non-SI unit in SI, defined once. The code works in SI; a value in
 * a unit a person reads (psi, lbf, in, ft/min) is multiplied by its size here on the way in
 * and divided on the way out: 780 * PSI is 780 psi in Pa. */
#ifndef UNITS_H
#define UNITS_H

#define PSI  6894.757293168       /* Pa per psi */
#define LBF  4.4482216152605      /* N per pound-force */
#define INCH 0.0254               /* m per inch */
#define IN3  (INCH * INCH * INCH) /* m3 per cubic inch */
#define FT   (12 * INCH)          /* m per foot, as the unit table has always computed it */
/* m/s per ft/min. FT / 60, what the unit table parses "ft/min" with, is one ulp below it; both
 * stay as they are so that every figure stays bit-identical, until a change that may move
 * figures anyway unifies them. */
#define FTMIN (0.3048 / 60.0)
#define LB    0.45359237     /* kg per pound (mass) */
#define GAL   3.785411784e-3 /* m3 per US gallon */

#endif
