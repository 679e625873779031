/* identify.h - friction identification from logs of carriage motion (`accumctl identify`).
 *
 * From the force balance of the carriage, eq. (15), with measured quantities only:
 *     F_f = P_c A_cyl - M_c g - N t - M_c a
 * (pressure and tension from their transducers, velocity and acceleration differentiated from
 * the carriage position), the sliding friction is fitted per direction by least squares as
 * F_c + F_v |v| (Coulomb and viscous, with their standard errors), and the breakaway force as
 * the extreme of F_f around each start of motion (mean and standard error over the starts).
 * The boost sweep: from logs of the paper's practice at several boosts, the load-cell change
 * during the steady rise against the boost, fitted by a line, gives the boost that zeroes it. */
#ifndef IDENTIFY_H
#define IDENTIFY_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "params.h"

/* Which CSV columns hold what. Defaults are the names of accumctl's own log, in its units
 * (s, in, psi, lbf); with si = true the columns are in s, m, Pa, N. */
struct id_columns {
    const char *time;
    const char *position;
    const char *velocity; /* NULL or "": differentiate the position */
    const char *pressure;
    const char *tension;
    const char *p_ref; /* boost sweep only */
    bool si;
};

void id_columns_default(struct id_columns *c);

struct id_log {
    int n;
    double *t, *x, *v, *p, *tn, *pref; /* SI; v is NULL until computed */
    bool has_v, has_pref;
};

/* Loads a CSV with a header row. Every cell of a wanted column must be a plain decimal number,
 * whole, finite and within its column's plausible range (SI: time within +-1e10 s, position
 * +-2000 in, velocity +-1000 in/s, pressure and p_ref -100 .. 20000 psi, tension +-50000 lbf);
 * every row has the header's number of fields; a line is at most 4095 characters, NUL bytes
 * refused; time increases; 100 rows at least. Returns 0, or -1 with a message naming the file,
 * the line, the column and the value. */
int id_load_csv(const char *path, const struct id_columns *cols, struct id_log *log, char *err,
                size_t errlen);
/* The same from an open stream (a file, or a buffer through fmemopen), name standing for the
 * file in the messages. */
int id_load_csv_stream(FILE *f, const char *name, const struct id_columns *cols, struct id_log *log,
                       char *err, size_t errlen);
void id_free(struct id_log *log);

/* The reader's parts, shared with `sim --replay`'s (replay.c). */
#define ID_CSV_MAX_COLS 64
#define ID_CSV_LINE_MAX 4095 /* a line's characters, its newline not counted */
/* One line of f into buf (cap bytes), its newline (and a CR before it) dropped. 1 for a line, 0
 * at the end, -1 longer than cap - 1, -2 a NUL byte in it, -3 a read error; the whole line is
 * consumed whatever the result. */
int id_csv_read_line(FILE *f, char *buf, size_t cap, size_t *len);
/* Splits a line in place at its commas; the number of fields, or -1 if more than max. */
int id_csv_split(char *line, char **fields, int max);
/* A cell as a number: the whole of it (blanks around it aside), plain decimal (no hex, inf or
 * nan), finite. 0, or -1 with the reason in err. */
int id_csv_number(const char *cell, double *out, char *err, size_t errlen);

struct id_dir {
    double coulomb_n, coulomb_se;
    double viscous_nspm, viscous_se;
    double static_n, static_se;
    long samples;
    int events;
};

struct id_result {
    struct id_dir up, down;
};

/* Fits the friction from the logs, using the geometry of cfg (N, M_c, A_cyl). Returns 0, or -1
 * with a message: too little sliding, or a fit that is not finite (a log a cell of which
 * overflows the sums), which is refused rather than printed or written. */
int id_friction(struct id_log *logs, int n_logs, const struct accum_config *cfg,
                struct id_result *r, char *err, size_t errlen);

void id_print(const struct id_result *r, FILE *out);

/* Writes the compensation parameters (comp.*) as an INI file accumctl reads with --config. */
int id_write_config(const struct id_result *r, const char *path, char *err, size_t errlen);

struct boost_sweep {
    int n;
    double boost_pa[16], dt_n[16];
    double zero_boost_pa, slope_n_per_pa;
};

/* Boost sweep over logs of the paper's practice. */
int id_boost_sweep(struct id_log *logs, int n_logs, struct boost_sweep *out, char *err,
                   size_t errlen);

#endif
