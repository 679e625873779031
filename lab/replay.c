/* replay.c - see replay.h. */
#include "replay.h"
#include "units.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"

enum { C_TIME, C_VP, C_VE, C_VE_REF, C_X, C_P, C_VP_REF, C_COUNT };

static const char *const col_name[C_COUNT] = {
    "time_s", "v_p_ftmin", "v_e_ftmin", "v_e_ref_ftmin", "x_c_in", "p_c_psi", "v_p_ref_ftmin"};
static const double col_scale[C_COUNT] = {1.0, FTMIN, FTMIN, FTMIN, INCH, PSI, FTMIN};
/* Plausible ranges in the log's units. */
static const double col_lo[C_COUNT] = {-1e10, -10000, -10000, -10000, -2000, -100, -10000};
static const double col_hi[C_COUNT] = {1e10, 10000, 10000, 10000, 2000, 20000, 10000};

void replay_free(struct replay_log *log)
{
    free(log->t_s);
    free(log->v_p_ref);
    free(log->v_e_ref);
    memset(log, 0, sizeof *log);
}

int replay_load(const char *path, struct replay_log *log, char *err, size_t errlen)
{
    memset(log, 0, sizeof *log);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "--replay %s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    char *line = malloc(ID_CSV_LINE_MAX + 1);
    int rc = -1, lineno = 1, idx[C_COUNT];
    size_t len, cap = 0;
    if (!line) {
        snprintf(err, errlen, "--replay %s: out of memory", path);
        goto done;
    }
    int r = id_csv_read_line(f, line, ID_CSV_LINE_MAX + 1, &len);
    if (r == 0 || r == -3 || r == -1 || r == -2) {
        snprintf(err, errlen, "--replay %s:1: %s", path,
                 r == 0    ? "empty file (expected a header row)"
                 : r == -3 ? "cannot read the log"
                 : r == -1 ? "the header is too long"
                           : "a NUL byte in the header");
        goto done;
    }
    char *names[ID_CSV_MAX_COLS];
    int nc = id_csv_split(line, names, ID_CSV_MAX_COLS);
    if (nc < 0) {
        snprintf(err, errlen, "--replay %s:1: more than %d columns in the header", path,
                 ID_CSV_MAX_COLS);
        goto done;
    }
    bool run_csv = false;
    for (int k = 0; k < C_COUNT; k++) {
        idx[k] = -1;
        for (int i = 0; i < nc; i++) {
            if (strcmp(names[i], col_name[k]) != 0)
                continue;
            if (idx[k] >= 0) {
                snprintf(err, errlen, "--replay %s:1: the column '%s' is in the header twice", path,
                         col_name[k]);
                goto done;
            }
            idx[k] = i;
        }
    }
    for (int i = 0; i < nc; i++)
        run_csv |= strcmp(names[i], "p_comp_psi") == 0;
    for (int k = 0; k < C_VP_REF; k++) {
        if (idx[k] >= 0)
            continue;
        if (run_csv)
            snprintf(err, errlen,
                     "--replay %s: this is accumctl run --csv's log, which has no line speeds "
                     "(no column '%s'); replay a flight-recorder log (accumctl record) or a sim "
                     "--csv log",
                     path, col_name[k]);
        else
            snprintf(err, errlen, "--replay %s:1: no column '%s' in the header", path, col_name[k]);
        goto done;
    }
    log->has_v_p_ref = idx[C_VP_REF] >= 0;
    for (;;) {
        r = id_csv_read_line(f, line, ID_CSV_LINE_MAX + 1, &len);
        if (r == 0)
            break;
        lineno++;
        if (r < 0) {
            snprintf(err, errlen, "--replay %s:%d: %s", path, lineno,
                     r == -3   ? "cannot read the log"
                     : r == -1 ? "the line is too long"
                               : "a NUL byte in the line");
            goto done;
        }
        if (len == 0)
            continue;
        char *fl[ID_CSV_MAX_COLS];
        int nf = id_csv_split(line, fl, ID_CSV_MAX_COLS);
        if (nf != nc) {
            snprintf(err, errlen, "--replay %s:%d: %d fields, the header has %d", path, lineno, nf,
                     nc);
            goto done;
        }
        if ((size_t)log->n == cap) {
            cap = cap ? 2 * cap : 4096;
            double *a = realloc(log->t_s, cap * sizeof *a);
            if (a)
                log->t_s = a;
            double *b = a ? realloc(log->v_p_ref, cap * sizeof *b) : NULL;
            if (b)
                log->v_p_ref = b;
            double *c = b ? realloc(log->v_e_ref, cap * sizeof *c) : NULL;
            if (!c) {
                snprintf(err, errlen, "--replay %s:%d: out of memory", path, lineno);
                goto done;
            }
            log->v_e_ref = c;
        }
        double v[C_COUNT] = {0};
        for (int k = 0; k < C_COUNT; k++) {
            if (idx[k] < 0)
                continue;
            char why[200];
            const char *cell = fl[idx[k]];
            if (id_csv_number(cell, &v[k], why, sizeof why) != 0) {
                snprintf(err, errlen, "--replay %s:%d: column '%s' (number %d): %s", path, lineno,
                         col_name[k], idx[k] + 1, why);
                goto done;
            }
            if (!(v[k] >= col_lo[k] && v[k] <= col_hi[k])) {
                snprintf(err, errlen,
                         "--replay %s:%d: column '%s' (number %d): '%s' is outside the "
                         "plausible %g .. %g",
                         path, lineno, col_name[k], idx[k] + 1, cell, col_lo[k], col_hi[k]);
                goto done;
            }
            v[k] *= col_scale[k];
        }
        int n = log->n;
        if (n == 0) {
            log->t0_s = v[C_TIME];
            log->x0_m = v[C_X];
            log->p0_pa = v[C_P];
        } else if (!(v[C_TIME] - log->t0_s > log->t_s[n - 1])) {
            snprintf(err, errlen, "--replay %s:%d: column 'time_s': %s does not increase", path,
                     lineno, fl[idx[C_TIME]]);
            goto done;
        }
        log->t_s[n] = v[C_TIME] - log->t0_s;
        /* Without the process drive's reference its own speed stands for it (see replay.h). */
        log->v_p_ref[n] = log->has_v_p_ref ? v[C_VP_REF] : v[C_VP];
        log->v_e_ref[n] = v[C_VE_REF];
        log->n++;
    }
    if (log->n < 2) {
        snprintf(err, errlen, "--replay %s: %d rows of data, 2 at least are needed", path, log->n);
        goto done;
    }
    log->tab = (struct profile_table){
        .n = log->n, .t_s = log->t_s, .v_p_mps = log->v_p_ref, .v_e_mps = log->v_e_ref};
    rc = 0;
done:
    free(line);
    fclose(f);
    if (rc != 0)
        replay_free(log);
    return rc;
}
