/* ctl.h - the accumulator's control law: a pure step function.
 *
 * No I/O, no clock, no allocation, no globals: ctl_step() reads its coefficients and inputs,
 * updates its state and writes its outputs. The caller owns all three and calls it once per
 * fixed period coef->dt_s.
 *
 * Strategies (coef->strategy):
 *  - CTL_STRATEGY_PAPER: the line's present practice (seed 000, sec. V): the pressure loop
 *    regulates P_ref (780 psi) and adds a constant boost while v_p - v_e >= the threshold
 *    (25 ft/min). No tension feedback.
 *  - CTL_STRATEGY_PID: cascade tension -> pressure -> spool with no friction or boost
 *    compensation: P_ref = P_ff + tension trim, P_ff = (M_c g + N t_ref) / A_cyl.
 *  - CTL_STRATEGY_MODEL: the cascade plus model-based compensation: the carriage velocity
 *    predicted from the line speeds by eq. (4), v^ = (v_p - v_e)/N (v_e from the exit drive's
 *    speed reference when it is valid: a model of the drive's lag, run lead_s ahead of the
 *    actual speed so the pressure is there when the motion is), drives a
 *    direction-dependent Coulomb + viscous friction term with a smooth sign through zero, and
 *    its filtered derivative the acceleration term M_c dv^/dt of eq. (9); both are added to the
 *    pressure reference as force / A_cyl.
 * When the tension measurement is invalid the cascade strategies hold their tension trim and go
 * on regulating pressure with the compensation still on (mode CTL_MODE_PRESSURE_ONLY).
 */
#ifndef CTL_H
#define CTL_H

#include <stdbool.h>

#include "pid.h"

enum ctl_strategy { CTL_STRATEGY_PAPER, CTL_STRATEGY_PID, CTL_STRATEGY_MODEL, CTL_STRATEGY_COUNT };

enum ctl_mode {
    CTL_MODE_OFF,           /* disabled: spool follows the tracking value */
    CTL_MODE_PRESSURE,      /* paper: pressure regulation, no boost */
    CTL_MODE_BOOST,         /* paper: pressure regulation with the boost on */
    CTL_MODE_CASCADE,       /* tension -> pressure -> spool */
    CTL_MODE_PRESSURE_ONLY, /* cascade strategy with the tension measurement lost */
};

const char *ctl_strategy_name(int strategy);
const char *ctl_mode_name(int mode);

/* What the controller knows of the plant (may differ from the plant itself). */
struct ctl_model {
    int n_spans;
    double m_c_kg;
    double a_cyl_m2;
    double g_mps2;
};

/* The controller's friction estimate, referred to the carriage. */
struct ctl_friction_est {
    double coulomb_up_n;
    double viscous_up_nspm;
    double coulomb_down_n;
    double viscous_down_nspm;
    double v_smooth_mps; /* width of the smooth sign: tanh(v / v_smooth) */
};

struct ctl_coef {
    int strategy; /* enum ctl_strategy */
    double dt_s;  /* fixed step */
    struct ctl_model model;
    double t_ref_n;             /* tension set-point (one span) */
    double p_ref_pa;            /* paper: regulated pressure */
    double boost_pa;            /* paper: pressure boost */
    double boost_threshold_mps; /* paper: boost while v_p - v_e >= this */
    struct ctl_friction_est fr;
    bool comp_friction;    /* model: friction term on */
    bool comp_accel;       /* model: acceleration term on */
    bool use_speed_ref;    /* model: predict from the exit drive's reference */
    double accel_filter_s; /* filter of the predicted acceleration */
    double drive_lag_s;    /* model: the exit drive's lag behind its reference (estimate) */
    double lead_s;         /* model: how far the prediction runs ahead of the actual
                              speed, to cover the pressure loop's response */
    double speed_filter_s; /* filter of the measured line speeds */
    double p_ref_min_pa;   /* limits of the pressure reference */
    double p_ref_max_pa;
    struct pid_coef tension;  /* tension loop: output is a pressure trim, Pa */
    struct pid_coef pressure; /* pressure loop: output is the spool command, -1..1 */
};

struct ctl_in {
    double t_meas_n;  /* load-cell tension */
    bool t_ok;        /* tension valid (fresh, plausible) */
    double p_meas_pa; /* cylinder pressure */
    bool p_ok;
    double v_p_mps;     /* measured process speed */
    double v_e_mps;     /* measured exit speed */
    double v_p_ref_mps; /* process drive speed reference */
    double v_e_ref_mps; /* exit drive speed reference */
    bool v_ref_ok;      /* both references available */
    bool enable;        /* false: output follows spool_track, loops track bumplessly */
    double spool_track; /* spool command to follow while disabled */
};

struct ctl_out {
    double spool_cmd;    /* -1..1 */
    double p_ref_pa;     /* pressure reference after limits */
    double p_ff_pa;      /* static feedforward (M g + N t_ref)/A */
    double p_comp_pa;    /* friction + acceleration compensation, or the boost */
    double p_trim_pa;    /* tension loop output */
    double v_hat_mps;    /* predicted carriage velocity */
    double a_hat_mps2;   /* predicted carriage acceleration */
    double f_fric_hat_n; /* friction the controller compensates */
    int mode;            /* enum ctl_mode */
    bool sat_pressure;   /* pressure loop output or rate limited */
    bool sat_tension;    /* tension trim limited */
    bool p_ref_limited;  /* pressure reference clamped */
};

struct ctl_state {
    struct pid_state tension;
    struct pid_state pressure;
    double v_hat_prev;
    double a_hat;
    double v_p_filt; /* filtered measured process speed */
    double v_e_filt; /* filtered measured exit speed */
    double v_e_pred; /* exit speed predicted from the drive's reference */
    double v_p_pred; /* process speed predicted from the drive\'s reference */
    bool primed;
};

/* 0 if usable, else -1 with a message naming the coefficient and its limit. */
int ctl_coef_check(const struct ctl_coef *c, char *err, unsigned errlen);
void ctl_init(struct ctl_state *s);
void ctl_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
              struct ctl_out *out);

/* The compensation force (N) for predicted velocity v and acceleration a: friction estimate
 * with a smooth sign plus M_c a, each term as enabled. Exposed for tests and tools. */
double ctl_comp_force(const struct ctl_coef *c, double v_mps, double a_mps2, double *f_fric_n);

#endif
