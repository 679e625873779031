/* identify.c - see identify.h. */
#include "identify.h"
#include "units.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fsutil.h"

#define DIFF_WINDOW_S 0.5         /* velocity and acceleration: local line fits over this */
#define MOVING_V      0.3 * INCH  /* sliding: faster than this */
#define SETTLE_S      0.5         /* skip this long after a start of motion for the sliding fit */
#define REST_V        0.02 * INCH /* at rest: slower than this */
#define SMOOTH_S                                                                                   \
    0.02 /* the force is averaged over this for the breakaway: longer than                         \
            the carriage-on-strip ring (15-25 ms) the release excites */

void id_columns_default(struct id_columns *c)
{
    c->time = "time_s";
    c->position = "x_meas_in";
    c->velocity = NULL;
    c->pressure = "p_meas_psi";
    c->tension = "t_meas_lbf";
    c->p_ref = "p_ref_psi";
    c->si = false;
}

void id_free(struct id_log *log)
{
    free(log->t);
    free(log->x);
    free(log->v);
    free(log->p);
    free(log->tn);
    free(log->pref);
    memset(log, 0, sizeof *log);
}

static int find_col(char **names, int n, const char *want)
{
    if (!want || !want[0])
        return -1;
    for (int i = 0; i < n; i++)
        if (strcmp(names[i], want) == 0)
            return i;
    return -2;
}

#define MAX_COLS       ID_CSV_MAX_COLS
#define LINE_MAX_CHARS ID_CSV_LINE_MAX

/* Splits a CSV line in place (no quoting: the logs are numbers and plain names). Returns the
 * number of fields, or -1 if there are more than max. */
int id_csv_split(char *line, char **fields, int max)
{
    int n = 0;
    char *s = line;
    for (;;) {
        if (n == max)
            return -1;
        fields[n++] = s;
        char *c = strchr(s, ',');
        if (!c)
            break;
        *c = '\0';
        s = c + 1;
    }
    return n;
}

/* One line of f into buf (cap bytes), its newline (and a CR before it) dropped. Returns 1 for a
 * line, 0 at the end of the file, -1 for a line longer than LINE_MAX_CHARS, -2 for a NUL byte in
 * it, -3 for a read error. The whole line is consumed whatever the result, so that a long line
 * is never read as two: what fgets does with one. */
int id_csv_read_line(FILE *f, char *buf, size_t cap, size_t *len)
{
    size_t n = 0;
    int c, rc = 1;
    bool any = false;
    while ((c = getc(f)) != EOF && c != '\n') {
        any = true;
        if (c == '\0' && rc == 1)
            rc = -2;
        if (n < cap - 1)
            buf[n++] = (char)c;
        else if (rc == 1)
            rc = -1;
    }
    if (c == EOF && ferror(f))
        return -3;
    if (c == EOF && !any)
        return 0;
    if (n > 0 && buf[n - 1] == '\r')
        n--;
    buf[n] = '\0';
    *len = n;
    return rc;
}

/* The columns' plausible ranges in SI, for log values that are numbers but no measurement of
 * this machine: a cell such as 1e300 psi would make the fit, and the file it writes, -nan. */
static const double col_min[6] = {-1e10,      -2000 * INCH, -1000 * INCH,
                                  -100 * PSI, -50000 * LBF, -100 * PSI};
static const double col_max[6] = {1e10,        2000 * INCH, 1000 * INCH,
                                  20000 * PSI, 50000 * LBF, 20000 * PSI};

/* A cell as a number: the whole of it (blanks around it aside), plain decimal, finite, within
 * the column's plausible range. Returns 0, or -1 with the reason (after "NAME:LINE: ") in err. */
int id_csv_number(const char *cell, double *out, char *err, size_t errlen)
{
    const char *t = cell;
    while (*t == ' ' || *t == '\t')
        t++;
    errno = 0;
    char *end;
    double v = strtod(t, &end);
    const char *rest = end;
    while (*rest == ' ' || *rest == '\t')
        rest++;
    if (end == t || *rest != '\0') {
        snprintf(err, errlen, "'%s' is not a number", cell);
        return -1;
    }
    /* strtod also takes hex ("0x30c" would be 780) and the words inf and nan. */
    for (const char *c = t; c < end; c++) {
        if (!(isdigit((unsigned char)*c) || *c == '.' || *c == '-' || *c == '+' || *c == 'e' ||
              *c == 'E')) {
            snprintf(err, errlen, "'%s' is not a decimal number", cell);
            return -1;
        }
    }
    if (errno == ERANGE || !isfinite(v)) {
        snprintf(err, errlen, "'%s' is outside the range of a number", cell);
        return -1;
    }
    *out = v;
    return 0;
}

static int parse_cell(const char *cell, int k, double scale, const char *unit, double *out,
                      char *err, size_t errlen)
{
    double v;
    if (id_csv_number(cell, &v, err, errlen) != 0)
        return -1;
    double si = v * scale;
    if (!(si >= col_min[k] && si <= col_max[k])) {
        snprintf(err, errlen, "'%s' is outside the plausible %g .. %g %s", cell, col_min[k] / scale,
                 col_max[k] / scale, unit);
        return -1;
    }
    *out = si;
    return 0;
}

static const char *const col_what[6] = {"time",     "position", "velocity",
                                        "pressure", "tension",  "p_ref"};
static const char *const unit_log[6] = {"s", "in", "in/s", "psi", "lbf", "psi"};
static const char *const unit_si[6] = {"s", "m", "m/s", "Pa", "N", "Pa"};

/* A log being read: the file, its columns found in the header, and the six columns' values so
 * far (a[k] for col_what[k], n rows of cap). */
struct csv_read {
    FILE *f;
    const char *name;
    char *line, *header;
    const char *want[6]; /* the columns' names asked for */
    int idx[6];          /* their fields in a row, or -1 for an optional one not there */
    int nc;              /* the header's fields */
    double sc[6];        /* the log's unit in SI */
    const char *const *unit;
    double *a[6];
    int n, lineno;
    size_t cap;
};

/* The header: every wanted column found once (velocity and p_ref optional), with a position or
 * a velocity. 0, or -1 with the message in err. */
static int read_header(struct csv_read *c, const struct id_columns *cols, char *err, size_t errlen)
{
    const char *name = c->name;
    size_t len;
    int r = id_csv_read_line(c->f, c->header, LINE_MAX_CHARS + 1, &len);
    if (r == 0) {
        snprintf(err, errlen, "%s: empty file (expected a header row)", name);
        return -1;
    }
    if (r == -3) { /* a directory, an I/O error: not an empty log */
        snprintf(err, errlen, "%s: cannot read log: %s", name, strerror(errno ? errno : EIO));
        return -1;
    }
    if (r == -1) {
        snprintf(err, errlen, "%s:1: the header is longer than %d characters", name,
                 LINE_MAX_CHARS);
        return -1;
    }
    if (r == -2) {
        snprintf(err, errlen, "%s:1: a NUL byte in the header", name);
        return -1;
    }
    char *names[MAX_COLS];
    int nc = id_csv_split(c->header, names, MAX_COLS);
    if (nc < 0) {
        snprintf(err, errlen, "%s:1: more than %d columns in the header", name, MAX_COLS);
        return -1;
    }
    c->nc = nc;
    const char *want[6] = {cols->time,     cols->position, cols->velocity,
                           cols->pressure, cols->tension,  cols->p_ref};
    int *idx = c->idx;
    for (int k = 0; k < 6; k++) {
        c->want[k] = want[k];
        idx[k] = find_col(names, nc, want[k]);
        bool optional = k == 2 || k == 5;
        if (idx[k] == -2 && !optional) {
            snprintf(err, errlen, "%s: no %s column '%s' in the header", name, col_what[k],
                     want[k]);
            return -1;
        }
        if (idx[k] == -2)
            idx[k] = -1;
        /* A name given twice: which of the two is meant cannot be known. */
        for (int j = idx[k] + 1; idx[k] >= 0 && j < nc; j++) {
            if (strcmp(names[j], want[k]) == 0) {
                snprintf(err, errlen,
                         "%s:1: the %s column '%s' is in the header twice (columns "
                         "%d and %d)",
                         name, col_what[k], want[k], idx[k] + 1, j + 1);
                return -1;
            }
        }
    }
    if (idx[1] < 0 && idx[2] < 0) {
        snprintf(err, errlen, "%s: needs a position or a velocity column", name);
        return -1;
    }
    return 0;
}

/* One row of nf fields fl into the columns as row c->n, the columns grown when full. 0, or -1
 * with the message in err. */
static int read_row(struct csv_read *c, char **fl, int nf, char *err, size_t errlen)
{
    const char *name = c->name;
    const int *idx = c->idx;
    int n = c->n, lineno = c->lineno, nc = c->nc;
    double **a = c->a;
    if (nf != nc) {
        /* A row cut short, or one with more fields than the header: its columns cannot be
         * told apart with certainty. */
        int k = 0;
        while (k < 6 && !(nf >= 0 && idx[k] >= nf))
            k++;
        if (k < 6)
            snprintf(err, errlen, "%s:%d: %d fields, the %s column is number %d", name, lineno, nf,
                     col_what[k], idx[k] + 1);
        else if (nf < 0)
            snprintf(err, errlen, "%s:%d: more than %d fields, the header has %d", name, lineno,
                     MAX_COLS, nc);
        else
            snprintf(err, errlen, "%s:%d: %d fields, the header has %d", name, lineno, nf, nc);
        return -1;
    }
    if ((size_t)n == c->cap) {
        c->cap *= 2;
        for (int k = 0; k < 6; k++) {
            double *g = realloc(a[k], c->cap * sizeof(double));
            if (!g) {
                snprintf(err, errlen, "%s: out of memory at line %d", name, lineno);
                return -1;
            }
            a[k] = g;
        }
    }
    for (int k = 0; k < 6; k++) {
        if (idx[k] < 0) {
            a[k][n] = 0.0;
            continue;
        }
        char why[200];
        if (parse_cell(fl[idx[k]], k, c->sc[k], c->unit[k], &a[k][n], why, sizeof why) != 0) {
            snprintf(err, errlen, "%s:%d: %s column '%s' (number %d): %s", name, lineno,
                     col_what[k], c->want[k], idx[k] + 1, why);
            return -1;
        }
    }
    if (n > 0 && !(a[0][n] > a[0][n - 1])) {
        snprintf(err, errlen, "%s:%d: time %g does not increase", name, lineno, a[0][n]);
        return -1;
    }
    c->n++;
    return 0;
}

/* The rows after the header, to the end of the file. 0, or -1 with the message in err. */
static int read_rows(struct csv_read *c, char *err, size_t errlen)
{
    const char *name = c->name;
    size_t len;
    for (;;) {
        int r = id_csv_read_line(c->f, c->line, LINE_MAX_CHARS + 1, &len);
        if (r == 0)
            break;
        c->lineno++;
        if (r == -3) {
            snprintf(err, errlen, "%s:%d: cannot read log: %s", name, c->lineno,
                     strerror(errno ? errno : EIO));
            return -1;
        }
        if (r == -1) {
            snprintf(err, errlen, "%s:%d: the line is longer than %d characters", name, c->lineno,
                     LINE_MAX_CHARS);
            return -1;
        }
        if (r == -2) {
            snprintf(err, errlen, "%s:%d: a NUL byte in the line", name, c->lineno);
            return -1;
        }
        if (len == 0)
            continue; /* a blank line (the file's last, often) */
        char *fl[MAX_COLS];
        int nf = id_csv_split(c->line, fl, MAX_COLS);
        if (read_row(c, fl, nf, err, errlen) != 0)
            return -1;
    }
    return 0;
}

/* The header, the columns' first room, the rows, and enough of them. 0, or -1 with the message
 * in err. */
static int read_log(struct csv_read *c, const struct id_columns *cols, char *err, size_t errlen)
{
    const char *name = c->name;
    if (!c->line || !c->header) {
        snprintf(err, errlen, "%s: out of memory", name);
        return -1;
    }
    if (read_header(c, cols, err, errlen) != 0)
        return -1;
    const double sc[6] = {1.0, INCH, INCH, PSI, LBF, PSI};
    for (int k = 0; k < 6; k++)
        c->sc[k] = cols->si ? 1.0 : sc[k];
    c->unit = cols->si ? unit_si : unit_log;
    c->cap = 4096;
    for (int k = 0; k < 6; k++) {
        c->a[k] = malloc(c->cap * sizeof(double));
        if (!c->a[k]) {
            snprintf(err, errlen, "%s: out of memory", name);
            return -1;
        }
    }
    if (read_rows(c, err, errlen) != 0)
        return -1;
    if (c->n < 100) {
        snprintf(err, errlen, "%s: %d rows; a log of motion needs more", name, c->n);
        return -1;
    }
    return 0;
}

int id_load_csv_stream(FILE *f, const char *name, const struct id_columns *cols, struct id_log *log,
                       char *err, size_t errlen)
{
    memset(log, 0, sizeof *log);
    struct csv_read c = {.f = f, .name = name, .idx = {-1, -1, -1, -1, -1, -1}, .lineno = 1};
    c.line = malloc(LINE_MAX_CHARS + 1);
    c.header = malloc(LINE_MAX_CHARS + 1);
    int rc = read_log(&c, cols, err, errlen);
    free(c.line);
    free(c.header);
    double **a = c.a;
    log->n = c.n;
    log->t = a[0];
    log->x = a[1];
    log->p = a[3];
    log->tn = a[4];
    log->pref = a[5];
    log->has_pref = rc == 0 && c.idx[5] >= 0;
    log->has_v = rc == 0 && c.idx[2] >= 0;
    if (log->has_v)
        log->v = a[2];
    else
        free(a[2]);
    if (rc != 0)
        id_free(log);
    return rc;
}

int id_load_csv(const char *path, const struct id_columns *cols, struct id_log *log, char *err,
                size_t errlen)
{
    memset(log, 0, sizeof *log);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open log: %s", path, strerror(errno));
        return -1;
    }
    errno = 0;
    int rc = id_load_csv_stream(f, path, cols, log, err, errlen);
    fclose(f);
    return rc;
}

/* The slope of a least-squares line through y over DIFF_WINDOW_S centred on each sample: a
 * derivative with the noise of every sample in the window averaged (a plain difference of the
 * end points leaves enough noise on a 100 Hz position to bias a regression on it). Running
 * sums, with time taken from the window's centre to keep them well conditioned. */
static void differentiate(const double *t, const double *y, int n, double *dy)
{
    int lo = 0, hi = -1;
    double st = 0, sy = 0, stt = 0, sty = 0, t0 = n ? t[0] : 0.0;
    for (int i = 0; i < n; i++) {
        if (i % 4096 == 0) {
            /* re-centre the sums now and then */
            t0 = t[i];
            st = sy = stt = sty = 0;
            for (int j = lo; j <= hi; j++) {
                double tj = t[j] - t0;
                st += tj;
                sy += y[j];
                stt += tj * tj;
                sty += tj * y[j];
            }
        }
        while (hi + 1 < n && t[hi + 1] - t[i] <= 0.5 * DIFF_WINDOW_S) {
            hi++;
            double tj = t[hi] - t0;
            st += tj;
            sy += y[hi];
            stt += tj * tj;
            sty += tj * y[hi];
        }
        while (lo < hi && t[i] - t[lo] > 0.5 * DIFF_WINDOW_S) {
            double tj = t[lo] - t0;
            st -= tj;
            sy -= y[lo];
            stt -= tj * tj;
            sty -= tj * y[lo];
            lo++;
        }
        double m = (double)(hi - lo + 1);
        double den = m * stt - st * st;
        dy[i] = m > 2 && den > 0.0 ? (m * sty - st * sy) / den : 0.0;
    }
}

struct fit {
    double sx, sy, sxx, sxy, syy;
    long n;
};

static void fit_add(struct fit *f, double x, double y)
{
    f->sx += x;
    f->sy += y;
    f->sxx += x * x;
    f->sxy += x * y;
    f->syy += y * y;
    f->n++;
}

/* y = a + b x, with standard errors. */
static int fit_solve(const struct fit *f, double *a, double *b, double *se_a, double *se_b)
{
    double n = (double)f->n;
    double den = n * f->sxx - f->sx * f->sx;
    if (f->n < 10 || den <= 0.0)
        return -1;
    *b = (n * f->sxy - f->sx * f->sy) / den;
    *a = (f->sy - *b * f->sx) / n;
    double sse = f->syy - *a * f->sy - *b * f->sxy;
    /* A sum that overflowed leaves sse not finite: kept so, for the caller to see. */
    double s2 = sse > 0.0 || !isfinite(sse) ? sse / (n - 2.0) : 0.0;
    *se_b = sqrt(s2 * n / den);
    *se_a = sqrt(s2 * f->sxx / den);
    return 0;
}

struct events {
    double sum, sum2;
    int n;
};

static void ev_add(struct events *e, double v)
{
    e->sum += v;
    e->sum2 += v * v;
    e->n++;
}

/* What the logs give the fit: the sliding samples and the breakaway events, each way. */
struct friction_sums {
    struct fit up, dn;
    struct events eu, ed;
};

/* One log's sliding samples and starts of motion into the sums, p the controller's model. */
static void friction_log(struct id_log *g, const struct ctl_model *p, struct friction_sums *fs)
{
    int n = g->n;
    if (!g->has_v) {
        g->v = malloc((size_t)n * sizeof(double));
        differentiate(g->t, g->x, n, g->v);
    }
    double *acc = malloc((size_t)n * sizeof(double));
    double *force = malloc((size_t)n * sizeof(double));
    double *smooth = malloc((size_t)n * sizeof(double));
    differentiate(g->t, g->v, n, acc);
    for (int i = 0; i < n; i++)
        force[i] = g->p[i] * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - p->n_spans * g->tn[i] -
                   p->m_c_kg * acc[i];
    /* Moving average of the force over SMOOTH_S, for the breakaway. */
    double run = 0.0;
    int lo = 0;
    for (int i = 0; i < n; i++) {
        run += force[i];
        while (g->t[i] - g->t[lo] > SMOOTH_S) {
            run -= force[lo];
            lo++;
        }
        smooth[i] = run / (i - lo + 1);
    }
    /* Sliding samples, away from the transients after each start. */
    double t_start = -1e9;
    int prev_dir = 0;
    double t_rest = -1e9; /* last time seen at rest */
    for (int i = 0; i < n; i++) {
        double v = g->v[i];
        int dir = v > MOVING_V ? 1 : (v < -MOVING_V ? -1 : 0);
        if (fabs(v) < REST_V)
            t_rest = g->t[i];
        if (dir != 0 && dir != prev_dir) {
            t_start = g->t[i];
            /* A start of motion: the breakaway is the extreme of the force from the last
             * rest until the motion is under way. */
            double lo_t = t_rest - 0.3, hi_t = g->t[i] + 0.05;
            double ext = dir > 0 ? -INFINITY : INFINITY;
            for (int j = i; j >= 0 && g->t[j] >= lo_t; j--)
                ext = dir > 0 ? fmax(ext, smooth[j]) : fmin(ext, smooth[j]);
            for (int j = i + 1; j < n && g->t[j] <= hi_t; j++)
                ext = dir > 0 ? fmax(ext, smooth[j]) : fmin(ext, smooth[j]);
            if (isfinite(ext)) {
                if (dir > 0)
                    ev_add(&fs->eu, ext);
                else
                    ev_add(&fs->ed, -ext);
            }
        }
        if (dir != 0)
            prev_dir = dir;
        if (dir == 0 || g->t[i] - t_start < SETTLE_S)
            continue;
        if (dir > 0)
            fit_add(&fs->up, v, force[i]);
        else
            fit_add(&fs->dn, -v, -force[i]);
    }
    free(acc);
    free(force);
    free(smooth);
}

/* Every figure printed and written must be a number: a fit whose sums overflowed is refused,
 * not printed or written as -nan. (static_se is NaN by design below two starts.) 0, or -1 with
 * the message in err. */
static int friction_finite(const struct id_result *r, char *err, size_t errlen)
{
    const struct id_dir *d[2] = {&r->up, &r->down};
    const char *name[2] = {"up", "down"};
    for (int k = 0; k < 2; k++) {
        const struct id_dir *q = d[k];
        double v[6] = {q->coulomb_n,  q->coulomb_se, q->viscous_nspm,
                       q->viscous_se, q->static_n,   q->events > 1 ? q->static_se : 0.0};
        bool finite = isfinite(q->static_n / q->coulomb_n);
        for (int i = 0; i < 6; i++)
            finite = finite && isfinite(v[i]);
        if (!finite) {
            snprintf(err, errlen,
                     "identify: the fit is not finite (%s: Coulomb %g +- %g lbf, viscous %g +- %g "
                     "lbf*s/in, breakaway %g lbf): a value in the logs too large for the sums; "
                     "nothing is written",
                     name[k], q->coulomb_n / LBF, q->coulomb_se / LBF, q->viscous_nspm * INCH / LBF,
                     q->viscous_se * INCH / LBF, q->static_n / LBF);
            return -1;
        }
    }
    return 0;
}

int id_friction(struct id_log *logs, int n_logs, const struct accum_config *cfg,
                struct id_result *r, char *err, size_t errlen)
{
    /* The controller's model: on a line, the log is all there is of the plant. */
    const struct ctl_model *p = &cfg->ctl.model;
    struct friction_sums fs = {0};
    for (int L = 0; L < n_logs; L++)
        friction_log(&logs[L], p, &fs);
    memset(r, 0, sizeof *r);
    if (fit_solve(&fs.up, &r->up.coulomb_n, &r->up.viscous_nspm, &r->up.coulomb_se,
                  &r->up.viscous_se) != 0 ||
        fit_solve(&fs.dn, &r->down.coulomb_n, &r->down.viscous_nspm, &r->down.coulomb_se,
                  &r->down.viscous_se) != 0) {
        snprintf(err, errlen,
                 "identify: not enough sliding both ways (%ld samples up, %ld down above %.1f "
                 "in/s); log a roll change",
                 fs.up.n, fs.dn.n, MOVING_V / INCH);
        return -1;
    }
    r->up.samples = fs.up.n;
    r->down.samples = fs.dn.n;
    struct events *ev[2] = {&fs.eu, &fs.ed};
    struct id_dir *d[2] = {&r->up, &r->down};
    for (int k = 0; k < 2; k++) {
        d[k]->events = ev[k]->n;
        if (ev[k]->n == 0) {
            d[k]->static_n = d[k]->coulomb_n;
            d[k]->static_se = NAN;
            continue;
        }
        double m = ev[k]->sum / ev[k]->n;
        double var = ev[k]->n > 1 ? (ev[k]->sum2 - ev[k]->n * m * m) / (ev[k]->n - 1) : 0.0;
        d[k]->static_n = m;
        d[k]->static_se = ev[k]->n > 1 ? sqrt(fmax(var, 0.0) / ev[k]->n) : NAN;
        if (ev[k]->n > 1 && !isfinite(var))
            d[k]->static_se = var; /* fmax would hide a NaN */
    }
    return friction_finite(r, err, errlen);
}

void id_print(const struct id_result *r, FILE *out)
{
    const struct id_dir *d[2] = {&r->up, &r->down};
    const char *name[2] = {"up", "down"};
    fprintf(out, "friction identified from the force balance P A - M g - N t - M a:\n");
    for (int k = 0; k < 2; k++) {
        fprintf(out, "  %-4s Coulomb   %9.0f lbf     +- %6.0f  (%ld sliding samples)\n", name[k],
                d[k]->coulomb_n / LBF, d[k]->coulomb_se / LBF, d[k]->samples);
        fprintf(out, "       viscous   %9.1f lbf*s/in +- %6.1f\n", d[k]->viscous_nspm * INCH / LBF,
                d[k]->viscous_se * INCH / LBF);
        if (d[k]->events > 0)
            fprintf(out, "       breakaway %9.0f lbf     +- %6.0f  (%d starts; %.3f x Coulomb)\n",
                    d[k]->static_n / LBF, isnan(d[k]->static_se) ? 0.0 : d[k]->static_se / LBF,
                    d[k]->events, d[k]->static_n / d[k]->coulomb_n);
        else
            fprintf(out, "       breakaway  (no start of motion in the logs)\n");
    }
}

int id_write_config(const struct id_result *r, const char *path, char *err, size_t errlen)
{
    struct outfile out;
    FILE *f = outfile_create(&out, path, err, errlen);
    if (!f)
        return -1;
    double ru = r->up.static_n / r->up.coulomb_n, rd = r->down.static_n / r->down.coulomb_n;
    fprintf(f,
            "; friction compensation identified by accumctl identify\n[comp]\n"
            "coulomb_up = %.1f lbf\nviscous_up = %.2f lbf*s/in\nstatic_ratio_up = %.4f\n"
            "coulomb_down = %.1f lbf\nviscous_down = %.2f lbf*s/in\nstatic_ratio_down = %.4f\n",
            r->up.coulomb_n / LBF, fmax(r->up.viscous_nspm, 0.0) * INCH / LBF,
            ru < 1.0 ? 1.0 : (ru > 3.0 ? 3.0 : ru), r->down.coulomb_n / LBF,
            fmax(r->down.viscous_nspm, 0.0) * INCH / LBF, rd < 1.0 ? 1.0 : (rd > 3.0 ? 3.0 : rd));
    return outfile_close(&out, err, errlen);
}

int id_boost_sweep(struct id_log *logs, int n_logs, struct boost_sweep *out, char *err,
                   size_t errlen)
{
    if (n_logs < 2 || n_logs > 16) {
        snprintf(err, errlen, "identify --boost-sweep: needs 2..16 logs, got %d", n_logs);
        return -1;
    }
    out->n = n_logs;
    struct fit f = {0};
    for (int L = 0; L < n_logs; L++) {
        struct id_log *g = &logs[L];
        if (!g->has_pref) {
            snprintf(err, errlen, "identify --boost-sweep: log %d has no pressure reference column",
                     L + 1);
            return -1;
        }
        if (!g->has_v) {
            g->v = malloc((size_t)g->n * sizeof(double));
            differentiate(g->t, g->x, g->n, g->v);
        }
        double vmax = 0.0;
        for (int i = 0; i < g->n; i++)
            vmax = fmax(vmax, g->v[i]);
        if (vmax < MOVING_V) {
            snprintf(err, errlen, "identify --boost-sweep: log %d has no upward motion", L + 1);
            return -1;
        }
        /* Before motion: until a second before the carriage first clearly moves; the steady
         * rise: above 90 % of its top speed. */
        double s0 = 0, sp0 = 0, s1 = 0, sp1 = 0;
        long n0 = 0, n1 = 0;
        double t_move = g->t[g->n - 1];
        for (int i = 0; i < g->n; i++)
            if (fabs(g->v[i]) > MOVING_V) {
                t_move = g->t[i];
                break;
            }
        for (int i = 0; i < g->n; i++) {
            if (g->t[i] < t_move - 1.0) {
                s0 += g->tn[i];
                sp0 += g->pref[i];
                n0++;
            } else if (g->v[i] > 0.9 * vmax) {
                s1 += g->tn[i];
                sp1 += g->pref[i];
                n1++;
            }
        }
        if (n0 < 10 || n1 < 10) {
            snprintf(err, errlen, "identify --boost-sweep: log %d needs rest before the rise",
                     L + 1);
            return -1;
        }
        out->boost_pa[L] = sp1 / n1 - sp0 / n0;
        out->dt_n[L] = s1 / n1 - s0 / n0;
        fit_add(&f, out->boost_pa[L], out->dt_n[L]);
    }
    double n = (double)f.n, den = n * f.sxx - f.sx * f.sx;
    if (den <= 0.0) {
        snprintf(err, errlen, "identify --boost-sweep: the logs need different boosts");
        return -1;
    }
    double b = (n * f.sxy - f.sx * f.sy) / den;
    double a = (f.sy - b * f.sx) / n;
    out->slope_n_per_pa = b;
    out->zero_boost_pa = -a / b;
    return 0;
}
