/* ctl.c - see ctl.h. */
#include "ctl.h"

#include <math.h>
#include <stdio.h>

/* Rate filter of the feedforward (Pa/s) for the flow feedforward; short against the pressure
 * loop, long against a tick. */
#define BASE_RATE_FILTER_S 0.002
/* Below this valve drop the square-root law is not divided out further (avoids huge gains when
 * the cylinder pressure nears the supply or the return). */
#define DP_FLOOR_PA (20.0 * 6894.757293168)

static const char *const strategy_names[CTL_STRATEGY_COUNT] = {"paper", "pid", "full"};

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

static void pred_reset(struct ctl_pred *p, double p_meas_pa, double spool);

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void ctl_init(struct ctl_state *s)
{
    pid_reset(&s->tension);
    pid_reset(&s->pressure);
    s->e_t_last = 0.0;
    s->e_p_last = 0.0;
    s->k_sched_last = 1.0;
    s->v_hat_prev = 0.0;
    s->a_hat = 0.0;
    s->v_p_filt = 0.0;
    s->v_e_filt = 0.0;
    s->v_e_pred = 0.0;
    s->v_p_pred = 0.0;
    s->v_ref = 0.0;
    s->last_dir = 0;
    s->fc_up_n = -1.0; /* taken from the coefficients on the first step */
    s->fc_down_n = -1.0;
    s->p_base_prev = 0.0;
    s->dp_base = 0.0;
    s->p_m = 0.0;
    s->dp_m = 0.0;
    s->ddp_m = 0.0;
    s->pred.q_dist = 0.0;
    pred_reset(&s->pred, 0.0, 0.0);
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
    const struct ctl_model *m = &c->model;
    if (m->n_spans < 1 || !(m->m_c_kg > 0.0) || !(m->a_cyl_m2 > 0.0) || !(m->v_in_m3 > 0.0) ||
        !(m->beta_pa > 0.0) || !(m->k_q > 0.0) || !(m->p_s_pa > m->p_r_pa)) {
        snprintf(err, errlen,
                 "control: model needs n_spans >= 1; mass, area, oil volume, bulk "
                 "modulus, flow gain > 0; supply above return");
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
                 "%g..%g in order",
                 c->tension.out_min, c->tension.out_max);
        return -1;
    }
    if (pid_coef_check(&c->pressure) != 0) {
        snprintf(err, errlen,
                 "control: pressure loop gains must be >= 0 and its output limits "
                 "%g..%g in order",
                 c->pressure.out_min, c->pressure.out_max);
        return -1;
    }
    if (!(c->fr.v_smooth_mps > 0.0) || !(c->fr.v_breakaway_mps > 0.0) ||
        !(c->accel_filter_s >= 0.0) || !(c->drive_lag_s >= 0.0) || !(c->lead_s >= 0.0) ||
        !(c->speed_filter_s >= 0.0)) {
        snprintf(err, errlen,
                 "control: smooth-sign width %g m/s and breakaway fade %g m/s must be > 0; "
                 "filters and lags (%g, %g, %g, %g s) >= 0",
                 c->fr.v_smooth_mps, c->fr.v_breakaway_mps, c->accel_filter_s, c->drive_lag_s,
                 c->lead_s, c->speed_filter_s);
        return -1;
    }
    if (!(c->fr.static_up_n >= c->fr.coulomb_up_n) ||
        !(c->fr.static_down_n >= c->fr.coulomb_down_n)) {
        snprintf(err, errlen, "control: breakaway estimates must be >= the Coulomb estimates");
        return -1;
    }
    if (c->ref_model && !(c->ref_model_hz > 0.0 && c->ref_model_hz * c->dt_s < 0.1)) {
        snprintf(err, errlen,
                 "control: reference model %g Hz must be > 0 and below %g Hz at "
                 "this step",
                 c->ref_model_hz, 0.1 / c->dt_s);
        return -1;
    }
    if (!(c->adapt_rate >= 0.0) || !(c->adapt_bound >= 1.0) || !(c->dp_ref_pa > 0.0)) {
        snprintf(err, errlen,
                 "control: adaptation rate >= 0, bound >= 1, reference valve drop "
                 "> 0");
        return -1;
    }
    return 0;
}

static double breakaway_ratio(const struct ctl_coef *c, bool up)
{
    double fc = up ? c->fr.coulomb_up_n : c->fr.coulomb_down_n;
    double fs = up ? c->fr.static_up_n : c->fr.static_down_n;
    return fc > 0.0 ? fs / fc : 1.0;
}

double ctl_comp_force(const struct ctl_coef *c, double fc_up_n, double fc_down_n, double v_mps,
                      double v_ref_mps, int last_dir, double a_mps2, double *f_fric_n)
{
    double f = 0.0;
    if (c->comp_friction) {
        /* Direction-dependent Coulomb + viscous friction, tanh as a smooth sign so the reference
         * has no step where the predicted velocity passes zero; near rest the breakaway level
         * (the same ratio to Coulomb as the estimate's), fading to Coulomb with speed. */
        double sg = tanh(v_mps / c->fr.v_smooth_mps);
        bool up = sg >= 0.0;
        double fc = up ? fc_up_n : fc_down_n;
        double fv = up ? c->fr.viscous_up_nspm : c->fr.viscous_down_nspm;
        double fs = fc;
        if (c->comp_breakaway) {
            double r = v_mps / c->fr.v_breakaway_mps;
            fs = fc + (breakaway_ratio(c, up) - 1.0) * fc * exp(-r * r);
        }
        f = sg * fs + fv * v_mps;
        if (c->comp_breakaway) {
            /* The pre-load: while the predicted motion is still near zero, the undelayed
             * reference already says which way the carriage will have to go. A stuck carriage
             * does not pass pressure changes inside its static band on to the strip, so the
             * pressure can be brought up to just short of breakaway early, for free: the ram then
             * breaks away as soon as the strip balance asks. */
            double sr = tanh(v_ref_mps / c->fr.v_smooth_mps);
            bool up_r = sr >= 0.0;
            double fc_r = up_r ? fc_up_n : fc_down_n;
            double pre = sr * fc_r * breakaway_ratio(c, up_r) * (1.0 - c->fr.preload_margin);
            /* With no motion asked either, hold the friction of the last motion: a carriage that
             * comes to rest creeps on its kinetic friction until it sticks, and once stuck any
             * force inside the static band leaves the strip alone. */
            double hold = last_dir > 0 ? fc_up_n : (last_dir < 0 ? -fc_down_n : 0.0);
            f += (1.0 - fabs(sg)) * (pre + (1.0 - fabs(sr)) * hold);
        }
    }
    if (f_fric_n)
        *f_fric_n = f;
    if (c->comp_accel)
        f += c->model.m_c_kg * a_mps2;
    return f;
}

double ctl_oil_volume(const struct ctl_model *m, double x_c_m)
{
    double x = x_c_m > 0.0 ? x_c_m : 0.0;
    return m->v_in_m3 + m->a_cyl_m2 * 0.5 * x;
}

double ctl_gain_schedule(const struct ctl_coef *c, double x_c_m)
{
    /* The pressure plant is an integrator of gain beta / V(x): scaling the gains with V keeps the
     * loop's crossover where it was tuned. */
    return ctl_oil_volume(&c->model, x_c_m) / ctl_oil_volume(&c->model, c->x_ref_m);
}

/* Carriage motion predicted from the line speeds, eq. (4). The measured speeds are filtered
 * (encoder noise through the smooth friction sign would shake the pressure). The drives'
 * references lead their actual speeds by the drives' lag: a first-order model of that lag,
 * shortened by lead_s, predicts the actual speeds lead_s ahead. Both from the references: no
 * offset between two encoders biases the difference, which is all eq. (4) uses. */
static double predict(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                      bool use_ref)
{
    const double dt = c->dt_s;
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
    if (use_ref && in->v_ref_ok) {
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
    s->v_ref = (use_ref && in->v_ref_ok) ? (in->v_p_ref_mps - in->v_e_ref_mps) / c->model.n_spans
                                         : (v_p - v_e) / c->model.n_spans;
    return (v_p - v_e) / (double)c->model.n_spans;
}

/* Flow into one cylinder through the valve at spool position s (-1..1) and cylinder pressure p:
 * the square-root law of eq. (28), meter-in from the supply, meter-out to the return. */
static double valve_flow(const struct ctl_model *m, double s, double p_pa)
{
    double dp = s >= 0.0 ? m->p_s_pa - p_pa : p_pa - m->p_r_pa;
    return dp > 0.0 ? m->k_q * s * sqrt(dp) : 0.0;
}

/* The pressure predictor starts over from the reading: no history of change, the spool model
 * at the valve's spool. Its flow correction is kept: it is the model's error, not the state's. */
static void pred_reset(struct ctl_pred *p, double p_meas_pa, double spool)
{
    for (int i = 0; i < CTL_P_HIST; i++)
        p->r[i] = 0.0;
    p->head = 0;
    p->corr = isfinite(p_meas_pa) ? p_meas_pa : 0.0;
    p->x_s = isfinite(spool) ? spool : 0.0;
    p->v_s = 0.0;
    p->on = false;
}

/* The pressure now from a reading age_s old: the reading plus the change the model integrated
 * since its instant (a Smith predictor: the reading's low frequencies pass untouched, so a model
 * error cannot offset the loop). The model's absolute pressure at that instant, compared with
 * the reading, drives the observer: a critically damped pair that pulls the model's pressure onto
 * the readings and learns a flow correction (the model's flow gain, leakage or motion off). */
static double pred_feedback(const struct ctl_coef *c, struct ctl_pred *p, double p_meas_pa,
                            double age_s, double x_c_m)
{
    double steps = age_s > 0.0 ? floor(age_s / c->dt_s + 0.5) : 0.0;
    int k = steps < (double)(CTL_P_HIST - 1) ? (int)steps : CTL_P_HIST - 1;
    int j = p->head - k;
    if (j < 0)
        j += CTL_P_HIST;
    double e = p_meas_pa - (p->r[j] + p->corr);
    double w = 2.0 * M_PI * c->predict_hz;
    p->corr += c->dt_s * 2.0 * w * e;
    p->q_dist += c->dt_s * w * w * ctl_oil_volume(&c->model, x_c_m) / c->model.beta_pa * e;
    return p_meas_pa + p->r[p->head] - p->r[j];
}

/* One step of the predictor's model under spool command u: the spool's second-order lag, then
 * the compression of the oil by the valve's flow less the ram's displacement and the leakage. */
static void pred_advance(const struct ctl_coef *c, struct ctl_pred *p, double u, double p_pa,
                         double v_hat_mps, double x_c_m)
{
    const struct ctl_model *m = &c->model;
    const double dt = c->dt_s;
    double wn = 2.0 * M_PI * m->valve_fn_hz;
    p->v_s += dt * (wn * wn * (u - p->x_s) - 2.0 * m->valve_zeta * wn * p->v_s);
    p->x_s += dt * p->v_s;
    double q = valve_flow(m, p->x_s, p_pa) - m->a_cyl_m2 * 0.5 * v_hat_mps -
               m->c_m * (p_pa - m->p_r_pa) + p->q_dist;
    double next = p->r[p->head] + dt * m->beta_pa / ctl_oil_volume(m, x_c_m) * q;
    p->head = p->head + 1 == CTL_P_HIST ? 0 : p->head + 1;
    p->r[p->head] = next;
    if (fabs(next) > 1e9) {
        /* Only differences count: move the integral's level into the correction before it
         * costs precision. */
        for (int i = 0; i < CTL_P_HIST; i++)
            p->r[i] -= next;
        p->corr += next;
    }
    p->on = true;
}

void ctl_retune(const struct ctl_coef *o, const struct ctl_coef *n, struct ctl_state *s)
{
    /* u = ff + kp e + integ + d: keep u where it is with the new kp and kd. */
    s->tension.integ += (o->tension.kp - n->tension.kp) * s->e_t_last;
    if (o->tension.kd != 0.0)
        s->tension.d_filt *= n->tension.kd / o->tension.kd;
    else
        s->tension.d_filt = 0.0;
    double k = s->k_sched_last > 0.0 ? s->k_sched_last : 1.0;
    s->pressure.integ += (o->pressure.kp - n->pressure.kp) * k * s->e_p_last;
    if (o->pressure.kd != 0.0)
        s->pressure.d_filt *= n->pressure.kd / o->pressure.kd;
    else
        s->pressure.d_filt = 0.0;
}

void ctl_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
              struct ctl_out *out)
{
    const struct ctl_model *m = &c->model;
    const double n = (double)m->n_spans;
    const double dt = c->dt_s;
    const bool full = c->strategy == CTL_STRATEGY_FULL;

    if (s->fc_up_n < 0.0) {
        s->fc_up_n = c->fr.coulomb_up_n;
        s->fc_down_n = c->fr.coulomb_down_n;
    }
    double v_hat = predict(c, s, in, full && c->use_speed_ref);
    /* Disabled with the inputs not all there: no motion estimate, so none reaches the
     * compensation, the flow feedforward, or the integrators' tracking. Disabled with them there
     * (a hold), the estimate runs on: the compensation follows the motion, and so does the
     * tension trim's tracking value (the pressure now less the smooth part of the reference),
     * so the enable continues from the pressure there is. Zeroed instead, the estimate stepped
     * from 0 to the motion on the enable: its derivative kicked the acceleration term and the
     * reference jumped by the friction's change (80 lbf bumps within 20 ms of every return to
     * RUN in motion, in the soak). */
    if (!in->enable && !in->motion_ok) {
        v_hat = 0.0;
        s->v_ref = 0.0;
    }
    bool first = !s->primed;
    if (first) {
        s->v_hat_prev = v_hat;
        s->a_hat = 0.0;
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
    out->q_ff = 0.0;

    double p_ref, base;
    if (c->strategy == CTL_STRATEGY_PAPER) {
        bool boost = (in->v_p_mps - in->v_e_mps) >= c->boost_threshold_mps;
        out->p_comp_pa = boost ? c->boost_pa : 0.0;
        base = c->p_ref_pa + out->p_comp_pa;
        p_ref = base;
        out->mode = boost ? CTL_MODE_BOOST : CTL_MODE_PRESSURE;
        /* Keep the tension loop state coherent (not used by this strategy). */
        pid_step(&c->tension, &s->tension, dt, c->t_ref_n, in->t_meas_n, 0.0, false, 0.0);
    } else {
        if (full) {
            double ffr = 0.0;
            out->p_comp_pa = ctl_comp_force(c, s->fc_up_n, s->fc_down_n, v_hat, s->v_ref,
                                            s->last_dir, s->a_hat, &ffr) /
                             m->a_cyl_m2;
            if ((in->enable || in->motion_ok) && fabs(v_hat) > 3.0 * c->fr.v_smooth_mps)
                s->last_dir = v_hat > 0.0 ? 1 : -1;
            out->f_fric_hat_n = ffr;
        }
        bool tension_on = in->enable && in->t_ok;
        base = out->p_ff_pa + out->p_comp_pa;
        /* Tracking value when the tension loop is off: the trim that explains the pressure now
         * (bumpless on enable), or the trim held (load cell lost). */
        double track = in->enable || !in->p_ok ? s->tension.prev_out : in->p_meas_pa - base;
        /* A carriage held by static friction does not pass pressure changes on to the strip:
         * integrating a tension error then only winds the trim up for the next start. */
        struct pid_coef tc = c->tension;
        bool at_rest = fabs(v_hat) < c->rest_v_mps && fabs(s->v_ref) < c->rest_v_mps;
        if (c->hold_at_rest && at_rest)
            tc.ki = 0.0;
        out->p_trim_pa =
            pid_step(&tc, &s->tension, dt, c->t_ref_n, in->t_meas_n, 0.0, tension_on, track);
        s->e_t_last = tension_on ? c->t_ref_n - in->t_meas_n : 0.0;
        out->sat_tension = s->tension.saturated;
        /* Adaptation: during steady motion the trim is friction the estimate lacks; move it
         * (not copy: the integrator gives up what the estimate takes, so the reference does not
         * move) into the estimate of the direction of motion, within its bounds. */
        if (full && c->adapt && tension_on && !out->sat_tension &&
            fabs(v_hat) > c->adapt_v_min_mps && fabs(s->a_hat) < c->adapt_a_max_mps2) {
            double move_pa = c->adapt_rate * dt * out->p_trim_pa;
            double df = move_pa * m->a_cyl_m2;
            double applied;
            if (v_hat > 0.0) {
                double lo = c->fr.coulomb_up_n / c->adapt_bound,
                       hi = c->fr.coulomb_up_n * c->adapt_bound;
                double nf = clampd(s->fc_up_n + df, lo, hi);
                applied = (nf - s->fc_up_n) / m->a_cyl_m2;
                s->fc_up_n = nf;
            } else {
                /* Moving down the friction enters with a minus: more force asked, less friction. */
                double lo = c->fr.coulomb_down_n / c->adapt_bound,
                       hi = c->fr.coulomb_down_n * c->adapt_bound;
                double nf = clampd(s->fc_down_n - df, lo, hi);
                applied = -(nf - s->fc_down_n) / m->a_cyl_m2;
                s->fc_down_n = nf;
            }
            s->tension.integ -= applied;
            s->tension.prev_out -= applied;
            out->p_trim_pa -= applied;
        }
        p_ref = base + out->p_trim_pa;
        out->mode = tension_on ? CTL_MODE_CASCADE : CTL_MODE_PRESSURE_ONLY;
    }
    if (in->p_ref_override)
        p_ref = in->p_ref_override_pa;
    out->fc_up_est_n = s->fc_up_n;
    out->fc_down_est_n = s->fc_down_n;
    double p_ref_lim = clampd(p_ref, c->p_ref_min_pa, c->p_ref_max_pa);
    out->p_ref_limited = p_ref_lim != p_ref;
    out->p_ref_pa = p_ref_lim;

    /* The rate of the smooth part of the reference, for the flow feedforward. */
    if (first)
        s->p_base_prev = base;
    double raw_rate = (base - s->p_base_prev) / dt;
    s->p_base_prev = base;
    s->dp_base = (BASE_RATE_FILTER_S * s->dp_base + dt * raw_rate) / (BASE_RATE_FILTER_S + dt);
    out->dp_base_pas = s->dp_base;
    /* Primed on the first enabled tick: disabled ticks (the inputs not all there yet) leave no
     * motion estimate or direction behind them. */
    s->primed = s->primed || in->enable;

    /* Reference model: p_m'' = w^2 (p_ref - p_m) - 2 w p_m' (critically damped), integrated
     * semi-implicitly. Off, or disabled, it follows the measured pressure (bumpless). */
    double p_sp = p_ref_lim;
    bool model_on = full && c->ref_model;
    if (model_on) {
        if (first || !in->enable) {
            s->p_m = in->enable ? p_ref_lim : in->p_meas_pa;
            s->dp_m = 0.0;
            s->ddp_m = 0.0;
        } else {
            double w = 2.0 * M_PI * c->ref_model_hz;
            s->ddp_m = w * w * (p_ref_lim - s->p_m) - 2.0 * w * s->dp_m;
            s->dp_m += dt * s->ddp_m;
            s->p_m += dt * s->dp_m;
        }
        p_sp = s->p_m;
    }

    /* The pressure loop. Its gains are stated at x_ref and dp_ref; in the full strategy they
     * are scheduled with the oil volume and its output is a flow (fraction of the full-spool
     * flow at dp_ref), turned into a spool position through the square-root law. */
    double x = in->x_ok ? in->x_c_m : c->x_ref_m;
    /* The pressure the loop closes on: predicted to now from an old reading, or the reading. */
    bool pred_on = full && c->predict && in->enable && in->p_ok;
    double p_fb = in->p_meas_pa;
    if (pred_on) {
        if (!s->pred.on)
            pred_reset(&s->pred, in->p_meas_pa, in->spool_track);
        double age = isfinite(in->p_age_s) ? in->p_age_s + m->p_latency_s : m->p_latency_s;
        p_fb = pred_feedback(c, &s->pred, in->p_meas_pa, age, x);
    } else {
        s->pred.on = false;
    }
    out->p_fb_pa = p_fb;
    out->q_dist_m3ps = s->pred.q_dist;
    struct pid_coef pc = c->pressure;
    s->k_sched_last = 1.0;
    if (full && c->sched) {
        double k = ctl_gain_schedule(c, x);
        pc.kp *= k;
        pc.ki *= k;
        pc.kd *= k;
        s->k_sched_last = k;
    }
    double r_up = 1.0, r_dn = 1.0;
    bool lin = full && c->lin;
    if (lin) {
        double dp_up = m->p_s_pa - p_fb, dp_dn = p_fb - m->p_r_pa;
        r_up = sqrt((dp_up > DP_FLOOR_PA ? dp_up : DP_FLOOR_PA) / c->dp_ref_pa);
        r_dn = sqrt((dp_dn > DP_FLOOR_PA ? dp_dn : DP_FLOOR_PA) / c->dp_ref_pa);
        pc.out_max = c->pressure.out_max * r_up; /* the most flow the valve can pass each way */
        pc.out_min = c->pressure.out_min * r_dn;
    }
    double ff = 0.0;
    if (full && c->flow_ff) {
        /* The flow that makes the pressure follow: compression at the reference's rate (the
         * model's, led by the valve's lag, or the raw reference's), the carriage's
         * displacement, and the leakage. */
        double rate = model_on ? s->dp_m + c->valve_lag_s * s->ddp_m : s->dp_base;
        double q = ctl_oil_volume(m, x) / m->beta_pa * rate + m->a_cyl_m2 * 0.5 * v_hat +
                   m->c_m * (p_fb - m->p_r_pa);
        ff = q / (m->k_q * sqrt(c->dp_ref_pa));
        out->q_ff = ff;
    }
    bool p_on = in->enable && in->p_ok;
    double track_q = in->spool_track;
    if (!isfinite(track_q)) {
        /* The valve's spool unknown (not under control yet): the loop starts from its model,
         * the feedforward flow, with the integrator empty. */
        track_q = in->p_ok ? ff + pc.kp * (p_sp - p_fb) : 0.0;
        if (!isfinite(track_q))
            track_q = 0.0;
    } else if (lin) {
        track_q = in->spool_track >= 0.0 ? in->spool_track * r_up : in->spool_track * r_dn;
    }
    s->e_p_last = p_on ? p_sp - p_fb : 0.0;
    /* Enabled, the loop continues from its last output; on its first step (enabled from the
     * start) it has none and starts from the tracking value like a disabled one. */
    double u = pid_step(&pc, &s->pressure, dt, p_sp, p_fb, ff, p_on,
                        in->enable && s->pressure.primed ? s->pressure.prev_out : track_q);
    if (lin)
        u = u >= 0.0 ? u / r_up : u / r_dn;
    out->spool_cmd = clampd(u, c->pressure.out_min, c->pressure.out_max);
    if (pred_on)
        pred_advance(c, &s->pred, out->spool_cmd, p_fb, v_hat, x);
    out->sat_pressure = s->pressure.saturated;
    if (!in->enable)
        out->mode = CTL_MODE_OFF;
}
