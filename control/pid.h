/* pid.h - a fixed-step PID for the cascade. Pure: coefficients and state in, output out.
 *
 * u = ff + kp*e + I + D, e = sp - meas
 *  - derivative on measurement (no kick on a set-point step), through a first-order filter of
 *    time constant d_filter_s: D' = -kd d(meas)/dt, filtered by backward Euler;
 *  - anti-windup by back-calculation: the integrator is driven by ki*e plus
 *    (u_limited - u_unlimited)/t_track_s, so while the output is held by a limit the integrator
 *    settles where the output just sits on the limit; with t_track_s = 0 it falls back to
 *    conditional integration (no integration while limited in the direction of the error);
 *  - output limits [out_min, out_max] and a rate limit (units of output per second, 0 = none);
 *  - bumpless enable: while disabled the output follows a tracking value and the integrator is
 *    set so that enabling continues from it;
 *  - a saturation flag: set when the output or its rate was limited on this step;
 *  - a non-finite measurement, set-point or feedforward (a NaN reading) leaves the state as it
 *    was: the output is the tracking value (disabled) or the last output (enabled).
 */
#ifndef PID_H
#define PID_H

#include <stdbool.h>

struct pid_coef {
    double kp;         /* output per unit error */
    double ki;         /* output per unit error per second */
    double kd;         /* output per unit error rate (units x s) */
    double d_filter_s; /* derivative filter time constant, s (0 = unfiltered) */
    double out_min;
    double out_max;
    double rate_max;  /* max |du/dt| in output units per second; 0 = no rate limit */
    double t_track_s; /* back-calculation tracking time constant, s; 0 = conditional integration */
};

struct pid_state {
    double integ;  /* integrator, output units */
    double d_filt; /* filtered derivative term, output units */
    double prev_meas;
    double prev_out;
    bool primed;    /* prev_meas / prev_out valid */
    bool saturated; /* limited on the last step */
};

void pid_reset(struct pid_state *s);

/* One step of dt_s. ff is a feedforward added to the output before the limits. When enabled is
 * false, the output is track (limited) and the state follows it bumplessly. */
double pid_step(const struct pid_coef *c, struct pid_state *s, double dt_s, double sp, double meas,
                double ff, bool enabled, double track);

/* 0 if the coefficients are usable, else -1 (limits crossed, negative gains or times; equal
 * limits are allowed and fix the output). */
int pid_coef_check(const struct pid_coef *c);

#endif
