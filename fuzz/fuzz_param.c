/* fuzz_param.c - parameter values with units, as --set and the command socket give them: each
 * line of the input is "name=value". A refused one names the parameter and leaves the config as
 * it was; an accepted one formats and sets back to itself. Every quantity's unit parser gets the
 * value too: what it accepts is a finite number. */
#include "fuzz.h"

#include <math.h>
#include <string.h>

#include "params.h"

static const struct quantity *const quantities[] = {
    &Q_NONE,    &Q_PRESSURE, &Q_FORCE,     &Q_LENGTH,     &Q_SPEED,    &Q_TIME,
    &Q_FREQ,    &Q_AREA,     &Q_ACCEL,     &Q_INERTIA,    &Q_ROT_VISC, &Q_STIFFNESS,
    &Q_ORIFICE, &Q_DENSITY,  &Q_VISCOSITY, &Q_HYD_RES,    &Q_VOLUME,   &Q_FLOW,
    &Q_LEAKAGE, &Q_VISCOUS,  &Q_PRATE,     &Q_SPOOL_RATE, &Q_PGAIN_P,  &Q_PGAIN_I,
    &Q_PGAIN_D, &Q_TGAIN_P,  &Q_TGAIN_I,   &Q_TGAIN_D,    &Q_MASS,     &Q_FRATE};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct accum_config c, before, again;
    config_defaults(&c);
    size_t pos = 0;
    for (int lines = 0; pos < size && lines < 8; lines++) {
        char line[400];
        size_t n = 0;
        while (pos < size && data[pos] != '\n' && n < sizeof line - 1)
            line[n++] = (char)data[pos++];
        line[n] = '\0';
        while (pos < size && data[pos] != '\n')
            pos++; /* the rest of an overlong line */
        pos++;
        char err[512] = "";
        const char *eq = strchr(line, '=');
        if (eq)
            for (size_t q = 0; q < sizeof quantities / sizeof quantities[0]; q++) {
                double si;
                if (unit_parse(quantities[q], "", eq + 1, &si, err, sizeof err) == 0)
                    FUZZ_CHECK(isfinite(si));
                else
                    FUZZ_CHECK(err[0] != '\0');
            }
        before = c;
        if (param_set_assignment(&c, line, err, sizeof err) != 0) {
            FUZZ_CHECK(err[0] != '\0');
            FUZZ_CHECK(!memcmp(&c, &before, sizeof c)); /* nothing half-set */
            continue;
        }
        *(char *)strchr(line, '=') = '\0';
        const struct param_def *p = param_find(line);
        FUZZ_CHECK(p != NULL);
        if (p->on_set)
            continue;
        char text[300], back[300];
        param_format(&c, p, text, sizeof text);
        again = c;
        FUZZ_CHECK(param_set(&again, p->name, text, err, sizeof err) == 0);
        param_format(&again, p, back, sizeof back);
        FUZZ_CHECK(!strcmp(text, back));
    }
    return 0;
}
