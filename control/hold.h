/* hold.h - the pressure hold's control law: what the supervisor's hold safe state commands when
 * it has no good pressure reading to close the pressure loop on. A pure step function, as
 * ctl_step() is: no I/O, no clock, no allocation, no globals. hold_step() reads its coefficients
 * and inputs, updates its state and writes its outputs; the caller owns all three, starts the
 * hold with hold_reset() and calls hold_step() once per period coef->dt_s while it lasts.
 *
 * Open loop on the spool: the flow into each cylinder that holds the pressure, at the last good
 * reading, turned into a spool through the valve's square-root law inverted (ctl_valve_spool):
 *  - the leakage at that pressure;
 *  - the oil the carriage's motion moves. The line asks the carriage to move at (v_p - v_e)/N
 *    (eq. 4), taken from the drives' references (free of the encoders' noise; without fresh
 *    references none, since a stale measured speed would be fed open loop for good), and each
 *    cylinder at half that (the 2:1 reeving). With only the leakage fed, a rising carriage would
 *    stop and slacken the strip, and a descending one could not push its oil out, so the pressure
 *    and the tension would climb to the supply's;
 *  - the compression at a pressure rate, as the pressure loop would follow it: the rate of the
 *    control law's reference's smooth part (the friction and acceleration compensation, which
 *    the control law still computes from the drives' references), plus, while the load cell is
 *    good and the carriage moves, the rate a tension loop of the hold's own asks for.
 * The leakage and the motion alone are right only while the motion and the friction stay as they
 * were: across a reversal (the friction flips from up to down) or over a long hold the pressure
 * they hold is no longer the one the strip needs. The tension loop: moving, the strip holds the
 * carriage to the line's motion and the tension follows the pressure, dT/dp = A/N, so a PI from
 * the tension error to the pressure rate, r = (2 w e + w^2 integral(e)) N/A, closes a critically
 * damped loop of natural frequency w = 2 pi trim_hz. Its integral takes up the hold's own flow
 * error (the valve's law at a pressure it cannot measure), and stops while the spool is at its
 * stop. At rest the strip does not see the pressure (stiction): nothing is trimmed there.
 *
 * Unlike the cascade's pressure loop, the valve's law is inverted here with no floor on the
 * valve's drop: with none left across the edge the flow needs, or no pressure known, the spool is
 * the fail-safe one. The spool is clamped to -1..1. */
#ifndef HOLD_H
#define HOLD_H

#include <stdbool.h>

#include "ctl.h"

struct hold_coef {
    double dt_s;            /* fixed step */
    struct ctl_model model; /* what the controller knows of the plant */
    double trim_hz;         /* the tension loop's natural frequency, Hz; 0 = off */
    double t_ref_n;         /* tension set-point (one span) */
    double rest_v_mps;      /* the carriage "at rest" below this speed: no trim */
    double failsafe_spool;  /* the spool where the law has none, -1..1 */
};

struct hold_state {
    double int_ns;   /* the tension loop's integral of the error, N s */
    double rate_pas; /* the pressure rate the spool feeds as flow this step, Pa/s */
    double u_last;   /* the spool of the last step */
};

struct hold_in {
    double p_pa;        /* the pressure held: the last good reading (NAN: none) */
    double t_meas_n;    /* load-cell tension */
    bool t_ok;          /* tension good (the supervisor's judgement of this step's reading) */
    double x_c_m;       /* carriage position */
    bool x_ok;          /* ... valid (else the oil volume at x_c = 0) */
    double v_p_ref_mps; /* process drive speed reference */
    double v_e_ref_mps; /* exit drive speed reference */
    bool v_ref_ok;      /* both references available */
    double dp_base_pas; /* the control law's rate of its reference's smooth part
                           (ctl_out.dp_base_pas); NAN: none */
};

struct hold_out {
    double spool_cmd; /* -1..1 */
    double rate_pas;  /* the pressure rate fed as flow, Pa/s */
    double v_c_mps;   /* the carriage speed the line asks for */
};

void hold_reset(struct hold_state *s);
void hold_step(const struct hold_coef *c, struct hold_state *s, const struct hold_in *in,
               struct hold_out *out);
/* The spool at the state's pressure rate, without a step (the state unchanged). */
double hold_spool(const struct hold_coef *c, const struct hold_state *s, const struct hold_in *in);

#endif
