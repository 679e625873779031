/* pq_valve.c - see pq_valve.h. */
#include "pq_valve.h"

#include <math.h>
#include <stdio.h>

#define PQV_INCREMENTS 16384.0

int pqv_params_check(const struct pqv_params *p, char *err, size_t errlen)
{
    if (!(p->rate_hz >= 100.0 && p->rate_hz <= 100000.0)) {
        snprintf(err, errlen, "p/Q valve: loop rate %g Hz must be 100 .. 100000 Hz", p->rate_hz);
        return -1;
    }
    if (!(p->kp_per_pa >= 0.0) || !(p->ki_per_pa_s >= 0.0) || !(p->kd_s_per_pa >= 0.0) ||
        !isfinite(p->kp_per_pa) || !isfinite(p->ki_per_pa_s) || !isfinite(p->kd_s_per_pa)) {
        snprintf(err, errlen, "p/Q valve: gains kp %g, ki %g, kd %g (per Pa) must be finite, >= 0",
                 p->kp_per_pa, p->ki_per_pa_s, p->kd_s_per_pa);
        return -1;
    }
    if (!(p->kp_lag_s >= 0.0 && p->kp_lag_s < 1.0) || !(p->kd_lag_s >= 0.0 && p->kd_lag_s < 1.0)) {
        snprintf(err, errlen, "p/Q valve: lags %g s (P) and %g s (D) must be 0 .. 1 s", p->kp_lag_s,
                 p->kd_lag_s);
        return -1;
    }
    if (!(p->range_pa > 0.0 && isfinite(p->range_pa))) {
        snprintf(err, errlen, "p/Q valve: transducer range %g Pa must be > 0", p->range_pa);
        return -1;
    }
    if (!(p->noise_pa >= 0.0 && p->noise_pa < p->range_pa)) {
        snprintf(err, errlen, "p/Q valve: transducer noise %g Pa must be >= 0 and below its range",
                 p->noise_pa);
        return -1;
    }
    if (!(p->filter_hz >= 0.0 && p->filter_hz <= 0.5 * p->rate_hz)) {
        snprintf(err, errlen,
                 "p/Q valve: transducer filter %g Hz must be 0 (none) .. half the loop rate "
                 "(%g Hz)",
                 p->filter_hz, 0.5 * p->rate_hz);
        return -1;
    }
    return 0;
}

void pqv_start(struct pqv_state *s, double p_pa, double spool_now)
{
    s->p_f = p_pa;
    s->p_last = p_pa;
    s->p_part = 0.0;
    s->d_part = 0.0;
    s->integ = isfinite(spool_now) ? spool_now : 0.0;
    s->u = s->integ;
    s->primed = true;
}

double pqv_transducer(const struct pqv_params *p, double p_true_pa)
{
    double lsb = p->range_pa / PQV_INCREMENTS;
    double v = p_true_pa < 0.0 ? 0.0 : (p_true_pa > p->range_pa ? p->range_pa : p_true_pa);
    return lsb * nearbyint(v / lsb);
}

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

double pqv_step(const struct pqv_params *p, struct pqv_state *s, double p_set_pa, double q_limit,
                double p_true_pa, double dt_s)
{
    double q = clampd(isfinite(q_limit) ? q_limit : 0.0, 0.0, 1.0);
    double meas = pqv_transducer(p, p_true_pa);
    if (!s->primed)
        pqv_start(s, meas, 0.0);
    if (p->filter_hz > 0.0) {
        double tau = 1.0 / (2.0 * M_PI * p->filter_hz);
        s->p_f += dt_s / (tau + dt_s) * (meas - s->p_f);
    } else {
        s->p_f = meas;
    }
    if (!isfinite(p_set_pa)) {
        /* No set-point: the spool is closed and the loop waits, its integrator kept. */
        s->p_last = s->p_f;
        s->u = 0.0;
        return 0.0;
    }
    /* The set-point is held in the transducer's increments, as the valve takes it (0x6380). */
    double e = pqv_transducer(p, p_set_pa) - s->p_f;
    double pk = p->kp_per_pa * e;
    s->p_part = p->kp_lag_s > 0.0 ? s->p_part + dt_s / (p->kp_lag_s + dt_s) * (pk - s->p_part) : pk;
    double rate = (s->p_f - s->p_last) / dt_s;
    s->p_last = s->p_f;
    double dk = -p->kd_s_per_pa * rate;
    s->d_part = p->kd_lag_s > 0.0 ? s->d_part + dt_s / (p->kd_lag_s + dt_s) * (dk - s->d_part) : dk;
    /* The integrator stops where the output is at the flow limit and the error would drive it
     * further, and is held within the limit itself. */
    double u0 = s->p_part + s->integ + s->d_part;
    bool wind = (u0 >= q && e > 0.0) || (u0 <= -q && e < 0.0);
    if (!wind)
        s->integ += p->ki_per_pa_s * e * dt_s;
    s->integ = clampd(s->integ, -q, q);
    s->u = clampd(s->p_part + s->integ + s->d_part, -q, q);
    return s->u;
}
