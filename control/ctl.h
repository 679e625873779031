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
 *  - CTL_STRATEGY_FULL: the cascade plus everything below, each piece switchable:
 *    * prediction: the carriage velocity v^ = (v_p - v_e)/N of eq. (4) from the line drives'
 *      speed references through a model of the drives' lag, run lead_s ahead of the actual
 *      motion (else from the measured speeds), and its filtered derivative;
 *    * friction compensation: a direction-dependent Coulomb + viscous term with a smooth sign
 *      through zero, starting from the breakaway level at rest (a pre-load: the ram is at
 *      breakaway when the strip balance first asks it to move, and follows the Coulomb level
 *      as it speeds up), plus the acceleration term M_c dv^/dt of eq. (9);
 *    * adaptation: what the tension loop's integral holds during steady motion is moved into
 *      estimates of the load the model lacks and of each direction's friction (steady motion
 *      shows only their sums), through a covariance, within bounds in force, frozen while a loop
 *      or the valve limits, and kept from one roll change to the next;
 *    * the breakaway probe: at rest, the pressure walked up and down until the carriage just
 *      starts, measuring the forces that start it each way before the first motion;
 *    * the pressure loop: its gains scheduled with the oil volume, V(x_c) = V_in + A x_c / 2
 *      (the hydraulic stiffness falls 3x over the stroke), the valve's square-root law (eq.
 *      28) divided out so the loop sees flow, a feedforward of the flow that the pressure
 *      reference's rate and the carriage motion need, and closed on the pressure predicted to
 *      now from a reading of known age (a Smith predictor with an observer);
 *    * identification: the valve's flow gain from the pressure's fast transients, its speed from
 *      its actual spool, each scaling the pressure loop, its feedforward and the predictor.
 * When the tension measurement is invalid the cascade strategies hold their tension trim and go
 * on regulating pressure with the compensation still on (mode CTL_MODE_PRESSURE_ONLY).
 */
#ifndef CTL_H
#define CTL_H

#include <stddef.h>
#include <stdbool.h>

#include "pid.h"

enum ctl_strategy { CTL_STRATEGY_PAPER, CTL_STRATEGY_PID, CTL_STRATEGY_FULL, CTL_STRATEGY_COUNT };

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
    /* hydraulics, for scheduling, linearisation and the flow feedforward */
    double v_in_m3;     /* oil volume of one cylinder and its pipe at x_c = 0 */
    double beta_pa;     /* effective bulk modulus */
    double k_q;         /* valve flow gain per cylinder, m^3/s per unit spool per sqrt(Pa) */
    double p_s_pa;      /* supply */
    double p_r_pa;      /* return */
    double c_m;         /* leakage, m^3/s per Pa */
    double valve_fn_hz; /* the spool's natural frequency and damping, for the pressure predictor */
    double valve_zeta;
    double p_latency_s;    /* the pressure transmitter's own lag beyond its sample times */
    double pq_kp_per_pa;   /* a p/Q valve's pressure loop gain, spool per Pa (0: unknown) */
    double pq_kd_s_per_pa; /* its gain on the actual pressure's rate, spool per Pa/s */
    /* the pipe from the valve's port to each cylinder: port - cylinder = r_lin q + r_quad q |q|
     * for a flow q into one cylinder (a p/Q valve holds the pressure at its port) */
    double pipe_r_lin;  /* Pa s/m^3 */
    double pipe_r_quad; /* Pa s^2/m^6 */
};

/* The controller's friction estimate, referred to the carriage. */
struct ctl_friction_est {
    double coulomb_up_n;
    double viscous_up_nspm;
    double static_up_n; /* breakaway: the pre-load at rest */
    double coulomb_down_n;
    double viscous_down_nspm;
    double static_down_n;
    double v_smooth_mps;    /* width of the smooth sign: tanh(v / v_smooth) */
    double v_breakaway_mps; /* the breakaway excess fades to Coulomb over this speed */
    double preload_margin;  /* the pre-load stops this fraction short of breakaway */
};

/* One cylinder's oil volume (with its pipe) at carriage position x_c_m (below 0: as at 0), m^3. */
double ctl_oil_volume(const struct ctl_model *m, double x_c_m);

/* The valve's square-root law (eq. 28) for one cylinder at pressure p_pa, each way: up, the edge
 * from the supply into the cylinder, else the one from the cylinder to the return.
 * ctl_valve_drop is the drop across that edge, Pa. ctl_valve_gain is the flow per unit spool
 * through it, k sqrt(dp / dp_ref_pa), with the drop held at dp_floor_pa or above (near the supply
 * or the return the law's gain falls to zero and a spool for a given flow grows without bound).
 * k and dp_ref_pa state the flow's unit: m->k_q and 1 for m^3/s; a flow gain g and the drop at
 * which the pressure gains are stated for a fraction of the full-spool flow there (times g).
 * ctl_valve_spool inverts the law, flow demand to spool: q (in that unit; below 0 out of the
 * cylinder) over the gain of the edge q's sign opens, not clamped. With no floor (0) and no drop
 * left the spool is not finite: a caller without a floor checks ctl_valve_drop first. */
double ctl_valve_drop(const struct ctl_model *m, double p_pa, bool up);
double ctl_valve_gain(const struct ctl_model *m, double p_pa, bool up, double k, double dp_floor_pa,
                      double dp_ref_pa);
double ctl_valve_spool(const struct ctl_model *m, double q, double p_pa, double k,
                       double dp_floor_pa, double dp_ref_pa);

struct ctl_coef {
    int strategy; /* enum ctl_strategy */
    double dt_s;  /* fixed step */
    struct ctl_model model;
    double t_ref_n;             /* tension set-point (one span) */
    double p_ref_pa;            /* paper: regulated pressure */
    double boost_pa;            /* paper: pressure boost */
    double boost_threshold_mps; /* paper: boost while v_p - v_e >= this */
    struct ctl_friction_est fr;
    bool comp_friction;      /* full: friction term */
    bool comp_breakaway;     /* full: pre-load to the breakaway level at rest */
    bool comp_accel;         /* full: acceleration term M_c dv/dt */
    bool use_speed_ref;      /* full: predict from the drives' speed references */
    bool adapt;              /* full: adapt the Coulomb estimates */
    bool sched;              /* full: schedule the pressure gains with the oil volume */
    bool lin;                /* full: divide out the valve's square-root law */
    bool flow_ff;            /* full: feed forward the flow the reference and motion need */
    bool ref_model;          /* full: the pressure loop tracks a critically damped second-order
                                model of the reference, and the flow feedforward uses the model's
                                rate: a reference the loop can follow, no overshoot, and nothing
                                near the carriage-on-strip mode */
    double ref_model_hz;     /* its natural frequency */
    bool pq;                 /* the valve closes the pressure loop itself (CiA 408 p/Q): the output
                                is a pressure set-point (p_set_pa) and a flow limit (spool_cmd);
                                the loop's own pressure stage, its identifications and predictor
                                do not run */
    bool park;               /* full: at rest, move the pressure to the middle of the static band */
    double park_settle_s;    /* after this long at rest */
    double park_time_s;      /* over this long */
    double ref_model_rate;   /* the model's rate held to this share of the rate the valve can
                                give the pressure (its flow at full spool less the carriage's
                                and the leakage's, over the oil's compliance); 0: unlimited */
    bool predict;            /* full: the pressure loop closes on a prediction of the pressure now:
                                the reading (p_age_s + model.p_latency_s old) plus the change a model of
                                the spool, the valve's flow law, the carriage motion and the
                                leakage puts between the reading's instant and now; an observer
                                driven by the reading corrects the model's flow */
    double predict_hz;       /* the observer's bandwidth (keep below 1 / (2 pi age)) */
    bool valve_id;           /* full: identify the valve's speed from its actual spool, and scale
                                the pressure loop down for a valve slower than its model */
    bool flow_gain_id;       /* full: identify the valve's flow gain from the pressure's fast
                                transients and use it in the loop, the feedforward, the predictor */
    double valve_lag_s;      /* the flow feedforward leads the model's rate by this (the valve) */
    double accel_filter_s;   /* filter of the predicted acceleration */
    double drive_lag_s;      /* the drives' lag behind their references (estimate) */
    double lead_s;           /* how far the prediction runs ahead of the actual motion */
    double speed_filter_s;   /* filter of the measured line speeds */
    double adapt_rate;       /* 1/s: share of the tension trim moved into the estimate a second */
    double adapt_v_min_mps;  /* adapt only above this predicted speed */
    double adapt_a_max_mps2; /* ... and below this predicted acceleration */
    double adapt_load_max_n; /* the load estimate stays within +- this */
    double adapt_friction_max_n; /* each friction estimate within 0 .. this */
    double adapt_load_sd_n;      /* how far the model's load may be off (the prior) */
    double adapt_friction_sd;    /* how far each friction estimate, a fraction of it */
    double adapt_memory_s;       /* what was learned fades back to the prior over this (of time
                                    spent adapting) */
    double adapt_hold_s;         /* no adaptation this long after a loop or the valve limited */
    bool probe;                  /* full: probe the breakaway forces at rest (see ctl.c) */
    double probe_rate_pas;       /* the probe walks the pressure at this rate */
    double probe_band_n;         /* a filtered tension change this large: the carriage moved */
    double probe_settle_s;       /* at rest this long before a probe starts */
    double probe_bump_max_n;     /* no probe of a direction whose jump would exceed this */
    bool hold_at_rest;           /* cascade: the tension integrator holds while the carriage is and
                                stays at rest (stiction: the strip does not see the pressure) */
    double rest_v_mps;           /* "at rest": predicted and reference speeds below this */
    double x_ref_m;              /* position at which the pressure gains are stated */
    double dp_ref_pa;            /* valve drop at which the pressure gains are stated */
    double p_ref_min_pa;         /* limits of the pressure reference */
    double p_ref_max_pa;
    struct pid_coef tension;  /* tension loop: output is a pressure trim, Pa */
    struct pid_coef pressure; /* pressure loop: output is the spool command, -1..1 */
};

struct ctl_in {
    double t_meas_n;  /* load-cell tension */
    bool t_ok;        /* tension valid (fresh, plausible) */
    double t_age_s;   /* how old the reading is: now less its sample time, s (0: fresh) */
    double p_meas_pa; /* cylinder pressure */
    bool p_ok;
    double p_age_s; /* how old the reading is: now less its sample time, s (0: fresh) */
    double x_c_m;   /* carriage position */
    bool x_ok;
    double v_p_mps;      /* measured process speed */
    double v_e_mps;      /* measured exit speed */
    double v_p_ref_mps;  /* process drive speed reference */
    double v_e_ref_mps;  /* exit drive speed reference */
    bool v_ref_ok;       /* both references available */
    bool enable;         /* false: output follows spool_track, loops track bumplessly */
    bool motion_ok;      /* the line speeds the motion estimate needs are there, enabled or not:
                            while disabled (a supervisor's hold) the estimate, the compensation
                            and the trim's tracking follow the motion, so the loops take over
                            mid-motion without a bump; false: disabled means no estimate */
    bool p_ref_override; /* the supervisor's safe state: regulate p_ref_override_pa instead */
    double p_ref_override_pa;
    double spool_track; /* spool command to follow while disabled; NAN: the valve's spool is
                           unknown (not under control): start from the model's feedforward */
};

struct ctl_out {
    double spool_cmd;    /* -1..1; with pq, the flow limit 0..1 */
    double p_set_pa;     /* the pressure the loop asks for now: the reference model's, or the
                            reference (the valve's set-point with pq) */
    double p_ref_pa;     /* pressure reference after limits */
    double p_ff_pa;      /* static feedforward (M g + N t_ref + the load estimate)/A */
    double p_comp_pa;    /* friction + acceleration compensation, or the boost */
    double p_probe_pa;   /* the breakaway probe's offset */
    double p_trim_pa;    /* tension loop output */
    double v_hat_mps;    /* predicted carriage velocity */
    double a_hat_mps2;   /* predicted carriage acceleration */
    double f_fric_hat_n; /* friction the controller compensates */
    double fc_up_est_n;  /* adapted Coulomb estimates */
    double fc_down_est_n;
    double load_est_n;  /* adapted load the model lacks (weight, span tensions) */
    double q_ff;        /* flow feedforward, fraction of full flow at dp_ref */
    double p_fb_pa;     /* the pressure the pressure loop closes on (the prediction, or the
                           reading) */
    double q_dist_m3ps; /* the observer's flow correction, one cylinder */
    double flow_gain;   /* the valve's flow gain in use, against the model's */
    double valve_speed; /* the valve's speed in use, against the model's (<= 1) */
    double dp_base_pas; /* rate of the reference's smooth part (p_ff + p_comp), filtered, Pa/s */
    int mode;           /* enum ctl_mode */
    bool sat_pressure;  /* pressure loop output or rate limited */
    bool sat_tension;   /* tension trim limited */
    bool p_ref_limited; /* pressure reference clamped */
};

/* The pressure predictor's history, in steps: a reading older is taken as it is. */
#define CTL_P_HIST 512

struct ctl_pred {
    double r[CTL_P_HIST]; /* the model's pressure integral, one a step (only differences count) */
    int head;             /* r[head] is now */
    double corr;          /* r + corr is the model's absolute pressure */
    double q_dist;        /* the observer's flow correction, m^3/s */
    double x_s, v_s;      /* the spool model: position, rate */
    bool on;
};

/* The valve's speed, identified from its actual spool (see ctl.c). */
#define VID_DELAYS 4 /* the valve's spool read answers a command 1 .. this many steps old */
struct ctl_valve_id {
    double sxy[VID_DELAYS], sxx[VID_DELAYS]; /* the valve's fit, for each delay: sums of
                                                d(spool) (command - spool), (command - spool)^2 */
    double syy;                              /* and of d(spool)^2 */
    double sxy_m, sxx_m;                     /* the same for the predictor's model of the valve */
    double u_hist[VID_DELAYS];               /* the last commands, the newest first */
    double y_last, ym_last;
    double rho; /* its speed against the model's, <= 1 */
    bool primed;
};

struct ctl_state {
    struct pid_state tension;
    struct pid_state pressure;
    double v_hat_prev;
    double a_hat;
    double v_p_filt; /* filtered measured process speed */
    double v_e_filt; /* filtered measured exit speed */
    double v_e_pred; /* exit speed predicted from the drive's reference */
    double v_p_pred; /* process speed predicted from the drive's reference */
    double v_ref;    /* (v_p_ref - v_e_ref)/N, undelayed */
    int last_dir;    /* direction of the last predicted motion: +1 up, -1 down, 0 none yet */
    double fc_up_n;  /* adapted Coulomb estimates (start from the coefficients) */
    double fc_down_n;
    double load_n;          /* adapted load the model lacks */
    double adapt_p[3][3];   /* the adaptation's covariance of (load, up friction, down friction) */
    double adapt_hold_s;    /* adaptation frozen while > 0 */
    bool p_ref_was_limited; /* the pressure reference was clamped on the last step */
    double fg_gain;         /* identified: the valve's flow gain against the model's */
    struct ctl_valve_id vid;
    bool fg_on;                /* within a transient's window */
    double fg_t, fg_p0, fg_r0; /* its time, the reading and the model's integral at its start */
    double park;               /* 0..1: how far the rest pressure has moved to the band's centre */
    double rest_s;             /* time at rest */
    int probe;                 /* the breakaway probe's phase */
    double probe_off_n;        /* its force on the reference */
    double probe_cap_n;        /* it gives up at this offset */
    double probe_fast_to_n;    /* it ramps slowly from this offset */
    double probe_slow_to_n;    /* ... to this one, fast elsewhere */
    double probe_t_edge_n;     /* the filtered tension when this direction's walk started */
    bool probe_moved;          /* the carriage moved on this walk */
    bool probe_record;         /* this walk measures its direction (else only lets the strip go) */
    double probe_rest_s;       /* time at rest, enabled */
    bool probe_tried[2];       /* up, down: probed since the start */
    double t_filt_n;           /* filtered tension */
    bool t_filt_primed;
    double t_last_n;     /* the last tension reading */
    bool t_slow_primed;  /* the noise estimate started */
    double t_noise_var;  /* the readings' noise at rest, N^2 */
    double t_interval_s; /* the usual interval between two readings */
    double p_base_prev;  /* last feedforward + compensation, for its rate */
    double dp_base;      /* its filtered rate, Pa/s */
    double p_m, dp_m;    /* reference model: pressure and rate */
    double ddp_m;        /* its acceleration */
    double e_t_last;     /* the tension loop's last error, N */
    double e_p_last;     /* the pressure loop's last error, Pa */
    double k_sched_last; /* the pressure gains' last schedule factor */
    struct ctl_pred pred;
    bool primed;
};

/* 0 if usable, else -1 with a message naming the coefficient and its limit. */
int ctl_coef_check(const struct ctl_coef *c, char *err, size_t errlen);
void ctl_init(struct ctl_state *s);
/* Live tuning, between two steps: from coefficients old to new without a step in the outputs.
 * The proportional change is taken up by the integrators at the last errors, the derivative
 * terms rescaled; a set-point change is not a gain change and still acts. */
void ctl_retune(const struct ctl_coef *old_c, const struct ctl_coef *new_c, struct ctl_state *s);
void ctl_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
              struct ctl_out *out);

/* The compensation force (N) for predicted velocity v, the undelayed reference velocity v_ref
 * (v_p_ref - v_e_ref)/N, the direction of the last motion (+1, -1, 0 none), and acceleration a,
 * with Coulomb estimates fc_up, fc_down: friction (smooth sign, breakaway pre-load, the last
 * motion's friction held at rest) plus M_c a, each term as enabled. *f_fric_n receives the
 * friction part. Exposed for tests and tools. */
double ctl_comp_force(const struct ctl_coef *c, double fc_up_n, double fc_down_n, double v_mps,
                      double v_ref_mps, int last_dir, double a_mps2, double *f_fric_n);

/* The pressure predictor by itself, for a caller that drives the valve directly (the relay
 * tune closes its relay on what the full strategy's pressure loop sees): start it from a reading
 * and the valve's spool; then each step take the pressure now from a reading age_s old, and
 * advance it with the spool commanded, the carriage velocity and position. */
void ctl_pred_start(struct ctl_pred *p, double p_meas_pa, double spool);
double ctl_pred_now(const struct ctl_coef *c, struct ctl_pred *p, double p_meas_pa, double age_s,
                    double x_c_m);
void ctl_pred_step(const struct ctl_coef *c, struct ctl_pred *p, double spool, double p_now_pa,
                   double v_c_mps, double x_c_m);

/* The pressure loop's gain scale at carriage position x (1 at x_ref_m; V(x) / V(x_ref)). */
double ctl_gain_schedule(const struct ctl_coef *c, double x_c_m);

#endif
