/* tune.h - relay auto-tuning (Astrom-Hagglund) of the pressure loop and then the tension loop,
 * against whatever HAL backend is bound (the simulated plant, or a real valve).
 *
 * Pressure loop, carriage at rest: the spool switches between u0 +- d as the pressure crosses
 * its starting value (with a hysteresis above the transducer's noise). The limit cycle gives the
 * ultimate gain Ku = 4 d / (pi sqrt(a^2 - eps^2)) and period Tu. The pressure plant is close to
 * an integrator behind the valve's lag, K e^{-tau s} / s, whose relay cycle has Tu = 4 tau and
 * Ku = pi / (2 K tau): the model follows from the measurement. The suggested PI puts the
 * crossover where the phase margin is the one asked for, the integral a decade below; the
 * overshoot it promises is the step response of that model in closed loop.
 * Tension loop, carriage moving steadily (at rest the strip does not see the pressure): the
 * pressure set-point switches +- d around its value, with the pressure loop closed as the
 * cascade closes it (the controller itself, its pressure reference overridden, on the gains
 * just found), and the load cell's cycle gives Ku and Tu; the gains follow Tyreus-Luyben (a
 * conservative PI for a slow outer loop). The relay runs on while the carriage rises to
 * x_top_m and the smallest Ku on the way counts: the carriage-on-strip mode falls in frequency
 * as the spans lengthen, so the loop is least stable high up the stroke. */
#ifndef TUNE_H
#define TUNE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "hal.h"
#include "params.h"

struct tune_opts {
    double relay_spool; /* pressure relay amplitude, fraction of full spool */
    double hyst_pa;     /* pressure relay hysteresis */
    double max_dev_pa;  /* abort if the pressure leaves p0 +- this */
    double relay_pa;    /* tension relay amplitude on the pressure set-point */
    double hyst_t_n;    /* tension relay hysteresis */
    double phase_margin_deg;
    double t_max_s; /* longest relay experiment */
    double x_top_m; /* tension relay: runs until the carriage has risen to this (0: the first
                       MEASURE_CYCLES cycles only) */
};

void tune_opts_default(struct tune_opts *o);

struct tune_result {
    bool refused; /* after tune_sim's -1: the sim could not be set up from its configuration */
    /* pressure loop, at the operating point where it was measured */
    double p0_pa, x_c_m, u0;
    double ku, tu_s, amp_pa; /* ultimate gain (spool per Pa), period, cycle amplitude */
    double k_model, tau_s;   /* integrator gain (Pa/s per unit spool) and delay */
    double kp, ki;           /* suggested PI, spool per Pa (and per Pa s), at this point */
    double kp_ref, ki_ref;   /* the same stated at pid.x_ref and the valve's reference drop, as
                                the full strategy's pid.* want them */
    double overshoot_pct;    /* promised step overshoot */
    int cycles;
    /* tension loop */
    bool tension_done;
    double ku_t, tu_t_s, amp_t_n; /* Pa of pressure per N of tension */
    double kp_t, ki_t;
    int strategy_t; /* the cascade whose pressure loop the tension relay ran through */
    double x_t_start_m, x_t_end_m; /* the stroke the tension relay ran over */
    double x_t_m;                  /* where its smallest ultimate gain was measured */
};

/* The cascade strategy the tension gains are tuned for: pid if configured, else full (the
 * paper strategy has no tension loop). */
int tune_cascade_strategy(const struct accum_config *cfg);

/* Closed-loop step overshoot (%) of K e^{-tau s}/s under PI (kp, ki). */
double tune_model_overshoot(double k, double tau_s, double kp, double ki);

/* The relay experiment on the pressure loop. Refuses (returns -1 with a message) at an end
 * stop or with the pressure outside [p_ref_min, p_ref_max]; aborts when the pressure leaves the
 * allowed band. period_s is the loop period. */
int tune_pressure(struct hal *h, double period_s, const struct accum_config *cfg,
                  const struct tune_opts *o, struct tune_result *r, char *err, size_t errlen);

/* The relay experiment on the tension loop; needs tune_pressure's result and a moving carriage.
 * Returns -1 with a message if the carriage is not moving steadily. */
int tune_tension(struct hal *h, double period_s, const struct accum_config *cfg,
                 const struct tune_opts *o, struct tune_result *r, char *err, size_t errlen);

/* accumctl tune on the simulated plant of cfg: the pressure relay with the carriage at rest at
 * sim.x_start, then (tension) the pressure held while the exit slows by sim.step_slowdown and the
 * tension relay while the carriage rises to the top of the roll change's rise. Returns 0, or -1
 * with err saying why: a relay failed or refused (r->ku > 0 if the pressure loop's result is
 * there), or (r->refused) the sim could not be set up from cfg. */
int tune_sim(const struct accum_config *cfg, bool tension, struct tune_result *r, char *err,
             size_t errlen);

void tune_print(const struct tune_result *r, FILE *out);
int tune_write_config(const struct tune_result *r, const char *path, char *err, size_t errlen);

#endif
