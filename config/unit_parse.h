/* unit_parse.h - the units a person may type, converted to SI at the edge. A quantity is a list of
 * units of one dimension; the first is its SI unit. value_SI = value * scale. */
#ifndef UNIT_PARSE_H
#define UNIT_PARSE_H

#include <stddef.h>

struct unit {
    const char *sym;
    double scale; /* SI per unit */
};

struct quantity {
    const char *name;         /* "pressure" */
    const struct unit *units; /* first: SI */
    int n;
};

extern const struct quantity Q_NONE, Q_PRESSURE, Q_FORCE, Q_LENGTH, Q_SPEED, Q_TIME, Q_FREQ, Q_AREA,
    Q_ACCEL, Q_INERTIA, Q_ROT_VISC, Q_STIFFNESS, Q_ORIFICE, Q_DENSITY, Q_VISCOSITY, Q_HYD_RES,
    Q_VOLUME, Q_FLOW, Q_LEAKAGE, Q_VISCOUS, Q_PRATE, Q_SPOOL_RATE, Q_PGAIN_P, Q_PGAIN_I, Q_PGAIN_D,
    Q_TGAIN_P, Q_TGAIN_I, Q_TGAIN_D, Q_MASS, Q_FRATE, Q_RATIO;

/* Scale of symbol sym in quantity q, or 0 if q has no such unit. */
double unit_scale(const struct quantity *q, const char *sym);

/* Parses "780psi", "5.4 MPa", "561ft/min" or a bare number (taken in default_sym). Returns 0 and
 * the SI value, or -1 with a message: malformed number, or a unit that q does not have. */
int unit_parse(const struct quantity *q, const char *default_sym, const char *text, double *si,
               char *err, size_t errlen);

/* Lists q's unit symbols, comma separated. */
void unit_list(const struct quantity *q, char *buf, size_t len);

#endif
