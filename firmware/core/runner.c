/* runner.c - see runner.h. */
#include "runner.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

void runner_init(struct runner *r, struct hal *h, const struct ctl_coef *coef,
                 const struct runner_limits *lim, runner_hook_fn hook, void *user)
{
    r->hal = h;
    r->coef = coef;
    ctl_init(&r->st);
    r->lim = *lim;
    r->period_ns = (uint64_t)llround(coef->dt_s * 1e9);
    r->next_ns = 0;
    r->ticks = 0;
    r->enabled = true;
    r->started = false;
    r->ran = false;
    r->hook = hook;
    r->user = user;
    r->write_errors = 0;
    r->timing = (struct runner_timing){0};
    memset(&r->stats, 0, sizeof r->stats);
    r->keep_stats = true;
    r->last_wake_ns = 0;
    r->sup = NULL;
}

void runner_set_supervisor(struct runner *r, struct supervisor *s)
{
    r->sup = s;
}

void rt_figure_add(struct rt_figure *f, uint64_t ns)
{
    if (f->n == 0 || ns < f->min_ns)
        f->min_ns = ns;
    if (ns > f->max_ns)
        f->max_ns = ns;
    f->sum_ns += (double)ns;
    f->n++;
    uint64_t us = ns / 1000;
    f->hist[us < RT_HIST_US ? us : RT_HIST_US]++;
}

double rt_figure_quantile(const struct rt_figure *f, double q)
{
    if (f->n == 0)
        return 0.0;
    double want = q * (double)f->n;
    unsigned long acc = 0;
    for (int i = 0; i <= RT_HIST_US; i++) {
        acc += f->hist[i];
        if ((double)acc >= want)
            return i < RT_HIST_US ? (i + 1) * 1000.0 : (double)f->max_ns;
    }
    return (double)f->max_ns;
}

/* What the controller gets of a reading: its value, or NaN when the device gave none (no data
 * yet, a bad or failed value, no device): a backend's placeholder must not pass for a
 * measurement, or a loop primed on it while disabled starts with a kick (a derivative across
 * the step from 0 to the first real reading). */
static double value_of(const struct hal_sample *s)
{
    return s->status == HAL_OK ? s->value : NAN;
}

static bool fresh(const struct hal_sample *s, uint64_t now_ns, double max_age_s)
{
    if (s->status != HAL_OK || !isfinite(s->value))
        return false;
    if (s->t_ns > now_ns)
        return true; /* a clock step in the device's favour is not staleness */
    return (double)(now_ns - s->t_ns) * 1e-9 <= max_age_s;
}

/* The cycle's deadline, on the period's grid from the first cycle's start; a late cycle is an
 * overrun, counted, and too many in a row or one too late latch the loop's timing fault. */
static inline void schedule(struct runner *r, uint64_t before)
{
    if (r->ticks == 0) {
        r->next_ns = before;
    } else {
        r->next_ns += r->period_ns;
        struct runner_timing *tm = &r->timing;
        if (before > r->next_ns) {
            /* Late: start now, on the grid's latest deadline, with no burst to catch up. */
            uint64_t late = before - r->next_ns;
            uint64_t skip = late / r->period_ns;
            r->next_ns += skip * r->period_ns;
            tm->overruns++;
            tm->skipped += (unsigned long)skip;
            tm->consecutive++;
            if (late > tm->max_late_ns)
                tm->max_late_ns = late;
            if (!tm->fault && r->lim.overrun_fault_count > 0 &&
                tm->consecutive >= (unsigned long)r->lim.overrun_fault_count) {
                tm->fault = true;
                tm->fault_reason = "consecutive overruns";
            }
            if (!tm->fault && r->lim.overrun_fault_periods > 0.0 &&
                (double)late >= r->lim.overrun_fault_periods * (double)r->period_ns) {
                tm->fault = true;
                tm->fault_reason = "cycle too late";
            }
        } else {
            tm->consecutive = 0;
        }
    }
}

/* What the devices gave this cycle, each read once. */
struct tick_reads {
    struct hal_sample tc, pc, xc, spool;
    struct hal_line_speeds sp;
};

static inline void read_devices(const struct runner *r, struct hal *h, struct tick_reads *d)
{
    h->load_cell.ops->read(h->load_cell.be, &d->tc);
    h->pressure.ops->read(h->pressure.be, &d->pc);
    if (r->coef->pq && h->valve.ops->read_pressure) {
        /* A valve that closes the pressure loop reports the pressure it closes it on: that is
         * the loop's, and the pressure transmitter a monitor beside it. */
        struct hal_sample vp;
        h->valve.ops->read_pressure(h->valve.be, &vp);
        if (vp.status != HAL_ABSENT)
            d->pc = vp;
    }
    h->position.ops->read(h->position.be, &d->xc);
    h->speeds.ops->read(h->speeds.be, &d->sp);
    h->valve.ops->read_actual(h->valve.be, &d->spool);
}

/* The controller's inputs from the readings: values, freshness, ages, and whether the loops
 * may start and run. */
static inline void judge_inputs(struct runner *r, const struct tick_reads *d, uint64_t now,
                                struct runner_record *rec)
{
    const struct hal_sample *tc = &d->tc, *pc = &d->pc, *xc = &d->xc, *spool = &d->spool;
    const struct hal_line_speeds *sp = &d->sp;
    rec->tick = r->ticks;
    rec->t_ns = now;
    rec->in.t_meas_n = value_of(tc);
    rec->in.t_ok = fresh(tc, now, r->lim.max_age_load_cell_s);
    rec->in.t_age_s =
        tc->status == HAL_OK && now >= tc->t_ns ? (double)(now - tc->t_ns) * 1e-9 : 0.0;
    rec->in.p_meas_pa = value_of(pc);
    rec->in.p_ok = fresh(pc, now, r->lim.max_age_pressure_s);
    rec->in.p_age_s =
        pc->status == HAL_OK && now >= pc->t_ns ? (double)(now - pc->t_ns) * 1e-9 : 0.0;
    rec->in.v_p_mps = value_of(&sp->v_p);
    rec->in.v_e_mps = value_of(&sp->v_e);
    rec->in.v_p_ref_mps = value_of(&sp->v_p_ref);
    rec->in.v_e_ref_mps = value_of(&sp->v_e_ref);
    rec->in.v_ref_ok = fresh(&sp->v_e_ref, now, r->lim.max_age_speed_s) &&
                       fresh(&sp->v_p_ref, now, r->lim.max_age_speed_s);
    /* The loops start once every input that has a device and the valve (a CAN valve reports no
     * data before its enable sequence is through) have been there together: over a fieldbus
     * they arrive one by one, and a controller started on half of them starts on a wrong
     * motion estimate. Then they run while the line speeds are there and the valve is under
     * control. */
    if (!r->started) {
        const double a = r->lim.max_age_speed_s;
        bool ref_ok = (sp->v_p_ref.status == HAL_ABSENT || fresh(&sp->v_p_ref, now, a)) &&
                      (sp->v_e_ref.status == HAL_ABSENT || fresh(&sp->v_e_ref, now, a));
        bool t_ok = tc->status == HAL_ABSENT || rec->in.t_ok;
        bool x_ok = xc->status == HAL_ABSENT || fresh(xc, now, 1.0);
        r->started = ref_ok && t_ok && x_ok && rec->in.p_ok && spool->status == HAL_OK;
    }
    /* The motion estimate's inputs: there once started and while the line speeds are fresh. */
    rec->in.motion_ok = r->started && fresh(&sp->v_p, now, r->lim.max_age_speed_s) &&
                        fresh(&sp->v_e, now, r->lim.max_age_speed_s);
    rec->in.enable =
        r->enabled && rec->in.motion_ok && (r->sup || !r->timing.fault) && spool->status == HAL_OK;
    /* While disabled the loops follow the valve's spool, to take over from it bumplessly; but
     * before their first start the spool is the amplifier's fail-safe centre, not an operating
     * point, and they start from the model instead (NAN: the feedforward of the leakage and the
     * motion). Started from the centre, the pressure sags until the integrator winds up, and
     * the carriage can settle into its stiction band with the tension low until the next roll
     * change moves it. */
    rec->in.spool_track = spool->status == HAL_OK && r->ran ? spool->value : NAN;
    rec->x_c_meas_m = value_of(xc);
    rec->x_c_ok = fresh(xc, now, 1.0);
    rec->in.x_c_m = value_of(xc);
    rec->in.x_ok = rec->x_c_ok;
}

/* The control step's output to the valve, through the supervisor where there is one. */
static inline void write_valve(struct runner *r, struct hal *h, struct runner_record *rec)
{
    if (r->coef->pq) {
        /* The valve closes the pressure loop: a set-point and a flow limit. With no pressure
         * known yet the set-point is NaN, and the valve keeps what it has (it is still written:
         * a fieldbus valve's master ticks on the write). */
        double p_set = rec->out.p_set_pa, q = rec->out.spool_cmd;
        if (r->sup)
            sup_after_pq(r->sup, &rec->in, &rec->out, &p_set, &q);
        rec->out.p_set_pa = p_set;
        rec->out.spool_cmd = q;
        if (!h->valve.ops->write_pq || h->valve.ops->write_pq(h->valve.be, p_set, q) != 0)
            r->write_errors++;
    } else {
        if (r->sup)
            rec->out.spool_cmd = sup_after(r->sup, &rec->in, &rec->out);
        if (h->valve.ops->write(h->valve.be, rec->out.spool_cmd) != 0)
            r->write_errors++;
    }
}

int runner_tick(struct runner *r)
{
    struct hal *h = r->hal;
    uint64_t before = h->clock.ops->now_ns(h->clock.be);
    schedule(r, before);
    if (h->clock.ops->wait_until(h->clock.be, r->next_ns) != 0)
        return -1;
    uint64_t now = h->clock.ops->now_ns(h->clock.be);
    if (r->keep_stats) {
        rt_figure_add(&r->stats.latency, now > r->next_ns ? now - r->next_ns : 0);
        if (r->ticks > 0)
            rt_figure_add(&r->stats.period, now - r->last_wake_ns);
    }
    r->last_wake_ns = now;

    struct tick_reads d;
    read_devices(r, h, &d);
    struct runner_record rec;
    judge_inputs(r, &d, now, &rec);

    rec.in.p_ref_override = false;
    rec.in.p_ref_override_pa = 0.0;
    rec.sup_state = -1;
    if (r->sup) {
        sup_before(r->sup, now, &d.tc, &d.pc, &d.spool, r->timing.fault, r->started, &rec.in);
        rec.sup_state = r->sup->state;
    }
    ctl_step(r->coef, &r->st, &rec.in, &rec.out);
    r->ran = r->ran || rec.in.enable;
    write_valve(r, h, &rec);
    if (r->hook)
        r->hook(r->user, &rec);
    if (r->keep_stats) {
        uint64_t end = h->clock.ops->now_ns(h->clock.be);
        rt_figure_add(&r->stats.exec, end > now ? end - now : 0);
    }
    r->ticks++;
    return 0;
}
