/* fuzz_identify.c - the CSV reader of `accumctl identify`: any bytes are read as a log, through
 * fmemopen as from a file. The columns are short names (t, x, v, p, n, r for time, position,
 * velocity, pressure, tension and p_ref; v and r optional), so that a log of the 100 rows the
 * reader asks for, with enough motion to fit, fits in an input. The log loads, or it is refused
 * with a message naming the file. A loaded one holds only what the reader promises: finite
 * values within each column's plausible range, time increasing, 100 rows at least. Its fit
 * either is refused with a message, or gives finite numbers only. */
#include "fuzz.h"

#include <math.h>
#include <string.h>

#include "identify.h"
#include "units.h"

static bool within(const double *a, int n, double lo, double hi)
{
    for (int i = 0; a && i < n; i++)
        if (!(a[i] >= lo && a[i] <= hi))
            return false;
    return true;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct accum_config cfg;
    static bool have_cfg;
    char err[512] = "";
    if (!have_cfg) {
        config_defaults(&cfg);
        FUZZ_CHECK(config_finalize(&cfg, err, sizeof err) == 0);
        have_cfg = true;
    }
    struct id_columns cols = {.time = "t",
                              .position = "x",
                              .velocity = "v",
                              .pressure = "p",
                              .tension = "n",
                              .p_ref = "r",
                              .si = false};
    /* fmemopen refuses an empty buffer: an empty input is read from /dev/null */
    char *buf = malloc(size + 1);
    if (!buf)
        return 0;
    memcpy(buf, data, size);
    buf[size] = '\0';
    FILE *f = size ? fmemopen(buf, size, "r") : fopen("/dev/null", "r");
    FUZZ_CHECK(f != NULL);
    static struct id_log log;
    int rc = id_load_csv_stream(f, "fuzz.csv", &cols, &log, err, sizeof err);
    fclose(f);
    free(buf);
    if (rc != 0) {
        FUZZ_CHECK(rc == -1 && !strncmp(err, "fuzz.csv", 8));
        FUZZ_CHECK(log.n == 0 && log.t == NULL && log.v == NULL);
        return 0;
    }
    FUZZ_CHECK(log.n >= 100);
    FUZZ_CHECK(within(log.t, log.n, -1e10, 1e10));
    for (int i = 1; i < log.n; i++)
        FUZZ_CHECK(log.t[i] > log.t[i - 1]);
    FUZZ_CHECK(within(log.x, log.n, -2000 * INCH, 2000 * INCH));
    FUZZ_CHECK(within(log.v, log.n, -1000 * INCH, 1000 * INCH));
    FUZZ_CHECK(within(log.p, log.n, -100 * PSI, 20000 * PSI));
    FUZZ_CHECK(within(log.tn, log.n, -50000 * LBF, 50000 * LBF));
    FUZZ_CHECK(within(log.pref, log.n, -100 * PSI, 20000 * PSI));
    FUZZ_CHECK(log.has_v == (log.v != NULL));
    struct id_result r;
    err[0] = '\0';
    if (id_friction(&log, 1, &cfg, &r, err, sizeof err) != 0) {
        FUZZ_CHECK(!strncmp(err, "identify: ", 10));
    } else {
        const struct id_dir *d[2] = {&r.up, &r.down};
        for (int k = 0; k < 2; k++) {
            FUZZ_CHECK(isfinite(d[k]->coulomb_n) && isfinite(d[k]->coulomb_se));
            FUZZ_CHECK(isfinite(d[k]->viscous_nspm) && isfinite(d[k]->viscous_se));
            FUZZ_CHECK(isfinite(d[k]->static_n) && isfinite(d[k]->static_n / d[k]->coulomb_n));
            FUZZ_CHECK(d[k]->events < 2 || isfinite(d[k]->static_se));
        }
    }
    id_free(&log);
    return 0;
}
