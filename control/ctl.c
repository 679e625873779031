/* ctl.c - see ctl.h. */
#include "ctl.h"

#include <math.h>
#include <stdio.h>

static const char *const strategy_names[CTL_STRATEGY_COUNT] = {"paper", "pid", "model"};

const char *ctl_strategy_name(int strategy)
{
    if (strategy < 0 || strategy >= CTL_STRATEGY_COUNT)
        return "?";
    return strategy_names[strategy];
}

const char *ctl_mode_name(int mode)
{
    switch (mode) {
    case CTL_MODE_OFF:
        return "off";
    case CTL_MODE_PRESSURE:
        return "pressure";
    case CTL_MODE_BOOST:
        return "boost";
    case CTL_MODE_CASCADE:
        return "cascade";
    case CTL_MODE_PRESSURE_ONLY:
        return "pressure-only";
    }
    return "?";
}

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void ctl_init(struct ctl_state *s)
{
    pid_reset(&s->tension);
    pid_reset(&s->pressure);
    s->v_hat_prev = 0.0;
    s->a_hat = 0.0;
    s->v_p_filt = 0.0;
    s->v_e_filt = 0.0;
    s->v_e_pred = 0.0;
    s->v_p_pred = 0.0;
    s->primed = false;
}

int ctl_coef_check(const struct ctl_coef *c, char *err, unsigned errlen)
{
    if (c->strategy < 0 || c->strategy >= CTL_STRATEGY_COUNT) {
        snprintf(err, errlen, "control: strategy %d unknown (0..%d)", c->strategy,
                 CTL_STRATEGY_COUNT - 1);
        return -1;
    }
    if (!(c->dt_s > 0.0)) {
        snprintf(err, errlen, "control: step %g s must be > 0", c->dt_s);
        return -1;
    }
    if (c->model.n_spans < 1 || !(c->model.m_c_kg > 0.0) || !(c->model.a_cyl_m2 > 0.0)) {
        snprintf(err, errlen, "control: model needs n_spans >= 1, mass > 0 and area > 0");
        return -1;
    }
    if (!(c->p_ref_min_pa < c->p_ref_max_pa)) {
        snprintf(err, errlen, "control: pressure reference limits %g..%g Pa are crossed",
                 c->p_ref_min_pa, c->p_ref_max_pa);
        return -1;
    }
    if (pid_coef_check(&c->tension) != 0) {
        snprintf(err, errlen,
                 "control: tension loop gains must be >= 0 and its trim limits "
                 "%g..%g increasing",
                 c->tension.out_min, c->tension.out_max);
        return -1;
    }
    if (pid_coef_check(&c->pressure) != 0) {
        snprintf(err, errlen,
                 "control: pressure loop gains must be >= 0 and its output limits "
                 "%g..%g increasing",
                 c->pressure.out_min, c->pressure.out_max);
        return -1;
    }
    if (!(c->fr.v_smooth_mps > 0.0) || !(c->accel_filter_s >= 0.0) || !(c->drive_lag_s >= 0.0) ||
        !(c->lead_s >= 0.0) || !(c->speed_filter_s >= 0.0)) {
        snprintf(err, errlen,
                 "control: smooth-sign width %g m/s must be > 0; filters and "
                 "lags (%g, %g, %g, %g s) >= 0",
                 c->fr.v_smooth_mps, c->accel_filter_s, c->drive_lag_s, c->lead_s,
                 c->speed_filter_s);
        return -1;
    }
    return 0;
}

double ctl_comp_force(const struct ctl_coef *c, double v_mps, double a_mps2, double *f_fric_n)
{
    double f = 0.0;
    if (c->comp_friction) {
        /* Direction-dependent Coulomb + viscous friction, with tanh as a smooth sign so the
         * reference has no step when the predicted velocity passes through zero. */
        double sg = tanh(v_mps / c->fr.v_smooth_mps);
        if (sg >= 0.0)
            f = sg * c->fr.coulomb_up_n + c->fr.viscous_up_nspm * v_mps;
        else
            f = sg * c->fr.coulomb_down_n + c->fr.viscous_down_nspm * v_mps;
    }
    if (f_fric_n)
        *f_fric_n = f;
    if (c->comp_accel)
        f += c->model.m_c_kg * a_mps2;
    return f;
}

void ctl_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
              struct ctl_out *out)
{
    const struct ctl_model *m = &c->model;
    const double n = (double)m->n_spans;
    const double dt = c->dt_s;

    /* Carriage motion predicted from the line speeds, eq. (4). The measured speeds are
     * filtered (encoder noise through the smooth friction sign would shake the pressure). The
     * exit drive's reference leads its actual speed by the drive's lag: a first-order model of
     * that lag, shortened by lead_s, predicts the actual speed lead_s ahead. */
    if (!s->primed) {
        s->v_p_filt = in->v_p_mps;
        s->v_e_filt = in->v_e_mps;
        s->v_e_pred = in->v_ref_ok ? in->v_e_ref_mps : in->v_e_mps;
        s->v_p_pred = in->v_ref_ok ? in->v_p_ref_mps : in->v_p_mps;
    }
    double kf = dt / (c->speed_filter_s + dt);
    s->v_p_filt += kf * (in->v_p_mps - s->v_p_filt);
    s->v_e_filt += kf * (in->v_e_mps - s->v_e_filt);
    double v_e, v_p;
    if (c->use_speed_ref && in->v_ref_ok) {
        /* Both from the references: no offset between two encoders biases the difference,
         * which is all eq. (4) uses. */
        double tau = c->drive_lag_s - c->lead_s;
        if (tau < 0.0)
            tau = 0.0;
        double kr = dt / (tau + dt);
        s->v_e_pred += kr * (in->v_e_ref_mps - s->v_e_pred);
        s->v_p_pred += kr * (in->v_p_ref_mps - s->v_p_pred);
        v_e = s->v_e_pred;
        v_p = s->v_p_pred;
    } else {
        s->v_e_pred = s->v_e_filt;
        s->v_p_pred = s->v_p_filt;
        v_e = s->v_e_filt;
        v_p = s->v_p_filt;
    }
    double v_hat = (v_p - v_e) / n;
    if (!s->primed) {
        s->v_hat_prev = v_hat;
        s->a_hat = 0.0;
        s->primed = true;
    }
    /* Filtered derivative (backward Euler of s / (1 + Tf s)). */
    s->a_hat = (c->accel_filter_s * s->a_hat + (v_hat - s->v_hat_prev)) / (c->accel_filter_s + dt);
    s->v_hat_prev = v_hat;

    out->v_hat_mps = v_hat;
    out->a_hat_mps2 = s->a_hat;
    out->p_ff_pa = (m->m_c_kg * m->g_mps2 + n * c->t_ref_n) / m->a_cyl_m2;
    out->p_comp_pa = 0.0;
    out->p_trim_pa = 0.0;
    out->f_fric_hat_n = 0.0;
    out->sat_tension = false;

    double p_ref;
    if (c->strategy == CTL_STRATEGY_PAPER) {
        bool boost = (in->v_p_mps - in->v_e_mps) >= c->boost_threshold_mps;
        out->p_comp_pa = boost ? c->boost_pa : 0.0;
        p_ref = c->p_ref_pa + out->p_comp_pa;
        out->mode = boost ? CTL_MODE_BOOST : CTL_MODE_PRESSURE;
        /* Keep the tension loop state coherent (not used by this strategy). */
        pid_step(&c->tension, &s->tension, dt, c->t_ref_n, in->t_meas_n, 0.0, false, 0.0);
    } else {
        if (c->strategy == CTL_STRATEGY_MODEL) {
            double ffr = 0.0;
            out->p_comp_pa = ctl_comp_force(c, v_hat, s->a_hat, &ffr) / m->a_cyl_m2;
            out->f_fric_hat_n = ffr;
        }
        bool tension_on = in->enable && in->t_ok;
        double base = out->p_ff_pa + out->p_comp_pa;
        /* Tracking value when the tension loop is off: the trim that explains the pressure now
         * (bumpless on enable), or the trim held (load cell lost). */
        double track = in->enable ? s->tension.prev_out : in->p_meas_pa - base;
        out->p_trim_pa = pid_step(&c->tension, &s->tension, dt, c->t_ref_n, in->t_meas_n, 0.0,
                                  tension_on, track);
        out->sat_tension = s->tension.saturated;
        p_ref = base + out->p_trim_pa;
        out->mode = tension_on ? CTL_MODE_CASCADE : CTL_MODE_PRESSURE_ONLY;
    }
    double p_ref_lim = clampd(p_ref, c->p_ref_min_pa, c->p_ref_max_pa);
    out->p_ref_limited = p_ref_lim != p_ref;
    out->p_ref_pa = p_ref_lim;

    bool p_on = in->enable && in->p_ok;
    out->spool_cmd = pid_step(&c->pressure, &s->pressure, dt, p_ref_lim, in->p_meas_pa, 0.0, p_on,
                              in->enable ? s->pressure.prev_out : in->spool_track);
    out->sat_pressure = s->pressure.saturated;
    if (!in->enable)
        out->mode = CTL_MODE_OFF;
}
