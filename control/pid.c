/* pid.c - see pid.h. */
#include "pid.h"

#include <math.h>

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void pid_reset(struct pid_state *s)
{
    s->integ = 0.0;
    s->d_filt = 0.0;
    s->prev_meas = 0.0;
    s->prev_out = 0.0;
    s->primed = false;
    s->saturated = false;
}

int pid_coef_check(const struct pid_coef *c)
{
    if (!(c->kp >= 0.0 && c->ki >= 0.0 && c->kd >= 0.0 && c->d_filter_s >= 0.0 &&
          c->rate_max >= 0.0 && c->t_track_s >= 0.0))
        return -1;
    if (!(c->out_min <= c->out_max)) /* equal limits: a fixed output */
        return -1;
    return 0;
}

double pid_step(const struct pid_coef *c, struct pid_state *s, double dt_s, double sp, double meas,
                double ff, bool enabled, double track)
{
    if (!isfinite(meas) || !isfinite(sp) || !isfinite(ff)) {
        /* No usable input (a NaN reading): nothing to integrate or differentiate, and nothing
         * non-finite may enter the state, where it would stay for good (the filtered derivative
         * feeds on itself). The state holds; the output is the tracking value if disabled (the
         * last output if that is not finite either), the last output if enabled. */
        double u =
            !enabled && isfinite(track) ? clampd(track, c->out_min, c->out_max) : s->prev_out;
        if (s->primed)
            s->prev_out = u;
        s->saturated = false;
        return u;
    }
    if (!isfinite(track)) /* nothing non-finite enters the state through the tracking value */
        track = s->primed ? s->prev_out : 0.0;
    if (!s->primed) {
        s->prev_meas = meas;
        s->prev_out = clampd(track, c->out_min, c->out_max);
        s->d_filt = 0.0;
        /* Start bumplessly from the tracking value, enabled or not. */
        s->integ = s->prev_out - ff - c->kp * (sp - meas);
        s->primed = true;
    }
    double e = sp - meas;

    /* Derivative on measurement, first-order filtered (backward Euler of D = -kd s/(1+Tf s) y). */
    double dmeas = meas - s->prev_meas;
    s->prev_meas = meas;
    s->d_filt = (c->d_filter_s * s->d_filt - c->kd * dmeas) / (c->d_filter_s + dt_s);

    if (!enabled) {
        double u = clampd(track, c->out_min, c->out_max);
        /* Bumpless: the integrator holds what the output would need if enabled now. */
        s->integ = u - ff - c->kp * e - s->d_filt;
        s->prev_out = u;
        s->saturated = false;
        return u;
    }

    double u_raw = ff + c->kp * e + s->integ + s->d_filt;
    double u = clampd(u_raw, c->out_min, c->out_max);
    if (c->rate_max > 0.0) {
        double du = c->rate_max * dt_s;
        u = clampd(u, s->prev_out - du, s->prev_out + du);
    }
    s->saturated = u != u_raw;

    if (c->t_track_s > 0.0) {
        s->integ += dt_s * (c->ki * e + (u - u_raw) / c->t_track_s);
    } else {
        /* Conditional integration: freeze while limited and the error pushes further out. */
        bool push_out = (u_raw > u && e > 0.0) || (u_raw < u && e < 0.0);
        if (!push_out)
            s->integ += dt_s * c->ki * e;
    }
    s->prev_out = u;
    return u;
}
