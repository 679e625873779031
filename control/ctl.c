/* ctl.c - see ctl.h. */
#include "ctl.h"

#include <math.h>
#include <stdio.h>

#include "units.h"

/* Rate filter of the feedforward (Pa/s) for the flow feedforward; short against the pressure
 * loop, long against a tick. */
#define BASE_RATE_FILTER_S 0.002
/* The rest park waits for the predicted motion's reference below this share of the friction's
 * smoothing speed. */
#define PARK_V_FRACTION 0.1
/* Below this valve drop the square-root law is not divided out further (avoids huge gains when
 * the cylinder pressure nears the supply or the return). */
#define DP_FLOOR_PA (20.0 * PSI)
/* The breakaway probe's filter of the tension (the load cell's noise against its lag). */
#define PROBE_FILTER_S 0.01
/* The valve's identification: its memory, the excitation it needs (a spool error of 5 % for
 * 0.5 s, or as much), the slowest valve it scales for, how much faster than its bandwidth ratio
 * the fit reads a valve (a little for the modelled valve itself, more for a slower one), and the
 * band below the model's speed it leaves alone (a spool read over a fieldbus, its steps and
 * quantisation, reads even the modelled valve somewhat slower than it is). */
#define VID_MEMORY_S     60.0
#define VID_EXCITATION   (0.05 * 0.05)
#define VID_EXCITATION_S 0.5
#define VID_RHO_MIN      0.4
#define VID_READS_FAST   1.15
#define VID_BAND         0.1
/* The flow gain's identification: a transient is the reference model's rate above FG_RATE_PAS;
 * the window after its start; the least change that counts; the share of an error taken at once;
 * the gain's limits. */
#define FG_RATE_PAS (1000.0 * PSI)
#define FG_WINDOW_S 0.06
#define FG_MIN_PA   (30.0 * PSI)
#define FG_SHARE    0.5
#define FG_GAIN_MAX 2.0
#define FG_BAND     0.05
/* The share of a probe's residual taken at once: nearly all (a measurement, not a trim), short
 * of all so that the sum it fixes stays movable. */
#define PROBE_SHARE 0.99
/* The weight of each reading's change in the noise estimate. */
#define PROBE_NOISE_GAIN 0.02
/* The oldest tension reading a probe works with. */
#define PROBE_MAX_AGE_S 0.01
/* A p/Q valve's actual spool this near its flow limit: the valve is saturated. */
#define PQ_SAT_SHARE 0.999

enum { PROBE_IDLE, PROBE_UP, PROBE_DOWN, PROBE_BACK, PROBE_DONE };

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
    s->load_n = 0.0;
    s->adapt_hold_s = 0.0;
    s->p_ref_was_limited = false;
    s->fg_gain = 1.0;
    s->vid.rho = 1.0;
    s->vid.primed = false;
    for (int k = 0; k < VID_DELAYS; k++) {
        s->vid.sxx[k] = s->vid.sxy[k] = 0.0;
        s->vid.u_hist[k] = NAN;
    }
    s->vid.syy = s->vid.sxx_m = s->vid.sxy_m = 0.0;
    s->vid.y_last = s->vid.ym_last = NAN;
    s->fg_on = false;
    s->fg_t = s->fg_p0 = s->fg_r0 = 0.0;
    s->probe = PROBE_IDLE;
    s->park = 0.0;
    s->rest_s = 0.0;
    s->probe_off_n = 0.0;
    s->probe_rest_s = 0.0;
    s->probe_tried[0] = s->probe_tried[1] = false;
    s->t_filt_n = 0.0;
    s->t_filt_primed = false;
    s->t_last_n = 0.0;
    s->t_slow_primed = false;
    s->t_interval_s = 0.0;
    s->probe_cap_n = s->probe_fast_to_n = s->probe_slow_to_n = s->probe_t_edge_n = 0.0;
    s->probe_moved = s->probe_record = false;
    s->t_noise_var = 0.0;
    s->p_base_prev = 0.0;
    s->dp_base = 0.0;
    s->p_m = 0.0;
    s->dp_m = 0.0;
    s->ddp_m = 0.0;
    s->pred.q_dist = 0.0;
    pred_reset(&s->pred, 0.0, 0.0);
    s->primed = false;
}

int ctl_coef_check(const struct ctl_coef *c, char *err, size_t errlen)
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
    if (!(c->ref_model_rate >= 0.0 && c->ref_model_rate <= 2.0)) {
        snprintf(err, errlen,
                 "control: the reference model's share of the valve's rate %g must be 0 (off) "
                 "to 2",
                 c->ref_model_rate);
        return -1;
    }
    if (!(c->park_settle_s >= 0.0 && c->park_time_s >= 0.0)) {
        snprintf(err, errlen, "control: the rest park's settle %g s and time %g s must be >= 0",
                 c->park_settle_s, c->park_time_s);
        return -1;
    }
    if (c->predict &&
        (!(m->valve_fn_hz > 0.0) || !(m->valve_zeta > 0.0) || !(c->predict_hz >= 0.0) ||
         !(m->p_latency_s >= 0.0) || !isfinite(m->p_latency_s) || !isfinite(c->predict_hz))) {
        snprintf(err, errlen,
                 "control: the pressure predictor needs a valve frequency %g Hz and damping %g > "
                 "0, an observer bandwidth %g Hz and a transmitter lag %g s >= 0",
                 m->valve_fn_hz, m->valve_zeta, c->predict_hz, m->p_latency_s);
        return -1;
    }
    if (c->probe && (!(c->probe_rate_pas > 0.0) || !(c->probe_band_n > 0.0) ||
                     !(c->probe_settle_s >= 0.0) || !(c->probe_bump_max_n >= 0.0))) {
        snprintf(err, errlen,
                 "control: the breakaway probe needs a rate %g Pa/s and a band %g N > 0, a settle "
                 "time and a bump limit >= 0",
                 c->probe_rate_pas, c->probe_band_n);
        return -1;
    }
    if (!(c->adapt_rate >= 0.0) || !(c->adapt_rate * c->dt_s < 0.1) ||
        !(c->adapt_load_max_n >= 0.0) || !(c->adapt_friction_max_n > 0.0) ||
        !(c->adapt_load_sd_n > 0.0) || !(c->adapt_friction_sd > 0.0) ||
        !(c->adapt_memory_s >= 0.0) || !(c->adapt_hold_s >= 0.0) || !(c->dp_ref_pa > 0.0)) {
        snprintf(err, errlen,
                 "control: adaptation rate %g 1/s must be >= 0 and below 0.1 a step; its bounds, "
                 "uncertainties (> 0), memory and hold times >= 0; reference valve drop > 0",
                 c->adapt_rate);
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

double ctl_valve_drop(const struct ctl_model *m, double p_pa, bool up)
{
    return up ? m->p_s_pa - p_pa : p_pa - m->p_r_pa;
}

double ctl_valve_gain(const struct ctl_model *m, double p_pa, bool up, double k, double dp_floor_pa,
                      double dp_ref_pa)
{
    double dp = ctl_valve_drop(m, p_pa, up);
    return k * sqrt((dp > dp_floor_pa ? dp : dp_floor_pa) / dp_ref_pa);
}

double ctl_valve_spool(const struct ctl_model *m, double q, double p_pa, double k,
                       double dp_floor_pa, double dp_ref_pa)
{
    return q / ctl_valve_gain(m, p_pa, q >= 0.0, k, dp_floor_pa, dp_ref_pa);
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
    /* A reading lost (NaN) leaves the filters where they were: once in, a NaN would stay. */
    if (isfinite(in->v_p_mps))
        s->v_p_filt += kf * (in->v_p_mps - s->v_p_filt);
    if (isfinite(in->v_e_mps))
        s->v_e_filt += kf * (in->v_e_mps - s->v_e_filt);
    double v_e, v_p;
    if (use_ref && in->v_ref_ok) {
        double tau = c->drive_lag_s - c->lead_s;
        if (tau < 0.0)
            tau = 0.0;
        double kr = dt / (tau + dt);
        if (isfinite(in->v_e_ref_mps))
            s->v_e_pred += kr * (in->v_e_ref_mps - s->v_e_pred);
        if (isfinite(in->v_p_ref_mps))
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
    double dp = ctl_valve_drop(m, p_pa, s >= 0.0);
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
    /* A reading older than the history (or a step this short) is taken as it is: a prediction
     * over part of its age would leave out the rest, and the observer learn a false flow. */
    if (!(steps < (double)(CTL_P_HIST - 1)))
        return p_meas_pa;
    int k = (int)steps;
    int j = p->head - k;
    if (j < 0)
        j += CTL_P_HIST;
    double e = p_meas_pa - (p->r[j] + p->corr);
    if (isfinite(e)) {
        double w = 2.0 * M_PI * c->predict_hz;
        p->corr += c->dt_s * 2.0 * w * e;
        p->q_dist += c->dt_s * w * w * ctl_oil_volume(&c->model, x_c_m) / c->model.beta_pa * e;
        if (!isfinite(p->q_dist) || !isfinite(p->corr)) {
            p->q_dist = 0.0;
            p->corr = p_meas_pa - p->r[j];
        }
    }
    double fb = p_meas_pa + p->r[p->head] - p->r[j];
    return isfinite(fb) ? fb : p_meas_pa;
}

/* One step of the predictor's model under spool command u: the spool's second-order lag, then
 * the compression of the oil by the valve's flow less the ram's displacement and the leakage. */
static void pred_advance(const struct ctl_coef *c, struct ctl_pred *p, double u, double p_pa,
                         double v_hat_mps, double x_c_m, double g, double rho)
{
    const struct ctl_model *m = &c->model;
    const double dt = c->dt_s;
    /* The spool's lag, integrated in substeps short enough to be stable (w h <= 0.2, 2 zeta w h
     * <= 0.5); a valve so fast against the step that it would take more than 16 follows its
     * command at once. */
    double wn = 2.0 * M_PI * m->valve_fn_hz * rho;
    double n_sub = ceil(fmax(wn * dt / 0.2, 2.0 * m->valve_zeta * wn * dt / 0.5));
    if (!(n_sub <= 16.0)) {
        p->x_s = u;
        p->v_s = 0.0;
    } else {
        double h = dt / n_sub;
        for (int i = 0; i < (int)n_sub; i++) {
            p->v_s += h * (wn * wn * (u - p->x_s) - 2.0 * m->valve_zeta * wn * p->v_s);
            p->x_s += h * p->v_s;
        }
    }
    p->x_s = clampd(p->x_s, -1.0, 1.0);
    double q = g * valve_flow(m, p->x_s, p_pa) - m->a_cyl_m2 * 0.5 * v_hat_mps -
               m->c_m * (p_pa - m->p_r_pa) + p->q_dist;
    double next = p->r[p->head] + dt * m->beta_pa / ctl_oil_volume(m, x_c_m) * q;
    if (!isfinite(next)) {
        /* (a reading or a speed not there): start over from what is known */
        p->q_dist = 0.0;
        pred_reset(p, p_pa, u);
        return;
    }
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

void ctl_pred_start(struct ctl_pred *p, double p_meas_pa, double spool)
{
    p->q_dist = 0.0;
    pred_reset(p, p_meas_pa, spool);
}

double ctl_pred_now(const struct ctl_coef *c, struct ctl_pred *p, double p_meas_pa, double age_s,
                    double x_c_m)
{
    double age = (isfinite(age_s) ? age_s : 0.0) + c->model.p_latency_s;
    return pred_feedback(c, p, p_meas_pa, age, x_c_m);
}

void ctl_pred_step(const struct ctl_coef *c, struct ctl_pred *p, double spool, double p_now_pa,
                   double v_c_mps, double x_c_m)
{
    pred_advance(c, p, spool, p_now_pa, v_c_mps, x_c_m, 1.0, 1.0);
}

/* The adaptation's prior: how far the model's load (weight and span tensions) and each friction
 * estimate may be off, as a covariance, N^2. Independent: the load in force, each friction as a
 * fraction of its estimate. */
static void adapt_prior(const struct ctl_coef *c, double p[3][3])
{
    double sl = c->adapt_load_sd_n, su = c->adapt_friction_sd * c->fr.coulomb_up_n,
           sd = c->adapt_friction_sd * c->fr.coulomb_down_n;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            p[i][j] = 0.0;
    p[0][0] = sl * sl;
    p[1][1] = su * su;
    p[2][2] = sd * sd;
}

/* Moves the share a (adapt_rate dt for the tension trim) of the force residual r (N: what the
 * tension trim adds, moving up if up) into the estimates theta = (load, up friction, down
 * friction). Steady motion up asks load + friction_up, down load - friction_down: h = (1, 1, 0) or
 * (1, 0, -1). The move is along P h, normalised so that h'dtheta is the share: of the load and the
 * friction of this direction, the one less known takes more; and once the other direction's sum is
 * known (P h_other small), the move leaves it alone. P then shrinks along h by the same share (the
 * information of the move) and relaxes to the prior with adapt_memory_s, so a plant that changes is
 * followed. Returns the force taken, h'dtheta after the bounds. */
static double adapt_move_h(const struct ctl_coef *c, struct ctl_state *s, const double h[3],
                           double r_n, double a)
{
    const double dt = c->dt_s;
    double(*p)[3] = s->adapt_p;
    double ph[3];
    for (int i = 0; i < 3; i++)
        ph[i] = p[i][0] * h[0] + p[i][1] * h[1] + p[i][2] * h[2];
    double hph = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2];
    double p0[3][3];
    adapt_prior(c, p0);
    double h0 = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            h0 += h[i] * p0[i][j] * h[j];
    /* Known this well, a sum is moved along P0 h, not P h: the direction of a nearly singular P
     * is rounding. */
    bool fallback = !(hph > 1e-6 * h0);
    if (fallback) {
        for (int i = 0; i < 3; i++)
            ph[i] = p0[i][0] * h[0] + p0[i][1] * h[1] + p0[i][2] * h[2];
        hph = h0;
    }
    if (!(hph > 0.0) || !isfinite(r_n))
        return 0.0;
    double th0[3] = {s->load_n, s->fc_up_n, s->fc_down_n};
    double th[3];
    for (int i = 0; i < 3; i++)
        th[i] = th0[i] + a * r_n * ph[i] / hph;
    th[0] = clampd(th[0], -c->adapt_load_max_n, c->adapt_load_max_n);
    th[1] = clampd(th[1], 0.0, c->adapt_friction_max_n);
    th[2] = clampd(th[2], 0.0, c->adapt_friction_max_n);
    s->load_n = th[0];
    s->fc_up_n = th[1];
    s->fc_down_n = th[2];
    double k = c->adapt_memory_s > 0.0 ? fmin(dt / c->adapt_memory_s, 1.0) : 0.0;
    /* (no information taken along a direction already known this well: P stays positive) */
    double info = fallback ? 0.0 : a;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            p[i][j] += -info * ph[i] * ph[j] / hph + k * (p0[i][j] - p[i][j]);
    return h[0] * (th[0] - th0[0]) + h[1] * (th[1] - th0[1]) + h[2] * (th[2] - th0[2]);
}

static double adapt_move(const struct ctl_coef *c, struct ctl_state *s, bool up, double r_n,
                         double a)
{
    const double h[3] = {1.0, up ? 1.0 : 0.0, up ? 0.0 : -1.0};
    return adapt_move_h(c, s, h, r_n, a);
}

/* The uncertainty (N) of the force that starts the carriage moving up (up) or down: load and
 * breakaway of that direction, from the adaptation's covariance. */
static double breakaway_sd(const struct ctl_coef *c, const double p[3][3], bool up)
{
    double r = up ? breakaway_ratio(c, true) : breakaway_ratio(c, false);
    const double h[3] = {1.0, up ? r : 0.0, up ? 0.0 : -r};
    double v = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            v += h[i] * p[i][j] * h[j];
    return v > 0.0 ? sqrt(v) : 0.0;
}

/* The force the reference holds at rest beyond the model's load (the load estimate and the last
 * motion's friction, held): what a probe's move of the estimates shifts under it. */
static double rest_force(const struct ctl_state *s)
{
    double hold = s->last_dir > 0 ? s->fc_up_n : (s->last_dir < 0 ? -s->fc_down_n : 0.0);
    return s->load_n + hold;
}

/* The force (beyond the model's weight and span tensions) that starts the carriage moving up or
 * down, by the estimates. */
static double start_force(const struct ctl_coef *c, const struct ctl_state *s, bool up)
{
    double r = breakaway_ratio(c, up);
    return up ? s->load_n + r * s->fc_up_n : s->load_n - r * s->fc_down_n;
}

/* The breakaway probe. While the carriage is held by static friction the strip does not see the
 * pressure, so at rest the pressure can be walked up until the carriage just starts up (the
 * tension rises), then down until it just starts down (it falls): the forces that start the
 * carriage each way, load and breakaway together, measured where the model can only guess them.
 * A model that is off (spans, weight) or a friction that has changed then costs a bump of a few
 * lbf at rest instead of a jolt of a lbf of tension per N lbf of force error at the first motion.
 * The walk goes fast to 0.6 of the force predicted and slowly from there; going down it goes on
 * until the tension is back at its set-point (the up step leaves the strip stretched by the
 * carriage's jump, the down one, on its small friction, hardly at all). Each direction is probed
 * until it has been measured, while its force is uncertain (variance above half the prior's) and
 * its jump 2 (breakaway - Coulomb) / N is within probe_bump_max; asked to move, the probe hands
 * over to the pre-load at once. */
static void probe_start(const struct ctl_coef *c, struct ctl_state *s, bool up, bool record)
{
    double pred = start_force(c, s, up) - rest_force(s); /* as an offset from the rest level */
    double sd = breakaway_sd(c, s->adapt_p, up);
    s->probe = up ? PROBE_UP : PROBE_DOWN;
    s->probe_record = record;
    s->probe_cap_n = pred + (up ? 3.0 : -3.0) * sd;
    /* Up: slowly from 0.6 to 1.25 of the force predicted, fast elsewhere. Down: fast only back
     * to the rest level (the carriage stays held on the way), slowly below it: the force that
     * starts it down is small, and a jolt down cannot be taken back. */
    if (up) {
        s->probe_fast_to_n = pred > 0.0 ? 0.6 * pred : 0.0;
        s->probe_slow_to_n = pred > 0.0 ? 1.25 * pred : 0.0;
    } else {
        s->probe_fast_to_n = 0.0;
        s->probe_slow_to_n = -INFINITY;
    }
    s->probe_t_edge_n = s->t_filt_n;
    s->probe_moved = false;
}

static bool probe_wanted(const struct ctl_coef *c, const struct ctl_state *s, bool up)
{
    if (s->probe_tried[up ? 0 : 1])
        return false;
    double p0[3][3];
    adapt_prior(c, p0);
    double sd = breakaway_sd(c, s->adapt_p, up), sd0 = breakaway_sd(c, p0, up);
    double fc = up ? s->fc_up_n : s->fc_down_n;
    double jump = 2.0 * (breakaway_ratio(c, up) - 1.0) * fc / (double)c->model.n_spans;
    return sd * sd >= 0.5 * sd0 * sd0 && jump <= c->probe_bump_max_n;
}

/* A probe's move of the estimates, with the probe's offset taking up the change of the rest
 * level: the reference stays where it is (a step there would jolt the strip). */
static void probe_move(const struct ctl_coef *c, struct ctl_state *s, const double h[3], double r_n)
{
    double before = rest_force(s);
    adapt_move_h(c, s, h, r_n, PROBE_SHARE);
    /* (and the reference's smooth part steps by as much: its rate must not see it) */
    s->p_base_prev += (rest_force(s) - before) / c->model.a_cyl_m2;
    s->probe_off_n -= rest_force(s) - before;
    s->probe_cap_n -= rest_force(s) - before;
    s->probe_fast_to_n -= rest_force(s) - before;
    s->probe_slow_to_n -= rest_force(s) - before;
}

/* A walk that ends with the carriage still at rest has learned a bound: the force that starts
 * it this way is beyond the one reached. The estimates move out to it if they fell short. */
static void probe_bound(const struct ctl_coef *c, struct ctl_state *s, double p_now_pa)
{
    if ((s->probe != PROBE_UP && s->probe != PROBE_DOWN) || s->probe_moved || !s->probe_record ||
        s->p_ref_was_limited || s->pressure.saturated)
        return;
    bool up = s->probe == PROBE_UP;
    double r = breakaway_ratio(c, up);
    /* the force that reached the ram, from the pressure measured */
    const struct ctl_model *m = &c->model;
    double reached =
        p_now_pa * m->a_cyl_m2 - m->m_c_kg * m->g_mps2 - (double)m->n_spans * s->probe_t_edge_n;
    double short_n = reached - start_force(c, s, up);
    if (up ? short_n > 0.0 : short_n < 0.0) {
        const double h[3] = {1.0, up ? r : 0.0, up ? 0.0 : -r};
        probe_move(c, s, h, short_n);
    }
}

/* One step of the probe; returns the force (N) it adds to the reference now. */
static double probe_step(const struct ctl_coef *c, struct ctl_state *s, bool can, bool moving,
                         double p_now_pa)
{
    const struct ctl_model *m = &c->model;
    const double dt = c->dt_s;
    const double rate = c->probe_rate_pas * m->a_cyl_m2; /* N/s */
    /* The band: the setting, or five times the filtered tension's own noise if that is more (a
     * slow or noisy load cell); a probe whose band would pass the bump allowed is not run. */
    double interval = s->t_interval_s > dt ? s->t_interval_s : dt; /* between two readings */
    double band = 5.0 * sqrt(s->t_noise_var * interval / (2.0 * PROBE_FILTER_S));
    if (band < c->probe_band_n)
        band = c->probe_band_n;
    s->probe_rest_s = can ? s->probe_rest_s + dt : 0.0;
    if (!can) {
        /* Asked to move: the pre-load takes over at once (it goes to the same force the walk
         * was heading for). Anything else (the tension or the pressure lost, a reading late): the
         * walk ramps back out, and is tried again at the next rest. */
        if (moving || s->probe == PROBE_IDLE || s->probe == PROBE_DONE) {
            if (s->probe != PROBE_DONE)
                s->probe = PROBE_IDLE;
            s->probe_off_n = 0.0;
            return 0.0;
        }
        if (s->probe == PROBE_UP || s->probe == PROBE_DOWN) {
            s->probe_tried[s->probe == PROBE_UP ? 0 : 1] = s->probe_moved;
            s->probe = PROBE_BACK;
        }
    }
    switch (s->probe) {
    case PROBE_IDLE:
        if (s->probe_rest_s < c->probe_settle_s || band > c->probe_bump_max_n)
            break;
        if (probe_wanted(c, s, true)) {
            s->probe_tried[0] = true;
            probe_start(c, s, true, true);
        } else if (probe_wanted(c, s, false)) {
            s->probe_tried[1] = true;
            probe_start(c, s, false, true);
        }
        break;
    case PROBE_UP:
    case PROBE_DOWN: {
        bool up = s->probe == PROBE_UP;
        double sg = up ? 1.0 : -1.0;
        bool slow = s->probe_moved || (up ? s->probe_off_n >= s->probe_fast_to_n &&
                                                s->probe_off_n <= s->probe_slow_to_n
                                          : s->probe_off_n <= s->probe_fast_to_n);
        double ramp = slow ? rate : 4.0 * rate;
        s->probe_off_n += sg * ramp * dt;
        if (!s->probe_moved && sg * (s->t_filt_n - s->probe_t_edge_n) > band) {
            s->probe_moved = true;
            if (s->probe_record) {
                /* The carriage has started: the force on it now, less the filter's lag of the
                 * ramp, is the load and the breakaway of this direction. */
                double f = (p_now_pa - sg * ramp / m->a_cyl_m2 * PROBE_FILTER_S) * m->a_cyl_m2 -
                           m->m_c_kg * m->g_mps2 - (double)m->n_spans * s->probe_t_edge_n;
                double r = breakaway_ratio(c, up);
                const double h[3] = {1.0, up ? r : 0.0, up ? 0.0 : -r};
                probe_move(c, s, h, f - start_force(c, s, up));
            }
        }
        /* Moving, the walk goes on while the tension is short of its set-point this way (the
         * carriage sank at the start, or the last walk's jump is still in the strip). */
        bool short_of_ref =
            up ? s->t_filt_n < c->t_ref_n - 0.5 * band : s->t_filt_n > c->t_ref_n + 0.5 * band;
        if (s->probe_moved && !short_of_ref) {
            bool rec = up && probe_wanted(c, s, false);
            if (up && (rec || s->t_filt_n > c->t_ref_n + 0.5 * band)) {
                /* Down next: to measure it, or only to let the stretched strip go. */
                s->probe_tried[1] = s->probe_tried[1] || rec;
                probe_start(c, s, false, rec);
            } else {
                s->probe = PROBE_BACK;
            }
        } else if (sg * (s->probe_off_n - s->probe_cap_n) > 0.0) {
            if (!s->probe_moved)
                probe_bound(c, s, p_now_pa); /* nothing moved within three deviations */
            s->probe = PROBE_BACK;
        }
        break;
    }
    case PROBE_BACK: {
        double step = (s->probe_off_n < 0.0 ? 1.0 : 4.0) * rate * dt;
        if (fabs(s->probe_off_n) <= step) {
            s->probe_off_n = 0.0;
            s->probe = PROBE_IDLE;
            s->probe_rest_s = 0.0;
        } else {
            s->probe_off_n -= s->probe_off_n > 0.0 ? step : -step;
        }
        break;
    }
    case PROBE_DONE:
        break;
    }
    return s->probe_off_n;
}

/* The valve's speed against the model's. Its actual spool (which a proportional valve reports)
 * against the spool commanded: a first-order fit, d(spool)/dt = (command - spool) / tau, by least
 * squares with a memory, on the valve and, with the same commands, on the predictor's model of
 * it. A valve slower than its model (tau longer) leaves the pressure loop tuned for a speed it
 * does not have; rho = tau_model / tau_valve then scales the loop down with it (a faster valve
 * than the model keeps the model's tuning). Returns rho, 1 until the transients have said
 * enough. */
static double valve_id_step(const struct ctl_coef *c, struct ctl_state *s, double spool_actual,
                            double spool_model)
{
    struct ctl_valve_id *v = &s->vid;
    const double dt = c->dt_s;
    if (!isfinite(spool_actual) || !isfinite(spool_model) || !isfinite(v->u_hist[0])) {
        v->primed = false;
        return v->rho;
    }
    if (v->primed) {
        double lam = 1.0 - dt / VID_MEMORY_S;
        double d = spool_actual - v->y_last;
        double em = v->u_hist[0] - v->ym_last, dm = spool_model - v->ym_last;
        /* The spool read may answer a command some steps old (a fieldbus carries the command
         * out and the spool back a cycle each): the fit is made for each such delay, and the
         * one that explains the spool best counts. */
        v->syy = lam * v->syy + d * d;
        int best = -1;
        double best_res = INFINITY;
        for (int k = 0; k < VID_DELAYS; k++) {
            if (!isfinite(v->u_hist[k]))
                continue;
            double e = v->u_hist[k] - v->y_last;
            v->sxy[k] = lam * v->sxy[k] + d * e;
            v->sxx[k] = lam * v->sxx[k] + e * e;
            double res = v->sxx[k] > 0.0 ? v->syy - v->sxy[k] * v->sxy[k] / v->sxx[k] : INFINITY;
            if (res < best_res) {
                best_res = res;
                best = k;
            }
        }
        v->sxy_m = lam * v->sxy_m + dm * em;
        v->sxx_m = lam * v->sxx_m + em * em;
        if (best >= 0 && v->sxx[best] > VID_EXCITATION * VID_EXCITATION_S / dt &&
            v->sxy[best] > 0.0 && v->sxy_m > 0.0) {
            double a = v->sxy[best] / v->sxx[best], am = v->sxy_m / v->sxx_m; /* dt / tau */
            /* The first-order fit's ratio, to the 0.8th power, follows the bandwidth ratio, read
             * high by about VID_READS_FAST; the loop is best scaled a little above that ratio. */
            double rho = clampd(pow(a / am, 0.8) / VID_READS_FAST, VID_RHO_MIN, 1.0);
            v->rho = rho > 1.0 - VID_BAND ? 1.0 : rho;
        }
    }
    v->y_last = spool_actual;
    v->ym_last = spool_model;
    v->primed = true;
    return v->rho;
}

/* The probe's view of the tension: the reading filtered, how often a reading comes, and the
 * readings' noise at rest. */
static void tension_filter_step(const struct ctl_coef *c, struct ctl_state *s,
                                const struct ctl_in *in, bool at_rest)
{
    const double dt = c->dt_s;
    if (!in->t_ok || !isfinite(in->t_meas_n))
        return;
    if (!s->t_filt_primed)
        s->t_filt_n = in->t_meas_n;
    s->t_filt_primed = true;
    s->t_filt_n += dt / (PROBE_FILTER_S + dt) * (in->t_meas_n - s->t_filt_n);
    /* How often a reading comes, from its age (a held reading ages to the interval before the
     * next one): the filtered noise grows with the interval. A decaying maximum, over about a
     * second. */
    double interval = (isfinite(in->t_age_s) && in->t_age_s > 0.0 ? in->t_age_s : 0.0) + dt;
    s->t_interval_s = fmax(s->t_interval_s * (1.0 - dt), interval);
    /* The readings' noise at rest, from the change between two readings (twice the variance),
     * each change clipped at three deviations so that a step of the tension itself does not
     * count as noise. */
    if (at_rest && s->probe == PROBE_IDLE && in->t_meas_n != s->t_last_n) {
        double d = in->t_meas_n - s->t_last_n;
        double v = 0.5 * d * d, vmax = 9.0 * s->t_noise_var + 1e-6;
        if (!s->t_slow_primed) {
            s->t_noise_var = c->probe_band_n * c->probe_band_n;
            s->t_slow_primed = true;
        } else {
            s->t_noise_var += PROBE_NOISE_GAIN * ((v < vmax ? v : vmax) - s->t_noise_var);
        }
    }
    s->t_last_n = in->t_meas_n;
}

/* Adaptation: during steady motion the tension trim is what the model lacks; it is moved (not
 * copied: the integrator gives up what the estimates take, so the reference does not move) into
 * the estimates. Frozen while a loop or the valve is at a limit, and for a while after: the trim
 * then holds the limit's transient, not the plant. Returns the trim left. */
static double adapt_step(const struct ctl_coef *c, struct ctl_state *s, bool tension_on,
                         bool sat_tension, double v_hat, double trim_pa)
{
    const double dt = c->dt_s, a_cyl = c->model.a_cyl_m2;
    if (sat_tension || s->pressure.saturated || s->p_ref_was_limited)
        s->adapt_hold_s = c->adapt_hold_s;
    else if (s->adapt_hold_s > 0.0)
        s->adapt_hold_s -= dt;
    if (!(c->adapt && tension_on && s->adapt_hold_s <= 0.0 && fabs(v_hat) > c->adapt_v_min_mps &&
          fabs(s->a_hat) < c->adapt_a_max_mps2))
        return trim_pa;
    double applied = adapt_move(c, s, v_hat > 0.0, trim_pa * a_cyl, c->adapt_rate * dt) / a_cyl;
    s->tension.integ -= applied;
    s->tension.prev_out -= applied;
    return trim_pa - applied;
}

/* The valve's flow gain against the model's (times the oil's stiffness against the model's:
 * what the pressure loop's own gain goes with), from the reference model's fast transients: the
 * pre-load's step at the start of motion and the turn-round's swing. Over one, the valve's flow
 * dominates every other term, so the pressure change measured against the change the
 * predictor's model made is that gain's error. Only with a fresh reading (the window would need
 * the reading's instants otherwise). */
static void flow_gain_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                           bool on)
{
    const double dt = c->dt_s;
    bool fresh = !(in->p_age_s > 2.0 * dt);
    if (!on || (s->fg_on && !fresh)) {
        s->fg_on = false;
        return;
    }
    if (!s->fg_on) {
        if (fresh && fabs(s->dp_m) > FG_RATE_PAS) {
            s->fg_on = true;
            s->fg_t = 0.0;
            s->fg_p0 = in->p_meas_pa;
            s->fg_r0 = s->pred.r[s->pred.head];
        }
        return;
    }
    s->fg_t += dt;
    if (s->fg_t < FG_WINDOW_S)
        return;
    s->fg_on = false;
    double dpm = in->p_meas_pa - s->fg_p0, dpr = s->pred.r[s->pred.head] - s->fg_r0;
    double ratio = dpr != 0.0 ? dpm / dpr : 1.0;
    /* (a few per cent is the pipe's drop and the model's own detail, not the valve: an error
     * that small starts nothing, but refines a gain already moved) */
    if (fabs(dpm) > FG_MIN_PA && fabs(dpr) > FG_MIN_PA && dpm * dpr > 0.0 &&
        (fabs(ratio - 1.0) > FG_BAND || fabs(s->fg_gain - 1.0) > FG_BAND))
        s->fg_gain =
            clampd(s->fg_gain * (1.0 + FG_SHARE * (ratio - 1.0)), 1.0 / FG_GAIN_MAX, FG_GAIN_MAX);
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

/* The rest park. A carriage that has come to rest sits with the friction of its last motion;
 * stuck, any force inside its static band leaves the strip alone, so the pressure can be moved,
 * for free, to the middle of that band, from where the next motion, either way, is half the
 * band's slew away instead of all of it. Returns the force it adds to the hold. */
static double park_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                        bool at_rest, double v_hat)
{
    bool can = c->park && c->comp_friction && c->comp_breakaway && s->last_dir != 0 &&
               (s->probe == PROBE_IDLE || s->probe == PROBE_DONE) && in->enable;
    /* At rest, and asked for none: a carriage slowing to turn round passes through the rest
     * speed too, for longer than the settle time, but its reference only crosses zero. */
    bool still = at_rest && fabs(s->v_ref) < PARK_V_FRACTION * c->fr.v_smooth_mps;
    s->rest_s = still && can ? s->rest_s + c->dt_s : 0.0;
    double step = c->park_time_s > 0.0 ? c->dt_s / c->park_time_s : 1.0;
    if (s->rest_s > c->park_settle_s)
        s->park = fmin(1.0, s->park + step);
    else
        s->park = fmax(0.0, s->park - step);
    if (s->park <= 0.0)
        return 0.0;
    double hold = s->last_dir > 0 ? s->fc_up_n : -s->fc_down_n;
    double centre =
        0.5 * (breakaway_ratio(c, true) * s->fc_up_n - breakaway_ratio(c, false) * s->fc_down_n);
    double sg = tanh(v_hat / c->fr.v_smooth_mps), sr = tanh(s->v_ref / c->fr.v_smooth_mps);
    return s->park * (1.0 - fabs(sg)) * (1.0 - fabs(sr)) * (centre - hold);
}

/* The rates at which the valve can move the pressure, down and up (Pa/s), at the reference
 * model's pressure: its flow at full spool each way, less what the carriage's motion and the
 * leakage take, over the oil's compliance; the share ref_model_rate of that, so that the loop
 * keeps a margin. A model that asks for more leaves the pressure behind it the moment the spool
 * saturates, and only the loop's proportional action closes the gap. */
static void ref_model_rates(const struct ctl_coef *c, const struct ctl_state *s,
                            const struct ctl_in *in, double v_hat, double *lo, double *hi)
{
    const struct ctl_model *m = &c->model;
    double g = c->flow_gain_id ? s->fg_gain : 1.0;
    double x = in->x_ok ? in->x_c_m : c->x_ref_m;
    double q_up =
        ctl_valve_gain(m, s->p_m, true, g * m->k_q, DP_FLOOR_PA, 1.0) * c->pressure.out_max;
    double q_dn =
        ctl_valve_gain(m, s->p_m, false, g * m->k_q, DP_FLOOR_PA, 1.0) * -c->pressure.out_min;
    double q_other = m->a_cyl_m2 * 0.5 * v_hat + m->c_m * (s->p_m - m->p_r_pa);
    double k = c->ref_model_rate * m->beta_pa / ctl_oil_volume(m, x);
    double floor_q = 0.1 * (q_up < q_dn ? q_up : q_dn);
    *hi = k * fmax(q_up - q_other, floor_q);
    *lo = k * fmax(q_dn + q_other, floor_q);
}

/* The set-point a p/Q valve gets for the cylinder pressure p_sp_pa to follow. The valve holds its
 * own port's pressure, the cylinder sits behind the pipe's drop at the flow the path needs
 * (compression at the set-point's rate, the ram's displacement, the leakage), so the drop is
 * added. Its loop turns a pressure error into spool through its proportional gain, and its
 * derivative on the actual pressure opposes every rate: without a lead the pressure lags a
 * moving set-point by (kd + 1/K) / kp, K the hydraulic integrator's gain. The lead asks, through
 * the proportional gain, for the spool that compresses the oil at the rate (led by the spool's
 * lag) and for what the derivative takes away. Steady flows its integrator holds. *q_ff gets the
 * compression flow as a fraction of full flow at dp_ref. */
static double pq_setpoint(const struct ctl_coef *c, const struct ctl_state *s,
                          const struct ctl_in *in, double p_sp_pa, double v_hat, bool model_on,
                          double *q_ff)
{
    const struct ctl_model *m = &c->model;
    double x = in->x_ok ? in->x_c_m : c->x_ref_m;
    double rate = model_on ? s->dp_m : s->dp_base;
    double acc = model_on ? s->ddp_m : 0.0;
    double cv = ctl_oil_volume(m, x) / m->beta_pa;
    double q = cv * rate + m->a_cyl_m2 * 0.5 * v_hat + m->c_m * (p_sp_pa - m->p_r_pa);
    double p_set = p_sp_pa + m->pipe_r_lin * q + m->pipe_r_quad * q * fabs(q);
    double qc = cv * (rate + c->valve_lag_s * acc);
    *q_ff = qc / (m->k_q * sqrt(c->dp_ref_pa));
    if (m->pq_kp_per_pa > 0.0) {
        double u = ctl_valve_spool(m, qc, p_set, m->k_q, DP_FLOOR_PA, 1.0);
        p_set += (u + m->pq_kd_s_per_pa * rate) / m->pq_kp_per_pa;
    }
    return p_set;
}

/* On the first step the estimates start from the coefficients (ctl_init leaves them unset). */
static void estimates_start(const struct ctl_coef *c, struct ctl_state *s)
{
    if (s->fc_up_n < 0.0) {
        s->fc_up_n = c->fr.coulomb_up_n;
        s->fc_down_n = c->fr.coulomb_down_n;
        s->load_n = 0.0;
        adapt_prior(c, s->adapt_p);
    }
}

/* The motion estimate: the predicted carriage velocity (returned) and its filtered derivative. */
static double motion_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                          bool first, struct ctl_out *out)
{
    const double dt = c->dt_s;
    double v_hat = predict(c, s, in, c->strategy == CTL_STRATEGY_FULL && c->use_speed_ref);
    /* Disabled with the inputs not all there: no motion estimate, so none reaches the
     * compensation, the flow feedforward, or the integrators' tracking. Disabled with them there
     * (a hold), the estimate runs on: the compensation follows the motion, and so does the
     * tension trim's tracking value (the pressure now less the smooth part of the reference),
     * so the enable continues from the pressure there is. Zeroed, the estimate would step from 0
     * to the motion on the enable: its derivative would kick the acceleration term and the
     * reference jump by the friction's change, a bump in the tension at every return to RUN in
     * motion. */
    if (!in->enable && !in->motion_ok) {
        v_hat = 0.0;
        s->v_ref = 0.0;
    }
    if (first) {
        s->v_hat_prev = v_hat;
        s->a_hat = 0.0;
    }
    /* Filtered derivative (backward Euler of s / (1 + Tf s)). */
    s->a_hat = (c->accel_filter_s * s->a_hat + (v_hat - s->v_hat_prev)) / (c->accel_filter_s + dt);
    s->v_hat_prev = v_hat;
    out->v_hat_mps = v_hat;
    out->a_hat_mps2 = s->a_hat;
    return v_hat;
}

/* The paper's reference: the regulated pressure, plus the boost while the process runs faster
 * than the exit by the threshold. Returns it; *base gets its smooth part (all of it). */
static double paper_reference(const struct ctl_coef *c, struct ctl_state *s,
                              const struct ctl_in *in, struct ctl_out *out, double *base)
{
    bool boost = (in->v_p_mps - in->v_e_mps) >= c->boost_threshold_mps;
    out->p_comp_pa = boost ? c->boost_pa : 0.0;
    *base = c->p_ref_pa + out->p_comp_pa;
    out->mode = boost ? CTL_MODE_BOOST : CTL_MODE_PRESSURE;
    /* Keep the tension loop state coherent (not used by this strategy). */
    pid_step(&c->tension, &s->tension, c->dt_s, c->t_ref_n, in->t_meas_n, 0.0, false, 0.0);
    return *base;
}

/* The full strategy's compensation: friction and acceleration, the rest park, the breakaway
 * probe (out->p_comp_pa, f_fric_hat_n, p_probe_pa). */
static void compensation_step(const struct ctl_coef *c, struct ctl_state *s,
                              const struct ctl_in *in, double v_hat, bool tension_on, bool at_rest,
                              struct ctl_out *out)
{
    const struct ctl_model *m = &c->model;
    double ffr = 0.0;
    out->p_comp_pa =
        ctl_comp_force(c, s->fc_up_n, s->fc_down_n, v_hat, s->v_ref, s->last_dir, s->a_hat, &ffr) /
        m->a_cyl_m2;
    if ((in->enable || in->motion_ok) && fabs(v_hat) > 3.0 * c->fr.v_smooth_mps)
        s->last_dir = v_hat > 0.0 ? 1 : -1;
    out->f_fric_hat_n = ffr;
    out->p_comp_pa += park_step(c, s, in, at_rest, v_hat) / m->a_cyl_m2;
    tension_filter_step(c, s, in, at_rest);
    /* The tension readings fresh enough that the probe sees the carriage start before the ramp
     * has gone far past it. */
    bool can = c->probe && c->adapt && c->comp_friction && c->comp_breakaway && tension_on &&
               at_rest && s->t_filt_primed && in->p_ok && !in->p_ref_override &&
               in->t_age_s <= PROBE_MAX_AGE_S;
    out->p_probe_pa = probe_step(c, s, can, !at_rest, in->p_meas_pa) / m->a_cyl_m2;
}

/* The tension loop: the pressure trim from the tension error (out->sat_tension: limited). base
 * is the reference's smooth part, for the trim's tracking value. */
static double tension_loop(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                           bool tension_on, bool at_rest, double base, struct ctl_out *out)
{
    /* Tracking value when the tension loop is off: the trim that explains the pressure now
     * (bumpless on enable), or the trim held (load cell lost). */
    double track = in->enable || !in->p_ok ? s->tension.prev_out : in->p_meas_pa - base;
    /* A carriage held by static friction does not pass pressure changes on to the strip:
     * integrating a tension error then only winds the trim up for the next start. */
    struct pid_coef tc = c->tension;
    if (c->hold_at_rest && at_rest)
        tc.ki = 0.0;
    double trim =
        pid_step(&tc, &s->tension, c->dt_s, c->t_ref_n, in->t_meas_n, 0.0, tension_on, track);
    s->e_t_last = tension_on ? c->t_ref_n - in->t_meas_n : 0.0;
    out->sat_tension = s->tension.saturated;
    return trim;
}

/* The cascade's reference: the feedforward and the compensation (*base, its smooth part), the
 * tension loop's trim, less what the adaptation moves into the estimates, and the probe's
 * offset. Returns it. */
static double cascade_reference(const struct ctl_coef *c, struct ctl_state *s,
                                const struct ctl_in *in, double v_hat, struct ctl_out *out,
                                double *base)
{
    const bool full = c->strategy == CTL_STRATEGY_FULL;
    bool tension_on = in->enable && in->t_ok;
    bool at_rest = fabs(v_hat) < c->rest_v_mps && fabs(s->v_ref) < c->rest_v_mps;
    if (full)
        compensation_step(c, s, in, v_hat, tension_on, at_rest, out);
    /* (the probe's offset is not part of the reference's smooth part: the supervisor's
     * open-loop hold follows that part's rate, and a fault ends the probe) */
    *base = out->p_ff_pa + out->p_comp_pa;
    out->p_trim_pa = tension_loop(c, s, in, tension_on, at_rest, *base, out);
    if (full)
        out->p_trim_pa = adapt_step(c, s, tension_on, out->sat_tension, v_hat, out->p_trim_pa);
    out->mode = tension_on ? CTL_MODE_CASCADE : CTL_MODE_PRESSURE_ONLY;
    return *base + out->p_trim_pa + out->p_probe_pa;
}

/* The pressure reference: the strategy's (its smooth part in *base), or the supervisor's
 * override, within its limits (returned); and the estimates it was made with. */
static double reference_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                             double v_hat, struct ctl_out *out, double *base)
{
    const struct ctl_model *m = &c->model;
    const double n = (double)m->n_spans;
    out->p_ff_pa = (m->m_c_kg * m->g_mps2 + n * c->t_ref_n + s->load_n) / m->a_cyl_m2;
    out->p_comp_pa = 0.0;
    out->p_probe_pa = 0.0;
    out->p_trim_pa = 0.0;
    out->f_fric_hat_n = 0.0;
    out->sat_tension = false;
    out->q_ff = 0.0;
    double p_ref = c->strategy == CTL_STRATEGY_PAPER
                       ? paper_reference(c, s, in, out, base)
                       : cascade_reference(c, s, in, v_hat, out, base);
    if (in->p_ref_override)
        p_ref = in->p_ref_override_pa;
    out->fc_up_est_n = s->fc_up_n;
    out->fc_down_est_n = s->fc_down_n;
    out->load_est_n = s->load_n;
    double p_ref_lim = clampd(p_ref, c->p_ref_min_pa, c->p_ref_max_pa);
    out->p_ref_limited = p_ref_lim != p_ref;
    s->p_ref_was_limited = out->p_ref_limited;
    out->p_ref_pa = p_ref_lim;
    return p_ref_lim;
}

/* The rate of the smooth part of the reference, for the flow feedforward. */
static void base_rate_step(const struct ctl_coef *c, struct ctl_state *s, double base, bool first,
                           struct ctl_out *out)
{
    const double dt = c->dt_s;
    if (first)
        s->p_base_prev = base;
    double raw_rate = (base - s->p_base_prev) / dt;
    s->p_base_prev = base;
    s->dp_base = (BASE_RATE_FILTER_S * s->dp_base + dt * raw_rate) / (BASE_RATE_FILTER_S + dt);
    out->dp_base_pas = s->dp_base;
}

/* Reference model: p_m'' = w^2 (p_ref - p_m) - 2 w p_m' (critically damped), integrated
 * semi-implicitly. Off, or disabled, it follows the measured pressure (bumpless). Returns the
 * pressure the loop is asked for now. */
static double reference_model_step(const struct ctl_coef *c, struct ctl_state *s,
                                   const struct ctl_in *in, double p_ref_lim, double v_hat,
                                   bool first, bool model_on)
{
    const double dt = c->dt_s;
    if (!model_on)
        return p_ref_lim;
    if (first || !in->enable) {
        s->p_m = in->enable ? p_ref_lim : in->p_meas_pa;
        s->dp_m = 0.0;
        s->ddp_m = 0.0;
    } else {
        double w = 2.0 * M_PI * c->ref_model_hz * s->vid.rho;
        s->ddp_m = w * w * (p_ref_lim - s->p_m) - 2.0 * w * s->dp_m;
        double dp = s->dp_m + dt * s->ddp_m;
        if (c->ref_model_rate > 0.0) {
            double lo, hi;
            ref_model_rates(c, s, in, v_hat, &lo, &hi);
            dp = clampd(dp, -lo, hi);
            s->ddp_m = (dp - s->dp_m) / dt;
        }
        s->dp_m = dp;
        s->p_m += dt * s->dp_m;
    }
    return s->p_m;
}

/* The valve closes the loop on its own transducer: it gets the set-point (the reference model's,
 * which it can follow) and the full flow the limit allows. */
static void pq_output(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                      double p_sp, double v_hat, bool model_on, struct ctl_out *out)
{
    s->pred.on = false;
    s->vid.primed = false;
    s->e_p_last = in->enable && in->p_ok ? p_sp - in->p_meas_pa : 0.0;
    out->p_fb_pa = in->p_meas_pa;
    out->q_dist_m3ps = 0.0;
    out->flow_gain = 1.0;
    out->valve_speed = 1.0;
    out->q_ff = 0.0;
    /* The valve reports its actual spool: at its flow limit, the pressure is not what was
     * asked, and the adaptation must not learn from the tension that follows. */
    out->sat_pressure = in->enable && isfinite(in->spool_track) &&
                        fabs(in->spool_track) >= PQ_SAT_SHARE * c->pressure.out_max;
    s->pressure.saturated = out->sat_pressure;
    out->spool_cmd = c->pressure.out_max;
    if (c->strategy == CTL_STRATEGY_FULL && c->flow_ff)
        out->p_set_pa = pq_setpoint(c, s, in, p_sp, v_hat, model_on, &out->q_ff);
    if (!in->enable) {
        /* Not under control yet, or held: the valve keeps the pressure there is. */
        out->p_set_pa = in->p_meas_pa;
        out->mode = CTL_MODE_OFF;
    }
}

/* The pressure the loop closes on (returned): predicted to now from an old reading, or the
 * reading; with the valve's speed (*rho) and flow gain (*g) against the model's as identified,
 * and *pred_on whether the predictor runs. */
static double pressure_feedback(const struct ctl_coef *c, struct ctl_state *s,
                                const struct ctl_in *in, double x, bool model_on, double *rho,
                                double *g, bool *pred_on, struct ctl_out *out)
{
    const struct ctl_model *m = &c->model;
    const bool full = c->strategy == CTL_STRATEGY_FULL;
    /* The valve's speed against its model's: the loop, the reference model, the feedforward's
     * lead and the predictor's spool follow it. */
    *rho = 1.0;
    if (full && c->valve_id && in->enable)
        *rho = valve_id_step(c, s, in->spool_track, s->pred.on ? s->pred.x_s : NAN);
    else
        s->vid.primed = false;
    out->valve_speed = *rho;
    *pred_on = full && c->predict && in->enable && in->p_ok;
    double p_fb = in->p_meas_pa;
    if (*pred_on) {
        if (!s->pred.on)
            pred_reset(&s->pred, in->p_meas_pa, in->spool_track);
        double age = isfinite(in->p_age_s) ? in->p_age_s + m->p_latency_s : m->p_latency_s;
        p_fb = pred_feedback(c, &s->pred, in->p_meas_pa, age, x);
    } else {
        s->pred.on = false;
    }
    out->p_fb_pa = p_fb;
    out->q_dist_m3ps = s->pred.q_dist;
    *g = full && c->flow_gain_id ? s->fg_gain : 1.0;
    flow_gain_step(c, s, in, full && c->flow_gain_id && *pred_on && model_on);
    out->flow_gain = *g;
    return p_fb;
}

/* The pressure loop's gains at carriage position x for a valve of speed rho against its model's:
 * scaled down with a slower valve, and in the full strategy scheduled with the oil volume. */
static struct pid_coef pressure_gains(const struct ctl_coef *c, struct ctl_state *s, double x,
                                      double rho)
{
    struct pid_coef pc = c->pressure;
    s->k_sched_last = 1.0;
    if (rho != 1.0) {
        pc.kp *= rho;
        pc.ki *= rho * rho;
        pc.kd *= rho;
    }
    if (c->strategy == CTL_STRATEGY_FULL && c->sched) {
        double k = ctl_gain_schedule(c, x);
        pc.kp *= k;
        pc.ki *= k;
        pc.kd *= k;
        s->k_sched_last = k;
    }
    return pc;
}

/* The pressure loop and the valve. Its gains are stated at x_ref and dp_ref; in the full
 * strategy they are scheduled with the oil volume and its output is a flow (fraction of the
 * full-spool flow at dp_ref), turned into a spool position through the square-root law. */
static void pressure_loop(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
                          double p_sp, double v_hat, bool model_on, struct ctl_out *out)
{
    const struct ctl_model *m = &c->model;
    const bool full = c->strategy == CTL_STRATEGY_FULL;
    double x = in->x_ok ? in->x_c_m : c->x_ref_m;
    double rho, g;
    bool pred_on;
    double p_fb = pressure_feedback(c, s, in, x, model_on, &rho, &g, &pred_on, out);
    struct pid_coef pc = pressure_gains(c, s, x, rho);
    double r_up = 1.0, r_dn = 1.0;
    bool lin = full && c->lin;
    if (lin) {
        /* the valve passes g times the model's flow: a spool that much shorter does */
        r_up = ctl_valve_gain(m, p_fb, true, g, DP_FLOOR_PA, c->dp_ref_pa);
        r_dn = ctl_valve_gain(m, p_fb, false, g, DP_FLOOR_PA, c->dp_ref_pa);
        pc.out_max = c->pressure.out_max * r_up; /* the most flow the valve can pass each way */
        pc.out_min = c->pressure.out_min * r_dn;
    }
    double ff = 0.0;
    if (full && c->flow_ff) {
        /* The flow that makes the pressure follow: compression at the reference's rate (the
         * model's, led by the valve's lag, or the raw reference's), the carriage's
         * displacement, and the leakage. */
        double rate = model_on ? s->dp_m + c->valve_lag_s / s->vid.rho * s->ddp_m : s->dp_base;
        double q = ctl_oil_volume(m, x) / m->beta_pa * rate +
                   (lin ? g : 1.0) * (m->a_cyl_m2 * 0.5 * v_hat + m->c_m * (p_fb - m->p_r_pa));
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
    double u = pid_step(&pc, &s->pressure, c->dt_s, p_sp, p_fb, ff, p_on,
                        in->enable && s->pressure.primed ? s->pressure.prev_out : track_q);
    if (lin)
        u = ctl_valve_spool(m, u, p_fb, g, DP_FLOOR_PA, c->dp_ref_pa);
    out->spool_cmd = clampd(u, c->pressure.out_min, c->pressure.out_max);
    if (pred_on)
        pred_advance(c, &s->pred, out->spool_cmd, p_fb, v_hat, x, g, 1.0);
    for (int k = VID_DELAYS - 1; k > 0; k--)
        s->vid.u_hist[k] = s->vid.u_hist[k - 1];
    s->vid.u_hist[0] = out->spool_cmd;
    out->sat_pressure = s->pressure.saturated;
    if (!in->enable)
        out->mode = CTL_MODE_OFF;
}

void ctl_step(const struct ctl_coef *c, struct ctl_state *s, const struct ctl_in *in,
              struct ctl_out *out)
{
    estimates_start(c, s);
    bool first = !s->primed;
    double v_hat = motion_step(c, s, in, first, out);
    double base;
    double p_ref_lim = reference_step(c, s, in, v_hat, out, &base);
    base_rate_step(c, s, base, first, out);
    /* Primed on the first enabled tick: disabled ticks (the inputs not all there yet) leave no
     * motion estimate or direction behind them. */
    s->primed = s->primed || in->enable;
    bool model_on = c->strategy == CTL_STRATEGY_FULL && c->ref_model;
    out->p_set_pa = reference_model_step(c, s, in, p_ref_lim, v_hat, first, model_on);
    if (c->pq)
        pq_output(c, s, in, out->p_set_pa, v_hat, model_on, out);
    else
        pressure_loop(c, s, in, out->p_set_pa, v_hat, model_on, out);
}
