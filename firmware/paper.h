/* paper.h - the papers' figures recomputed from the presets, beside the papers' own numbers. */
#ifndef PAPER_H
#define PAPER_H

#include <stdbool.h>
#include <stddef.h>

#include "params.h"

struct paper_line {
    char what[96];
    double paper; /* the paper's figure */
    double ours;  /* recomputed from the preset */
    char unit[24];
    bool checked; /* part of the 3 % test (false: shown for information) */
};

#define PAPER_MAX_LINES 32

/* Seed 000's static figures (sec. III, V). Returns the number of lines. */
int paper_static_000(const struct accum_config *cfg, struct paper_line *lines, int max);

#define TABLE1_ROWS 7
extern const double table1_boost_psi[TABLE1_ROWS];
extern const double table1_dt_lbf[TABLE1_ROWS];

struct table1_result {
    double sim_dt_lbf[TABLE1_ROWS]; /* load-cell change during the steady rise */
    double slope_sim, slope_paper;  /* least-squares lbf/psi */
    double zero_sim_psi, zero_paper_psi;
};

/* Runs the paper's practice through a roll change at each boost of Table I. Returns 0, or the
 * sim's non-zero status with a message. */
int paper_table1(const struct accum_config *cfg, struct table1_result *out, char *err,
                 size_t errlen);

/* Least-squares line y = a + b x. */
void paper_fit(const double *x, const double *y, int n, double *a, double *b);

/* `accumctl paper`: prints everything and writes the plots into dir. */
int paper_run(const struct accum_config *cfg, const char *dir, FILE *out, char *err, size_t errlen);

#endif
