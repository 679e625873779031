/* unit_parse.c - see unit_parse.h. */
#include "unit_parse.h"
#include "units.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define Q(var, label, ...)                                                                         \
    static const struct unit var##_u[] = {__VA_ARGS__};                                            \
    const struct quantity var = {label, var##_u, (int)(sizeof var##_u / sizeof var##_u[0])}

Q(Q_NONE, "dimensionless", {"", 1.0});
Q(Q_RATIO, "ratio", {"", 1.0}, {"%", 0.01});
Q(Q_PRESSURE, "pressure", {"Pa", 1.0}, {"kPa", 1e3}, {"MPa", 1e6}, {"bar", 1e5}, {"psi", PSI});
Q(Q_FORCE, "force", {"N", 1.0}, {"kN", 1e3}, {"lbf", LBF}, {"kgf", 9.80665});
Q(Q_MASS, "mass", {"kg", 1.0}, {"t", 1e3}, {"lb", LB});
Q(Q_LENGTH, "length", {"m", 1.0}, {"mm", 1e-3}, {"cm", 1e-2}, {"in", INCH}, {"ft", FT});
Q(Q_SPEED, "speed", {"m/s", 1.0}, {"mm/s", 1e-3}, {"m/min", 1.0 / 60}, {"in/s", INCH},
  {"ft/min", FT / 60});
Q(Q_TIME, "time", {"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"min", 60.0});
Q(Q_FREQ, "frequency", {"Hz", 1.0}, {"kHz", 1e3});
Q(Q_AREA, "area", {"m2", 1.0}, {"cm2", 1e-4}, {"in2", INCH *INCH});
Q(Q_DENSITY, "density", {"kg/m3", 1.0}, {"lbf*s2/in4", LBF / (INCH * INCH * INCH * INCH)});
Q(Q_VISCOSITY, "viscosity", {"Pa*s", 1.0}, {"cP", 1e-3}, {"lbf*s/in2", PSI});
Q(Q_HYD_RES, "flow resistance", {"Pa*s/m3", 1.0}, {"psi*s/in3", PSI / IN3});
Q(Q_INERTIA, "moment of inertia", {"kg*m2", 1.0}, {"lb*ft2", 0.0421401});
Q(Q_ROT_VISC, "rotary viscous coefficient", {"N*m*s", 1.0});
Q(Q_STIFFNESS, "stiffness", {"N/m", 1.0}, {"kN/m", 1e3}, {"lbf/in", LBF / INCH});
Q(Q_ORIFICE, "orifice conductance", {"m3/s/sqrt(Pa)", 1.0}, {"in3/s/sqrt(psi)", IN3 / 83.03467});
Q(Q_ACCEL, "acceleration", {"m/s2", 1.0}, {"in/s2", INCH}, {"ft/s2", FT});
Q(Q_VOLUME, "volume", {"m3", 1.0}, {"L", 1e-3}, {"cm3", 1e-6}, {"in3", IN3});
Q(Q_FLOW, "flow", {"m3/s", 1.0}, {"L/min", 1e-3 / 60}, {"in3/s", IN3}, {"gpm", GAL / 60});
Q(Q_LEAKAGE, "leakage coefficient", {"m3/(s*Pa)", 1.0}, {"in3/(s*psi)", IN3 / PSI},
  {"L/(min*bar)", 1e-3 / 60 / 1e5});
Q(Q_VISCOUS, "viscous coefficient", {"N*s/m", 1.0}, {"lbf*s/in", LBF / INCH});
Q(Q_PRATE, "pressure rate", {"Pa/s", 1.0}, {"MPa/s", 1e6}, {"bar/s", 1e5}, {"psi/s", PSI});
Q(Q_SPOOL_RATE, "spool rate", {"1/s", 1.0});
Q(Q_FRATE, "force rate", {"N/s", 1.0}, {"kN/s", 1e3}, {"lbf/s", LBF});
Q(Q_PGAIN_P, "pressure-loop proportional gain", {"1/Pa", 1.0}, {"1/bar", 1e-5},
  {"1/psi", 1.0 / PSI});
Q(Q_PGAIN_I, "pressure-loop integral gain", {"1/(Pa*s)", 1.0}, {"1/(bar*s)", 1e-5},
  {"1/(psi*s)", 1.0 / PSI});
Q(Q_PGAIN_D, "pressure-loop derivative gain", {"s/Pa", 1.0}, {"s/bar", 1e-5}, {"s/psi", 1.0 / PSI});
Q(Q_TGAIN_P, "tension-loop proportional gain", {"Pa/N", 1.0}, {"psi/lbf", PSI / LBF});
Q(Q_TGAIN_I, "tension-loop integral gain", {"Pa/(N*s)", 1.0}, {"psi/(lbf*s)", PSI / LBF});
Q(Q_TGAIN_D, "tension-loop derivative gain", {"Pa*s/N", 1.0}, {"psi*s/lbf", PSI / LBF});

double unit_scale(const struct quantity *q, const char *sym)
{
    for (int i = 0; i < q->n; i++)
        if (strcmp(q->units[i].sym, sym) == 0)
            return q->units[i].scale;
    return 0.0;
}

void unit_list(const struct quantity *q, char *buf, size_t len)
{
    size_t used = 0;
    buf[0] = '\0';
    for (int i = 0; i < q->n && used + 1 < len; i++) {
        int w = snprintf(buf + used, len - used, "%s%s", i ? ", " : "",
                         q->units[i].sym[0] ? q->units[i].sym : "(none)");
        if (w < 0)
            break;
        used += (size_t)w;
    }
}

int unit_parse(const struct quantity *q, const char *default_sym, const char *text, double *si,
               char *err, size_t errlen)
{
    while (isspace((unsigned char)*text))
        text++;
    if (*text == '\0') {
        snprintf(err, errlen, "empty value");
        return -1;
    }
    errno = 0;
    char *end = NULL;
    double v = strtod(text, &end);
    if (end == text) {
        snprintf(err, errlen, "'%s' is not a number", text);
        return -1;
    }
    if (errno == ERANGE || !isfinite(v)) {
        snprintf(err, errlen, "'%s' is not a finite number", text);
        return -1;
    }
    /* Plain decimal only: strtod would also take hex floats and the words inf and nan. */
    for (const char *c = text; c < end; c++) {
        if (!(isdigit((unsigned char)*c) || *c == '.' || *c == '-' || *c == '+' || *c == 'e' ||
              *c == 'E')) {
            snprintf(err, errlen, "'%s' is not a decimal number", text);
            return -1;
        }
    }
    while (isspace((unsigned char)*end))
        end++;
    char sym[32];
    size_t n = strlen(end);
    while (n > 0 && isspace((unsigned char)end[n - 1]))
        n--;
    if (n >= sizeof sym) {
        snprintf(err, errlen, "unit '%.*s' is too long", (int)n, end);
        return -1;
    }
    memcpy(sym, end, n);
    sym[n] = '\0';
    const char *use = n ? sym : default_sym;
    double scale = unit_scale(q, use);
    if (scale == 0.0) {
        char list[256];
        unit_list(q, list, sizeof list);
        snprintf(err, errlen, "unit '%s' is not a %s unit (accepted: %s)", use, q->name, list);
        return -1;
    }
    *si = v * scale;
    return 0;
}
