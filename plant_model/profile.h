/* profile.h - line-speed references for the simulated scenarios: the rewind roll change of
 * Fig. 2 (AB ... FG) and simpler ones, as a piecewise-linear exit speed reference against a
 * constant process speed. SI units. */
#ifndef PROFILE_H
#define PROFILE_H

#include <stddef.h>

#define PROFILE_MAX_POINTS       64
#define PROFILE_MAX_ROLL_CHANGES 6

struct roll_change_params {
    double v_process_mps; /* process speed v_p, held constant */
    double t_start_s;     /* time of point A */
    double ab_s;          /* AB: exit decelerates from v_p to zero */
    double bc_s;          /* BC: exit stopped, carriage rises at v_p / N */
    double cd_s;          /* CD: exit accelerates back to v_p */
    double de_s;          /* DE: exit accelerates above v_p by the overspeed */
    double ef_s;          /* EF: exit held at v_p + overspeed; 0 = as long as it takes for the
                             carriage to return to its start */
    double fg_s;          /* FG: exit back to v_p */
    double overspeed_mps; /* exit speed above v_p during EF */
    double t_after_s;     /* settling time after G */
    int count;            /* roll changes in a row, each after the last one's settling time */
};

/* A recorded log's line-speed references (`accumctl sim --replay`), held by the caller for the
 * run: n rows, t_s strictly increasing, interpolated linearly between rows and held outside. */
struct profile_table {
    int n;
    const double *t_s;
    const double *v_p_mps; /* process drive speed reference */
    const double *v_e_mps; /* exit drive speed reference */
};

struct profile {
    const struct profile_table *table;  /* NULL, or a replay: the references come from it and
                                           the breakpoints below are unused */
    int n;                              /* breakpoints */
    double t_s[PROFILE_MAX_POINTS];     /* strictly increasing */
    double v_e_mps[PROFILE_MAX_POINTS]; /* exit speed reference at t_s[i] */
    double v_p_mps;                     /* process speed */
    double t_end_s;                     /* end of the scenario */
    double t_motion_s;                  /* first change of the exit reference (point A) */
    double ef_s;                        /* EF duration actually used */
    int n_rc;                           /* roll changes */
    double t_rc_start_s[PROFILE_MAX_ROLL_CHANGES]; /* point A of each */
};

/* Builds the roll change. Returns 0, or -1 with a message naming the offending value. */
int profile_roll_change(const struct roll_change_params *rc, int n_spans, struct profile *out,
                        char *err, size_t errlen);

/* Constant speed for duration_s. */
void profile_hold(double v_process_mps, double duration_s, struct profile *out);

/* Exit slows by dv_mps over ramp_s starting at t_start_s and stays there (steady upward carriage
 * motion) until duration_s. */
int profile_slow_exit(double v_process_mps, double dv_mps, double t_start_s, double ramp_s,
                      double duration_s, struct profile *out, char *err, size_t errlen);

/* Exit speed reference at time t (held before the first and after the last breakpoint). */
double profile_exit_ref(const struct profile *pr, double t_s);
/* Process speed reference at time t: v_p_mps, or the replay table's. */
double profile_process_ref(const struct profile *pr, double t_s);

/* A replay: the table's references, its duration the table's span (its first time is time 0 of
 * the run: the table's times are taken relative to it by the caller). */
void profile_replay(const struct profile_table *tab, struct profile *out);

/* Net carriage travel (m) the reference profile asks for, by eq. (4): integral of
 * (v_p - v_e)/N dt. */
double profile_travel(const struct profile *pr, int n_spans);

/* Highest carriage rise above the start (m) along the profile. */
double profile_max_rise(const struct profile *pr, int n_spans);

#endif
