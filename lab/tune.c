/* tune.c - see tune.h. */
#include "tune.h"
#include "units.h"

#include <errno.h>
#include <math.h>
#include <string.h>

#include "ctl.h"
#include "fsutil.h"
#include "hal_sim.h"
#include "pid.h"
#include "profile.h"

#define DISCARD_CYCLES 2
#define MEASURE_CYCLES 6

void tune_opts_default(struct tune_opts *o)
{
    o->relay_spool = 0.03;
    o->hyst_pa = 1.5 * PSI;
    o->max_dev_pa = 60.0 * PSI;
    o->relay_pa = 8.0 * PSI;
    o->hyst_t_n = 4.0 * LBF;
    o->phase_margin_deg = 60.0;
    o->t_max_s = 20.0;
    o->x_top_m = 0.0;
}

double tune_model_overshoot(double k, double tau_s, double kp, double ki)
{
    /* Euler at tau/200 with the delay as a ring of past commands. */
    enum { N = 200 };
    double ring[N];
    for (int i = 0; i < N; i++)
        ring[i] = 0.0;
    double dt = tau_s / N, y = 0.0, integ = 0.0, ymax = 0.0;
    double t_end = 60.0 * tau_s + (ki > 0.0 ? 20.0 * kp / ki : 0.0);
    long steps = (long)(t_end / dt);
    for (long i = 0; i < steps; i++) {
        double e = 1.0 - y;
        integ += ki * e * dt;
        double u = kp * e + integ;
        int slot = (int)(i % N);
        double u_delayed = ring[slot];
        ring[slot] = u;
        y += k * u_delayed * dt;
        if (y > ymax)
            ymax = y;
    }
    return ymax > 1.0 ? 100.0 * (ymax - 1.0) : 0.0;
}

/* One loop period on the HAL clock, and what the sensors say then. */
struct snap {
    double p, x, t, v_p, v_e, v_p_ref, v_e_ref, spool;
    double p_age_s; /* how old the pressure reading is */
    bool p_ok, x_ok, t_ok, v_ok, v_ref_ok, spool_ok;
};

static int tick(struct hal *h, uint64_t *next, uint64_t period_ns, struct snap *s)
{
    *next += period_ns;
    if (h->clock.ops->wait_until(h->clock.be, *next) != 0)
        return -1;
    struct hal_sample p, x, t, sp;
    struct hal_line_speeds ls;
    h->pressure.ops->read(h->pressure.be, &p);
    h->position.ops->read(h->position.be, &x);
    h->load_cell.ops->read(h->load_cell.be, &t);
    h->speeds.ops->read(h->speeds.be, &ls);
    h->valve.ops->read_actual(h->valve.be, &sp);
    s->p = p.value;
    s->p_ok = p.status == HAL_OK;
    uint64_t now = h->clock.ops->now_ns(h->clock.be);
    s->p_age_s = s->p_ok && now >= p.t_ns ? (double)(now - p.t_ns) * 1e-9 : 0.0;
    s->x = x.value;
    s->x_ok = x.status == HAL_OK;
    s->t = t.value;
    s->t_ok = t.status == HAL_OK;
    s->v_p = ls.v_p.value;
    s->v_e = ls.v_e.value;
    s->v_ok = ls.v_p.status == HAL_OK && ls.v_e.status == HAL_OK;
    s->v_p_ref = ls.v_p_ref.value;
    s->v_e_ref = ls.v_e_ref.value;
    s->v_ref_ok = ls.v_p_ref.status == HAL_OK && ls.v_e_ref.status == HAL_OK;
    s->spool_ok = sp.status == HAL_OK;
    s->spool = s->spool_ok ? sp.value : 0.0;
    return 0;
}

/* The relay cycle: upward switches of the relay mark the periods; the measured variable's
 * extremes between them the amplitude. */
struct cycle {
    double t_switch[DISCARD_CYCLES + MEASURE_CYCLES + 2];
    int n_switch;
    double ymin, ymax, amp_sum;
    int n_amp;
};

static void cycle_sample(struct cycle *c, double y)
{
    if (y < c->ymin)
        c->ymin = y;
    if (y > c->ymax)
        c->ymax = y;
}

static bool cycle_switch_up(struct cycle *c, double t)
{
    if (c->n_switch > 0 && c->n_switch > DISCARD_CYCLES) {
        c->amp_sum += 0.5 * (c->ymax - c->ymin);
        c->n_amp++;
    }
    if (c->n_switch < (int)(sizeof c->t_switch / sizeof c->t_switch[0]))
        c->t_switch[c->n_switch++] = t;
    c->ymin = INFINITY;
    c->ymax = -INFINITY;
    return c->n_switch >= DISCARD_CYCLES + MEASURE_CYCLES + 1;
}

static double cycle_period(const struct cycle *c)
{
    int a = DISCARD_CYCLES, b = c->n_switch - 1;
    return (c->t_switch[b] - c->t_switch[a]) / (b - a);
}

int tune_pressure(struct hal *h, double period_s, const struct accum_config *cfg,
                  const struct tune_opts *o, struct tune_result *r, char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    uint64_t period_ns = (uint64_t)llround(period_s * 1e9);
    uint64_t next = h->clock.ops->now_ns(h->clock.be);
    struct snap s;
    if (tick(h, &next, period_ns, &s) != 0)
        goto clock;
    const double margin = 0.5 * INCH;
    if (!s.x_ok || !s.p_ok) {
        snprintf(err, errlen, "tune: refused: the position and pressure must be readable");
        return -1;
    }
    if (s.x < margin || s.x > cfg->plant.travel_m - margin) {
        snprintf(err, errlen,
                 "tune: refused: the carriage is at an end stop (x_c = %.2f in; needs %.1f .. %.1f "
                 "in)",
                 s.x / INCH, margin / INCH, (cfg->plant.travel_m - margin) / INCH);
        return -1;
    }
    if (s.p < cfg->ctl.p_ref_min_pa || s.p > cfg->ctl.p_ref_max_pa) {
        snprintf(err, errlen,
                 "tune: refused: the pressure %.1f psi is outside p_ref_min .. p_ref_max = %.0f .. "
                 "%.0f psi",
                 s.p / PSI, cfg->ctl.p_ref_min_pa / PSI, cfg->ctl.p_ref_max_pa / PSI);
        return -1;
    }
    /* Hold the spool where it is and take the pressure it holds. */
    double u0 = s.spool, p0 = 0.0;
    int n0 = (int)(0.2 / period_s);
    for (int i = 0; i < n0; i++) {
        h->valve.ops->write(h->valve.be, u0);
        if (tick(h, &next, period_ns, &s) != 0)
            goto clock;
        p0 += s.p / n0;
    }
    r->p0_pa = p0;
    r->x_c_m = s.x;
    r->u0 = u0;
    struct cycle c = {.ymin = INFINITY, .ymax = -INFINITY};
    double u = u0 + o->relay_spool;
    long n_max = (long)(o->t_max_s / period_s);
    bool done = false;
    /* The full strategy closes its pressure loop on the pressure predicted to now, not on the
     * reading: the relay measures that loop, so it switches on the same prediction (else a late
     * transmitter's dead time is measured, and detuned for, though the loop never sees it). */
    static struct ctl_pred pred;
    bool predict = cfg->ctl.strategy == CTL_STRATEGY_FULL && cfg->ctl.predict;
    if (predict)
        ctl_pred_start(&pred, s.p, u0);
    for (long i = 0; i < n_max && !done; i++) {
        h->valve.ops->write(h->valve.be, u);
        if (predict)
            ctl_pred_step(&cfg->ctl, &pred, u, s.p, 0.0, s.x);
        if (tick(h, &next, period_ns, &s) != 0)
            goto clock;
        if (predict)
            s.p = ctl_pred_now(&cfg->ctl, &pred, s.p, s.p_age_s, s.x);
        if (fabs(s.p - p0) > o->max_dev_pa) {
            h->valve.ops->write(h->valve.be, u0);
            snprintf(err, errlen,
                     "tune: aborted: the pressure moved %.1f psi from %.1f psi (limit %.0f psi); "
                     "lower the relay amplitude",
                     (s.p - p0) / PSI, p0 / PSI, o->max_dev_pa / PSI);
            return -1;
        }
        cycle_sample(&c, s.p);
        double e = p0 - s.p;
        if (e > o->hyst_pa && u < u0) {
            u = u0 + o->relay_spool;
            done = cycle_switch_up(&c, (double)i * period_s);
        } else if (e < -o->hyst_pa && u > u0) {
            u = u0 - o->relay_spool;
        }
    }
    h->valve.ops->write(h->valve.be, u0);
    if (!done) {
        snprintf(err, errlen, "tune: no steady relay cycle within %.0f s (%d switches)", o->t_max_s,
                 c.n_switch);
        return -1;
    }
    r->tu_s = cycle_period(&c);
    r->amp_pa = c.amp_sum / c.n_amp;
    r->cycles = c.n_amp;
    if (r->amp_pa <= o->hyst_pa) {
        snprintf(err, errlen, "tune: the cycle (%.2f psi) is inside the hysteresis (%.2f psi)",
                 r->amp_pa / PSI, o->hyst_pa / PSI);
        return -1;
    }
    r->ku = 4.0 * o->relay_spool / (M_PI * sqrt(r->amp_pa * r->amp_pa - o->hyst_pa * o->hyst_pa));
    r->tau_s = r->tu_s / 4.0;
    r->k_model = M_PI / (2.0 * r->ku * r->tau_s);
    /* PI: the crossover where the phase margin is the one asked for, the integral corner a
     * decade below (it costs atan(0.1) of phase). */
    double pm = o->phase_margin_deg * M_PI / 180.0;
    double wc = (0.5 * M_PI - pm - atan(0.1)) / r->tau_s;
    if (wc <= 0.0) {
        snprintf(err, errlen, "tune: a phase margin of %.0f deg cannot be had",
                 o->phase_margin_deg);
        return -1;
    }
    r->kp = wc / r->k_model;
    r->ki = r->kp * wc / 10.0;
    r->overshoot_pct = tune_model_overshoot(r->k_model, r->tau_s, r->kp, r->ki);
    /* As the full strategy states them: its loop sees flow (the square root divided out, at the
     * valve's reference drop) and scales its gains with the oil volume from pid.x_ref. */
    const struct ctl_coef *cc = &cfg->ctl;
    double r_up = sqrt((cc->model.p_s_pa - p0) / cc->dp_ref_pa);
    double r_dn = sqrt((p0 - cc->model.p_r_pa) / cc->dp_ref_pa);
    double lin = 0.5 * (r_up + r_dn);
    double sched = ctl_gain_schedule(cc, r->x_c_m);
    r->kp_ref = r->kp * lin / sched;
    r->ki_ref = r->ki * lin / sched;
    return 0;
clock:
    snprintf(err, errlen, "tune: the HAL clock failed");
    return -1;
}

int tune_cascade_strategy(const struct accum_config *cfg)
{
    return cfg->ctl.strategy == CTL_STRATEGY_PID ? CTL_STRATEGY_PID : CTL_STRATEGY_FULL;
}

/* One tick of the cascade's own pressure loop regulating set_pa: the controller with its
 * pressure reference overridden, so everything between the tension trim and the valve is in the
 * loop the relay measures (in the full strategy the reference model, the scheduling, the
 * linearisation and the flow feedforward; in pid the bare PI). */
static double cascade_pressure_step(const struct ctl_coef *cc, struct ctl_state *st,
                                    const struct snap *s, double set_pa)
{
    struct ctl_in in = {
        .t_meas_n = s->t,
        .t_ok = s->t_ok,
        .p_meas_pa = s->p,
        .p_ok = s->p_ok,
        .p_age_s = s->p_age_s,
        .x_c_m = s->x,
        .x_ok = s->x_ok,
        .v_p_mps = s->v_p,
        .v_e_mps = s->v_e,
        .v_p_ref_mps = s->v_p_ref,
        .v_e_ref_mps = s->v_e_ref,
        .v_ref_ok = s->v_ref_ok,
        .enable = true,
        .motion_ok = s->v_ok,
        .p_ref_override = true,
        .p_ref_override_pa = set_pa,
        .spool_track = s->spool_ok ? s->spool : NAN,
    };
    struct ctl_out out;
    ctl_step(cc, st, &in, &out);
    return out.spool_cmd;
}

static int clock_failed(char *err, size_t errlen)
{
    snprintf(err, errlen, "tune: the HAL clock failed");
    return -1;
}

/* The tension relay's experiment: the HAL on its loop period, the latest sample, and the
 * cascade's pressure loop the relay drives, around the pressure and the tension it started at. */
struct tension_run {
    struct hal *h;
    double period_s;
    uint64_t period_ns, next;
    struct snap s;
    struct ctl_coef cc;
    struct ctl_state st;
    double p_base, t0, x_t_start;
};

/* What the relay's cycles gave: the window with the largest amplitude (the smallest ultimate
 * gain), and whether the stroke asked for was covered. */
struct tension_cycles {
    double best_amp, best_per;
    int n_cyc;
    bool done;
};

/* The carriage moving steadily and the load cell readable, then the cascade's pressure loop
 * closed on the pressure there for 0.5 s, the tension averaged over it. 0, or -1 with the
 * message in err. */
static int tension_start(struct tension_run *t, const struct accum_config *cfg,
                         struct tune_result *r, char *err, size_t errlen)
{
    struct hal *h = t->h;
    t->period_ns = (uint64_t)llround(t->period_s * 1e9);
    t->next = h->clock.ops->now_ns(h->clock.be);
    if (tick(h, &t->next, t->period_ns, &t->s) != 0)
        return clock_failed(err, errlen);
    double v_hat = (t->s.v_p - t->s.v_e) / cfg->ctl.model.n_spans;
    if (fabs(v_hat) < 0.3 * INCH) {
        snprintf(err, errlen,
                 "tune: refused: the tension loop is tuned with the carriage moving steadily (now "
                 "%.2f in/s; needs 0.3 in/s or more): at rest the strip does not see the pressure",
                 v_hat / INCH);
        return -1;
    }
    if (!t->s.t_ok) {
        snprintf(err, errlen, "tune: refused: the load cell must be readable");
        return -1;
    }
    /* The pressure loop the tension trim will drive: the cascade's, on the pressure gains just
     * found (as written for pid.*). A bare PI is a faster loop than the full strategy's, whose
     * reference model alone costs 90 degrees at its own frequency: the relay would measure a
     * loop the cascade does not have, and its gains would make the roll change ring. */
    t->cc = cfg->ctl;
    t->cc.strategy = tune_cascade_strategy(cfg);
    t->cc.pressure.kp = r->kp_ref;
    t->cc.pressure.ki = r->ki_ref;
    t->cc.pressure.kd = 0.0;
    r->strategy_t = t->cc.strategy;
    ctl_init(&t->st);
    t->p_base = t->s.p;
    t->t0 = 0.0;
    t->x_t_start = t->s.x;
    int n0 = (int)(0.5 / t->period_s);
    for (int i = 0; i < n0; i++) {
        h->valve.ops->write(h->valve.be, cascade_pressure_step(&t->cc, &t->st, &t->s, t->p_base));
        if (tick(h, &t->next, t->period_ns, &t->s) != 0)
            return clock_failed(err, errlen);
        t->t0 += t->s.t / n0;
    }
    return 0;
}

/* The relay runs while the carriage rises through the stroke asked for (o->x_top_m): the strip
 * makes the carriage a lightly damped spring-mass whose frequency falls as the spans lengthen,
 * and near the top it comes down to the loop's own crossing. Every window of MEASURE_CYCLES
 * cycles gives an ultimate gain; the smallest counts (the least stable place on the stroke):
 * gains measured near the bottom alone would ring at the top of the roll change. 0, or -1 with
 * the message in err. */
static int tension_relay(struct tension_run *t, const struct tune_opts *o, struct tune_result *r,
                         struct tension_cycles *c, char *err, size_t errlen)
{
    struct hal *h = t->h;
    const double period_s = t->period_s, p_base = t->p_base, t0 = t->t0;
    enum { W = MEASURE_CYCLES };
    double amp_w[W], per_w[W];
    int n_cyc = 0, n_switch = 0;
    double t_last_up = 0.0, ymin = INFINITY, ymax = -INFINITY;
    double best_amp = -1.0, best_per = 0.0;
    double sp = p_base + o->relay_pa;
    long n_max = (long)(o->t_max_s / period_s);
    bool done = false;
    for (long i = 0; i < n_max && !done; i++) {
        h->valve.ops->write(h->valve.be, cascade_pressure_step(&t->cc, &t->st, &t->s, sp));
        if (tick(h, &t->next, t->period_ns, &t->s) != 0)
            return clock_failed(err, errlen);
        const struct snap *s = &t->s;
        if (fabs(s->t - t0) > 300.0 * LBF || fabs(s->p - p_base) > o->max_dev_pa) {
            snprintf(err, errlen,
                     "tune: aborted: tension %.0f lbf or pressure %.0f psi left its "
                     "band",
                     s->t / LBF, s->p / PSI);
            return -1;
        }
        if (s->t < ymin)
            ymin = s->t;
        if (s->t > ymax)
            ymax = s->t;
        double e = t0 - s->t;
        if (e > o->hyst_t_n && sp < p_base) {
            sp = p_base + o->relay_pa;
            double t_now = (double)i * period_s;
            if (n_switch > DISCARD_CYCLES) {
                amp_w[n_cyc % W] = 0.5 * (ymax - ymin);
                per_w[n_cyc % W] = t_now - t_last_up;
                n_cyc++;
                if (n_cyc >= W) {
                    double amp = 0.0, per = 0.0;
                    for (int k = 0; k < W; k++) {
                        amp += amp_w[k] / W;
                        per += per_w[k] / W;
                    }
                    if (amp > best_amp) {
                        best_amp = amp;
                        best_per = per;
                        r->x_t_m = s->x;
                    }
                    done = !(o->x_top_m > 0.0) || s->x >= o->x_top_m;
                }
            }
            n_switch++;
            t_last_up = t_now;
            ymin = INFINITY;
            ymax = -INFINITY;
        } else if (e < -o->hyst_t_n && sp > p_base) {
            sp = p_base - o->relay_pa;
        }
    }
    *c = (struct tension_cycles){
        .best_amp = best_amp, .best_per = best_per, .n_cyc = n_cyc, .done = done};
    return 0;
}

int tune_tension(struct hal *h, double period_s, const struct accum_config *cfg,
                 const struct tune_opts *o, struct tune_result *r, char *err, size_t errlen)
{
    struct tension_run t = {.h = h, .period_s = period_s};
    struct tension_cycles c;
    if (tension_start(&t, cfg, r, err, errlen) != 0 ||
        tension_relay(&t, o, r, &c, err, errlen) != 0)
        return -1;
    if (!c.done) {
        if (o->x_top_m > 0.0)
            snprintf(err, errlen,
                     "tune: no steady tension relay cycle up to x_c = %.1f in within %.0f s (%d "
                     "cycles; the carriage reached %.1f in)",
                     o->x_top_m / INCH, o->t_max_s, c.n_cyc, t.s.x / INCH);
        else
            snprintf(err, errlen, "tune: no steady tension relay cycle within %.0f s", o->t_max_s);
        return -1;
    }
    r->tu_t_s = c.best_per;
    r->amp_t_n = c.best_amp;
    r->x_t_start_m = t.x_t_start;
    r->x_t_end_m = t.s.x;
    if (r->amp_t_n <= o->hyst_t_n) {
        snprintf(err, errlen, "tune: the tension cycle is inside the hysteresis");
        return -1;
    }
    r->ku_t =
        4.0 * o->relay_pa / (M_PI * sqrt(r->amp_t_n * r->amp_t_n - o->hyst_t_n * o->hyst_t_n));
    r->kp_t = r->ku_t / 3.2; /* Tyreus-Luyben */
    r->ki_t = r->kp_t / (2.2 * r->tu_t_s);
    r->tension_done = true;
    return 0;
}

void tune_print(const struct tune_result *r, FILE *out)
{
    fprintf(out, "pressure loop (relay at %.1f psi, carriage at %.1f in, spool %.4f):\n",
            r->p0_pa / PSI, r->x_c_m / INCH, r->u0);
    fprintf(out,
            "  ultimate gain Ku  %.5g 1/psi, period Tu %.1f ms, cycle +- %.2f psi (%d cycles)\n",
            r->ku * PSI, r->tu_s * 1e3, r->amp_pa / PSI, r->cycles);
    fprintf(out, "  model: integrator %.0f psi/s per unit spool behind %.1f ms\n", r->k_model / PSI,
            r->tau_s * 1e3);
    fprintf(out, "  suggested PI here:          kp %.5g 1/psi, ki %.5g 1/(psi*s)\n", r->kp * PSI,
            r->ki * PSI);
    fprintf(out, "  as pid.* (full strategy):   kp %.5g 1/psi, ki %.5g 1/(psi*s)\n",
            r->kp_ref * PSI, r->ki_ref * PSI);
    fprintf(out, "  promised step overshoot     %.1f %%\n", r->overshoot_pct);
    if (r->tension_done) {
        fprintf(out,
                "tension loop (relay on the pressure set-point through the %s strategy's "
                "pressure loop, carriage moving):\n",
                ctl_strategy_name(r->strategy_t));
        fprintf(out, "  relay over x_c = %.1f .. %.1f in; smallest Ku at x_c = %.1f in\n",
                r->x_t_start_m / INCH, r->x_t_end_m / INCH, r->x_t_m / INCH);
        fprintf(out, "  ultimate gain Ku  %.4g psi/lbf, period Tu %.1f ms, cycle +- %.1f lbf\n",
                r->ku_t * LBF / PSI, r->tu_t_s * 1e3, r->amp_t_n / LBF);
        fprintf(out, "  suggested PI (Tyreus-Luyben): kp %.4g psi/lbf, ki %.4g psi/(lbf*s)\n",
                r->kp_t * LBF / PSI, r->ki_t * LBF / PSI);
    }
}

int tune_write_config(const struct tune_result *r, const char *path, char *err, size_t errlen)
{
    struct outfile out;
    FILE *f = outfile_create(&out, path, err, errlen);
    if (!f)
        return -1;
    fprintf(f,
            "; gains suggested by accumctl tune (relay: Ku %.5g 1/psi, Tu %.1f ms; promised "
            "overshoot %.1f %%)\n[pid]\nkp = %.6g\nki = %.6g\n",
            r->ku * PSI, r->tu_s * 1e3, r->overshoot_pct, r->kp_ref * PSI, r->ki_ref * PSI);
    if (r->tension_done)
        fprintf(f, "[tension]\nkp = %.6g\nki = %.6g\n", r->kp_t * LBF / PSI, r->ki_t * LBF / PSI);
    return outfile_close(&out, err, errlen);
}

/* tune_sim's failure to set up from its configuration. */
static int refused(struct tune_result *r)
{
    r->refused = true;
    return -1;
}

int tune_sim(const struct accum_config *cfg, bool tension, struct tune_result *r, char *err,
             size_t errlen)
{
    memset(r, 0, sizeof *r);
    /* The line at rest for the pressure loop, then the exit slowed so the carriage rises
     * steadily for the tension loop, up through the stroke the roll change uses (the top of its
     * rise, short of the top stop). */
    struct profile pr;
    struct tune_opts o;
    tune_opts_default(&o);
    if (profile_roll_change(&cfg->rc, cfg->plant.n_spans, &pr, err, errlen) != 0)
        return refused(r);
    o.x_top_m = cfg->sim.x_start_m + profile_max_rise(&pr, cfg->plant.n_spans);
    if (o.x_top_m > cfg->plant.travel_m - INCH)
        o.x_top_m = cfg->plant.travel_m - INCH;
    const double t_hold_s = 12.0;            /* the pressure held until the rise is steady */
    const double t_relay_s = t_hold_s + 0.5; /* then tune_tension's own 0.5 s */
    const double t_rise_from_s = 5.0;        /* the exit slows over 4..6 s */
    double v_rise = cfg->sim.step_slowdown_mps / cfg->plant.n_spans;
    double t_end_s = t_rise_from_s + (o.x_top_m - cfg->sim.x_start_m) / v_rise + 30.0;
    if (t_end_s < 120.0)
        t_end_s = 120.0;
    if (profile_slow_exit(cfg->rc.v_process_mps, cfg->sim.step_slowdown_mps, 4.0, 2.0, t_end_s, &pr,
                          err, errlen) != 0)
        return refused(r);
    double p0 = (cfg->plant.m_c_kg * cfg->plant.g_mps2 + cfg->plant.n_spans * cfg->ctl.t_ref_n) /
                cfg->plant.a_cyl_m2;
    struct hal_sim *hs =
        hal_sim_create(&cfg->plant, &pr, &cfg->hal, cfg->sim.x_start_m, p0, err, errlen);
    if (!hs)
        return refused(r);
    struct hal h;
    hal_sim_bind(hs, &h);
    int rc = 0;
    if (tune_pressure(&h, cfg->loop_period_s, cfg, &o, r, err, errlen) != 0) {
        rc = -1;
    } else if (tension) {
        /* Hold the pressure with the new gains until the carriage rises steadily. */
        struct pid_coef pc = {
            .kp = r->kp, .ki = r->ki, .out_min = -1.0, .out_max = 1.0, .t_track_s = 0.05};
        struct pid_state ps;
        pid_reset(&ps);
        uint64_t next = h.clock.ops->now_ns(h.clock.be);
        uint64_t period = (uint64_t)llround(cfg->loop_period_s * 1e9);
        uint64_t until = (uint64_t)llround(t_hold_s * 1e9);
        struct hal_sample p, sp;
        h.valve.ops->read_actual(h.valve.be, &sp);
        double u = sp.value;
        while (next < until) {
            next += period;
            h.clock.ops->wait_until(h.clock.be, next);
            h.pressure.ops->read(h.pressure.be, &p);
            u = pid_step(&pc, &ps, cfg->loop_period_s, r->p0_pa, p.value, 0.0, true, u);
            h.valve.ops->write(h.valve.be, u);
        }
        o.t_max_s = t_end_s - t_relay_s;
        if (tune_tension(&h, cfg->loop_period_s, cfg, &o, r, err, errlen) != 0)
            rc = -1;
    }
    hal_sim_destroy(hs);
    return rc;
}
