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
    bool checked; /* held to the paper's figure within 3 % (false: shown for information) */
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

/* Runs the paper's practice through a roll change at each boost of Table I. Returns 0, or -1
 * with a message. */
int paper_table1(const struct accum_config *cfg, struct table1_result *out, char *err,
                 size_t errlen);

/* Least-squares line y = a + b x. */
void paper_fit(const double *x, const double *y, int n, double *a, double *b);

/* The span model's tension loss along the spans and differences during acceleration, as a plot. */
int paper_spans_plot(const struct accum_config *cfg, const char *dir, FILE *out, char *err,
                     size_t errlen);

/* `accumctl paper`: prints everything and writes the plots into dir. */
int paper_run(const struct accum_config *cfg, const char *dir, FILE *out, char *err, size_t errlen);

#endif

/* --- seed 001 (Xu, Li, Chen): the gas spring --- */
#ifndef PAPER001_H
#define PAPER001_H
#include "heave.h"

#define IDX_PAIRS 5
/* Synthetic (p, V) pairs from the rig's gas over a bench stroke, and n recovered from them by
 * eq. (8), each pair against the first. */
struct index_result {
    double p_pa[IDX_PAIRS + 1], v_m3[IDX_PAIRS + 1];
    double n_each[IDX_PAIRS], n_mean, n_true;
};
void paper_001_index(const struct accum_config *cfg, struct index_result *out);

/* The rig (anchored) at bench amplitude amp_m and period. */
void paper_001_ripple(const struct accum_config *cfg, double amp_m, double period_s,
                      struct heave_result *out);

/* Tension ripple against gas volume: V_0 scaled by each factor. */
void paper_001_volume_sweep(const struct accum_config *cfg, const double *scale, int n,
                            double *ripple_n, double *p_ripple_pa);

/* Hanging load, damping set for zeta: simulated amplification |load| / |bench| at each lambda. */
void paper_001_amplification(const struct accum_config *cfg, double zeta, const double *lambda,
                             int n, double *amp_sim, double *omega_n);

int paper_001_run(const struct accum_config *cfg, const char *dir, FILE *out, char *err,
                  size_t errlen);
#endif
