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

/* A log being read: the file, where its columns are, and the rows so far in log. */
struct replay_read {
    FILE *f;
    const char *path;
    char *line;
    int idx[C_COUNT]; /* each column's field, or -1 */
    int nc;           /* the header's fields */
    int lineno;
    size_t cap; /* the rows log's arrays have room for */
    struct replay_log *log;
};

/* The header: each column found once, all but v_p_ref_ftmin required. 0, or -1 with the
 * message in err. */
static int read_header(struct replay_read *rr, char *err, size_t errlen)
{
    const char *path = rr->path;
    int *idx = rr->idx;
    size_t len;
    int r = id_csv_read_line(rr->f, rr->line, ID_CSV_LINE_MAX + 1, &len);
    if (r == 0 || r == -3 || r == -1 || r == -2) {
        snprintf(err, errlen, "--replay %s:1: %s", path,
                 r == 0    ? "empty file (expected a header row)"
                 : r == -3 ? "cannot read the log"
                 : r == -1 ? "the header is too long"
                           : "a NUL byte in the header");
        return -1;
    }
    char *names[ID_CSV_MAX_COLS];
    int nc = id_csv_split(rr->line, names, ID_CSV_MAX_COLS);
    if (nc < 0) {
        snprintf(err, errlen, "--replay %s:1: more than %d columns in the header", path,
                 ID_CSV_MAX_COLS);
        return -1;
    }
    rr->nc = nc;
    bool run_csv = false;
    for (int k = 0; k < C_COUNT; k++) {
        idx[k] = -1;
        for (int i = 0; i < nc; i++) {
            if (strcmp(names[i], col_name[k]) != 0)
                continue;
            if (idx[k] >= 0) {
                snprintf(err, errlen, "--replay %s:1: the column '%s' is in the header twice", path,
                         col_name[k]);
                return -1;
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
        return -1;
    }
    rr->log->has_v_p_ref = idx[C_VP_REF] >= 0;
    return 0;
}

/* Room for one more row in the log's arrays. 0, or -1 with the message in err. */
static int make_room(struct replay_read *rr, char *err, size_t errlen)
{
    struct replay_log *log = rr->log;
    if ((size_t)log->n != rr->cap)
        return 0;
    rr->cap = rr->cap ? 2 * rr->cap : 4096;
    size_t cap = rr->cap;
    double *a = realloc(log->t_s, cap * sizeof *a);
    if (a)
        log->t_s = a;
    double *b = a ? realloc(log->v_p_ref, cap * sizeof *b) : NULL;
    if (b)
        log->v_p_ref = b;
    double *c = b ? realloc(log->v_e_ref, cap * sizeof *c) : NULL;
    if (!c) {
        snprintf(err, errlen, "--replay %s:%d: out of memory", rr->path, rr->lineno);
        return -1;
    }
    log->v_e_ref = c;
    return 0;
}

/* One row's fields fl into the log: each cell a plausible number, time increasing. 0, or -1
 * with the message in err. */
static int read_row(struct replay_read *rr, char **fl, char *err, size_t errlen)
{
    const char *path = rr->path;
    const int *idx = rr->idx;
    int lineno = rr->lineno;
    struct replay_log *log = rr->log;
    double v[C_COUNT] = {0};
    for (int k = 0; k < C_COUNT; k++) {
        if (idx[k] < 0)
            continue;
        char why[200];
        const char *cell = fl[idx[k]];
        if (id_csv_number(cell, &v[k], why, sizeof why) != 0) {
            snprintf(err, errlen, "--replay %s:%d: column '%s' (number %d): %s", path, lineno,
                     col_name[k], idx[k] + 1, why);
            return -1;
        }
        if (!(v[k] >= col_lo[k] && v[k] <= col_hi[k])) {
            snprintf(err, errlen,
                     "--replay %s:%d: column '%s' (number %d): '%s' is outside the "
                     "plausible %g .. %g",
                     path, lineno, col_name[k], idx[k] + 1, cell, col_lo[k], col_hi[k]);
            return -1;
        }
        v[k] *= col_scale[k];
    }
    int n = log->n;
    if (n == 0) {
        log->t0_s = v[C_TIME];
        log->x0_m = v[C_X];
        log->p0_pa = v[C_P];
    } else if (!(v[C_TIME] - log->t0_s > log->t_s[n - 1])) {
        snprintf(err, errlen, "--replay %s:%d: column 'time_s': %s does not increase", path, lineno,
                 fl[idx[C_TIME]]);
        return -1;
    }
    log->t_s[n] = v[C_TIME] - log->t0_s;
    /* Without the process drive's reference its own speed stands for it (see replay.h). */
    log->v_p_ref[n] = log->has_v_p_ref ? v[C_VP_REF] : v[C_VP];
    log->v_e_ref[n] = v[C_VE_REF];
    log->n++;
    return 0;
}

/* The rows after the header, to the end of the file. 0, or -1 with the message in err. */
static int read_rows(struct replay_read *rr, char *err, size_t errlen)
{
    const char *path = rr->path;
    size_t len;
    for (;;) {
        int r = id_csv_read_line(rr->f, rr->line, ID_CSV_LINE_MAX + 1, &len);
        if (r == 0)
            break;
        rr->lineno++;
        if (r < 0) {
            snprintf(err, errlen, "--replay %s:%d: %s", path, rr->lineno,
                     r == -3   ? "cannot read the log"
                     : r == -1 ? "the line is too long"
                               : "a NUL byte in the line");
            return -1;
        }
        if (len == 0)
            continue;
        char *fl[ID_CSV_MAX_COLS];
        int nf = id_csv_split(rr->line, fl, ID_CSV_MAX_COLS);
        if (nf != rr->nc) {
            snprintf(err, errlen, "--replay %s:%d: %d fields, the header has %d", path, rr->lineno,
                     nf, rr->nc);
            return -1;
        }
        if (make_room(rr, err, errlen) != 0 || read_row(rr, fl, err, errlen) != 0)
            return -1;
    }
    return 0;
}

/* The header, the rows, and enough of them for a table. 0, or -1 with the message in err. */
static int read_log(struct replay_read *rr, char *err, size_t errlen)
{
    struct replay_log *log = rr->log;
    if (!rr->line) {
        snprintf(err, errlen, "--replay %s: out of memory", rr->path);
        return -1;
    }
    if (read_header(rr, err, errlen) != 0 || read_rows(rr, err, errlen) != 0)
        return -1;
    if (log->n < 2) {
        snprintf(err, errlen, "--replay %s: %d rows of data, 2 at least are needed", rr->path,
                 log->n);
        return -1;
    }
    log->tab = (struct profile_table){
        .n = log->n, .t_s = log->t_s, .v_p_mps = log->v_p_ref, .v_e_mps = log->v_e_ref};
    return 0;
}

int replay_load(const char *path, struct replay_log *log, char *err, size_t errlen)
{
    memset(log, 0, sizeof *log);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "--replay %s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    struct replay_read rr = {.f = f, .path = path, .lineno = 1, .log = log};
    rr.line = malloc(ID_CSV_LINE_MAX + 1);
    int rc = read_log(&rr, err, errlen);
    free(rr.line);
    fclose(f);
    if (rc != 0)
        replay_free(log);
    return rc;
}
