/* supervisor.c - see supervisor.h. */
#include "supervisor.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "units.h"

static const char *const state_names[] = {"INIT", "STANDBY", "RUN", "FAULT"};
static const char *const fault_names[SUPF_COUNT] = {
    "load_cell.stale", "load_cell.nan", "load_cell.range", "load_cell.rate", "load_cell.frozen",
    "pressure.stale",  "pressure.nan",  "pressure.range",  "pressure.rate",  "pressure.frozen",
    "valve",           "overrun",       "shutdown"};

const char *sup_state_name(int state)
{
    return state >= 0 && state <= SUP_FAULT ? state_names[state] : "?";
}

const char *sup_fault_name(int fault)
{
    return fault >= 0 && fault < SUPF_COUNT ? fault_names[fault] : "?";
}

static bool is_load_cell(int f)
{
    return f <= SUPF_LOAD_CELL_FROZEN;
}

static bool is_pressure(int f)
{
    return f >= SUPF_PRESSURE_STALE && f <= SUPF_PRESSURE_FROZEN;
}

/* The safe state a fault asks for; -1: none (the load cell's degraded mode). */
static int safe_of(const struct supervisor *s, int f)
{
    if (is_load_cell(f))
        return s->cfg.on_load_cell == SUP_LC_DEGRADE
                   ? -1
                   : (s->cfg.on_load_cell == SUP_LC_RAMP ? SUP_SAFE_RAMP : SUP_SAFE_DISABLE);
    if (is_pressure(f))
        return s->cfg.on_pressure;
    if (f == SUPF_VALVE)
        return SUP_SAFE_DISABLE;
    if (f == SUPF_SHUTDOWN)
        return SUP_SAFE_RAMP;
    return s->cfg.on_overrun;
}

const char *sup_reaction_name(int k)
{
    static const char *const safe_names[] = {"hold the pressure", "ramp to the safe pressure",
                                             "disable the valve"};
    return k < 0 || k > SUP_SAFE_DISABLE ? "pressure-only regulation (alarm)" : safe_names[k];
}

const char *sup_fault_reaction(const struct supervisor *s, int fault)
{
    return sup_reaction_name(safe_of(s, fault));
}

static void push_from(struct supervisor *s, uint64_t t, int kind, int code, double value,
                      const char *source)
{
    unsigned h = atomic_load_explicit(&s->ev_head, memory_order_relaxed);
    unsigned t0 = atomic_load_explicit(&s->ev_tail, memory_order_acquire);
    if (h - t0 >= SUP_RING) {
        atomic_fetch_add_explicit(&s->ev_lost, 1, memory_order_relaxed);
        return;
    }
    /* The reaction is taken now, in the loop: the logger thread must not read the configuration,
     * which the loop changes (a live set), and it is this moment's reaction that applies. */
    int reaction = kind == SUPE_RAISE ? safe_of(s, code) : -1;
    struct sup_event *e = &s->ev[h % SUP_RING];
    e->t_ns = t;
    e->kind = kind;
    e->code = code;
    e->value = value;
    e->reaction = reaction;
    size_t k = 0;
    if (source)
        for (; k < SUP_SOURCE_MAX - 1 && source[k]; k++)
            e->source[k] = source[k];
    e->source[k] = '\0';
    atomic_store_explicit(&s->ev_head, h + 1, memory_order_release);
}

static void push(struct supervisor *s, uint64_t t, int kind, int code, double value)
{
    push_from(s, t, kind, code, value, NULL);
}

void sup_note(struct supervisor *s, uint64_t t_ns, int kind, int code, double value)
{
    push(s, t_ns, kind, code, value);
}

void sup_note_from(struct supervisor *s, uint64_t t_ns, int kind, int code, double value,
                   const char *source)
{
    push_from(s, t_ns, kind, code, value, source);
}

bool sup_next_event(struct supervisor *s, struct sup_event *out)
{
    unsigned t = atomic_load_explicit(&s->ev_tail, memory_order_relaxed);
    unsigned h = atomic_load_explicit(&s->ev_head, memory_order_acquire);
    if (t == h)
        return false;
    *out = s->ev[t % SUP_RING];
    atomic_store_explicit(&s->ev_tail, t + 1, memory_order_release);
    return true;
}

int sup_event_format(const struct sup_event *e, char *buf, unsigned len)
{
    double t = (double)e->t_ns * 1e-9;
    switch (e->kind) {
    case SUPE_RAISE:
        return snprintf(buf, len, "%.3f FAULT %s (value %g)", t, sup_fault_name(e->code), e->value);
    case SUPE_CLEAR:
        return snprintf(buf, len, "%.3f CLEAR %s", t, sup_fault_name(e->code));
    case SUPE_STATE:
        return snprintf(buf, len, "%.3f STATE %s", t, sup_state_name(e->code));
    case SUPE_ACK:
        return snprintf(buf, len, "%.3f ACK", t);
    case SUPE_MODE:
        return snprintf(buf, len, "%.3f MODE %s requested", t, e->code ? "run" : "standby");
    case SUPE_SET:
        return snprintf(buf, len, "%.3f SET parameter %d = %g (SI)", t, e->code, e->value);
    }
    return snprintf(buf, len, "%.3f ?", t);
}

void sup_init(struct supervisor *s, const struct sup_cfg *cfg, const struct ctl_model *m)
{
    memset(s, 0, sizeof *s);
    s->cfg = *cfg;
    s->model = *m;
    s->state = SUP_INIT;
    s->want_run = cfg->auto_run;
    s->p_good_pa = NAN;
    s->p_hold_pa = NAN;
    s->p_ref_last_pa = NAN;
    atomic_init(&s->ev_head, 0);
    atomic_init(&s->ev_tail, 0);
    atomic_init(&s->ev_lost, 0);
    atomic_init(&s->req_ack, false);
    atomic_init(&s->req_mode, -1);
    atomic_init(&s->req_shutdown, false);
}

void sup_ack(struct supervisor *s)
{
    atomic_store(&s->req_ack, true);
}

void sup_mode(struct supervisor *s, bool run)
{
    atomic_store(&s->req_mode, run ? 1 : 0);
}

void sup_shutdown(struct supervisor *s)
{
    atomic_store(&s->req_shutdown, true);
}

bool sup_safe_reached(const struct supervisor *s)
{
    if (s->state != SUP_FAULT)
        return false;
    if (s->safe == SUP_SAFE_DISABLE)
        return true;
    if (s->safe == SUP_SAFE_RAMP)
        return s->p_hold_pa == s->cfg.safe_pressure_pa && isfinite(s->p_good_pa) &&
               fabs(s->p_good_pa - s->cfg.safe_pressure_pa) < 10.0 * PSI;
    return false;
}

static void set_state(struct supervisor *s, uint64_t now, int st)
{
    if (s->state != st) {
        s->state = st;
        push(s, now, SUPE_STATE, st, NAN);
    }
}

static void condition(struct supervisor *s, uint64_t now, int f, bool on, double value)
{
    if (on && !s->active[f]) {
        s->active[f] = true;
        if (!s->latched[f]) {
            s->latched[f] = true;
            s->n_latched++;
            s->raised_ns[f] = now;
            push(s, now, SUPE_RAISE, f, value);
        }
    } else if (!on && s->active[f]) {
        s->active[f] = false;
    }
}

/* The plausibility of one signal (k: 0 load cell, 1 pressure); base: its first fault code. */
static void judge(struct supervisor *s, uint64_t now, int k, int base,
                  const struct sup_signal_limits *lim, const struct hal_sample *x,
                  double spool_step)
{
    struct sup_track *t = &s->trk[k];
    bool have_value = x->status == HAL_OK;
    bool nan = have_value && !isfinite(x->value);
    condition(s, now, base + 1, nan, x->value);
    bool stale = !have_value || x->t_ns > now ? !have_value
                                              : (double)(now - x->t_ns) * 1e-9 > lim->max_age_s;
    if (!have_value && x->status == HAL_NO_DATA && !t->have)
        stale = false; /* nothing received yet: INIT's business, not a fault */
    /* A stale fault's value is the reading's age (the last fresh one's, if none now). */
    double age = have_value && x->t_ns <= now  ? (double)(now - x->t_ns) * 1e-9
                 : t->have && t->last_t <= now ? (double)(now - t->last_t) * 1e-9
                                               : NAN;
    condition(s, now, base + 0, stale, age);
    if (!have_value || nan)
        return;
    condition(s, now, base + 2, x->value < lim->min || x->value > lim->max, x->value);
    if (t->have && x->t_ns != t->last_t) {
        double dt = (double)(x->t_ns - t->last_t) * 1e-9;
        bool fast =
            lim->rate_max > 0.0 && dt > 0.0 && fabs(x->value - t->last) / dt > lim->rate_max;
        condition(s, now, base + 3, fast, x->value);
    }
    if (!t->have || x->value != t->last) {
        t->changed_ns = now;
        t->spool_travel = 0.0;
    } else {
        t->spool_travel += spool_step;
    }
    bool frozen = t->have && (double)(now - t->changed_ns) * 1e-9 >= s->cfg.frozen_s &&
                  t->spool_travel >= s->cfg.frozen_spool;
    condition(s, now, base + 4, frozen, x->value);
    t->last = x->value;
    t->last_t = x->t_ns;
    t->have = true;
}

void sup_before(struct supervisor *s, uint64_t now, const struct hal_sample *lc,
                const struct hal_sample *pc, const struct hal_sample *spool, bool overrun_fault,
                bool started, struct ctl_in *in)
{
    /* Operator requests, at the tick boundary. */
    /* A plain load first: the exchange, a locked instruction, only when there is a request. */
    int m = atomic_load_explicit(&s->req_mode, memory_order_relaxed) >= 0
                ? atomic_exchange(&s->req_mode, -1)
                : -1;
    if (m >= 0) {
        s->want_run = m == 1;
        push(s, now, SUPE_MODE, m, NAN);
    }
    bool ack = atomic_load_explicit(&s->req_ack, memory_order_relaxed) &&
               atomic_exchange(&s->req_ack, false);

    double step = 0.0;
    if (spool->status == HAL_OK && isfinite(spool->value)) {
        if (s->spool_have)
            step = fabs(spool->value - s->spool_prev);
        s->spool_prev = spool->value;
        s->spool_have = true;
    }
    if (lc->status != HAL_ABSENT)
        judge(s, now, 0, SUPF_LOAD_CELL_STALE, &s->cfg.load_cell, lc, step);
    judge(s, now, 1, SUPF_PRESSURE_STALE, &s->cfg.pressure, pc, step);
    condition(s, now, SUPF_VALVE, spool->status == HAL_FAULT, NAN);
    condition(s, now, SUPF_OVERRUN, overrun_fault, NAN);
    condition(s, now, SUPF_SHUTDOWN, atomic_load(&s->req_shutdown), NAN);

    if (ack) {
        push(s, now, SUPE_ACK, 0, NAN);
        for (int f = 0; f < SUPF_COUNT; f++)
            if (s->latched[f] && !s->active[f]) {
                s->latched[f] = false;
                s->n_latched--;
                push(s, now, SUPE_CLEAR, f, NAN);
            }
    }

    bool lc_bad = false, p_bad = false;
    int safe = -1;
    for (int f = 0; f < SUPF_COUNT && s->n_latched > 0; f++) {
        if (!s->latched[f])
            continue;
        lc_bad |= is_load_cell(f);
        p_bad |= is_pressure(f);
        int k = safe_of(s, f);
        if (k > safe)
            safe = k; /* the strictest: hold < ramp < disable */
    }
    if (p_bad && safe == SUP_SAFE_RAMP)
        safe = SUP_SAFE_DISABLE; /* ramping needs the pressure */
    s->t_hold_ok = in->t_ok && !lc_bad && isfinite(in->t_meas_n);
    s->t_hold_n = in->t_meas_n;
    bool p_now_good = in->p_ok && !p_bad;
    if (p_now_good)
        s->p_good_pa = in->p_meas_pa;

    if (safe >= 0) {
        if (s->state != SUP_FAULT) {
            /* Hold or ramp from the reference of the moment (or the last good pressure). */
            s->p_hold_pa = isfinite(s->p_ref_last_pa) ? s->p_ref_last_pa : s->p_good_pa;
            hold_reset(&s->hold);
            set_state(s, now, SUP_FAULT);
        }
        s->safe = safe;
    } else if (s->state == SUP_FAULT) {
        set_state(s, now, SUP_STANDBY);
    } else if (s->state == SUP_INIT && started) {
        set_state(s, now, SUP_STANDBY);
    }
    if (s->state == SUP_STANDBY && s->want_run)
        set_state(s, now, SUP_RUN);
    else if (s->state == SUP_RUN && !s->want_run)
        set_state(s, now, SUP_STANDBY);

    if (lc_bad)
        in->t_ok = false; /* degraded: pressure-only, the compensation still on */
    if (p_bad)
        in->p_ok = false;
    in->p_ref_override = false;
    switch (s->state) {
    case SUP_INIT:
        in->enable = false;
        break;
    case SUP_STANDBY:
        in->t_ok = false; /* pressure regulation at the feedforward */
        break;
    case SUP_RUN:
        break;
    case SUP_FAULT:
        in->t_ok = false;
        if (s->safe == SUP_SAFE_DISABLE || !p_now_good)
            in->enable = false;
        else {
            in->p_ref_override = true;
            in->p_ref_override_pa = s->p_hold_pa;
        }
        break;
    }
}

/* The hold law's coefficients, from the configuration of the moment (a live set changes it). */
static void hold_coef_of(const struct supervisor *s, struct hold_coef *c)
{
    c->dt_s = s->cfg.dt_s;
    c->model = s->model;
    c->trim_hz = s->cfg.hold_trim_hz;
    c->t_ref_n = s->cfg.t_ref_n;
    c->rest_v_mps = s->cfg.rest_v_mps;
    c->failsafe_spool = s->cfg.failsafe_spool;
}

/* The hold law's inputs: the last good pressure (or, with none, the reference held), the load
 * cell as this tick judged it, and the line's motion from the controller's inputs. */
static void hold_in_of(const struct supervisor *s, const struct ctl_in *in, double dp_base_pas,
                       struct hold_in *h)
{
    h->p_pa = isfinite(s->p_good_pa) ? s->p_good_pa : s->p_hold_pa;
    h->t_meas_n = s->t_hold_n;
    h->t_ok = s->t_hold_ok;
    h->x_c_m = in->x_c_m;
    h->x_ok = in->x_ok;
    h->v_p_ref_mps = in->v_p_ref_mps;
    h->v_e_ref_mps = in->v_e_ref_mps;
    h->v_ref_ok = in->v_ref_ok;
    h->dp_base_pas = dp_base_pas;
}

double sup_hold_spool(const struct supervisor *s, const struct ctl_in *in)
{
    struct hold_coef c;
    struct hold_in h;
    hold_coef_of(s, &c);
    hold_in_of(s, in, NAN, &h);
    return hold_spool(&c, &s->hold, &h);
}

/* In FAULT with ramp, the next tick's reference: one step nearer the safe pressure. */
static void ramp_step(struct supervisor *s, const struct ctl_in *in)
{
    if (s->safe != SUP_SAFE_RAMP || !in->p_ref_override)
        return;
    double step = s->cfg.ramp_rate_pas * s->cfg.dt_s;
    double d = s->cfg.safe_pressure_pa - s->p_hold_pa;
    s->p_hold_pa += fabs(d) <= step ? d : (d > 0 ? step : -step);
}

void sup_after_pq(struct supervisor *s, const struct ctl_in *in, const struct ctl_out *out,
                  double *p_set_pa, double *q_limit)
{
    if (s->state != SUP_FAULT) {
        s->p_ref_last_pa = out->p_ref_pa;
        return;
    }
    ramp_step(s, in);
    if (s->safe == SUP_SAFE_DISABLE) {
        /* No flow either way: the valve's spool closed, the oil held. */
        *p_set_pa = isfinite(s->p_hold_pa) ? s->p_hold_pa : out->p_set_pa;
        *q_limit = 0.0;
        return;
    }
    if (!in->p_ref_override) {
        /* The controller's pressure reading is lost, the valve's own transducer is not: it holds
         * the pressure itself, no open-loop spool needed. */
        *p_set_pa = s->p_hold_pa;
        return;
    }
    /* Hold or ramp: the reference the control law made of the override. */
}

double sup_after(struct supervisor *s, const struct ctl_in *in, const struct ctl_out *out)
{
    if (s->state != SUP_FAULT) {
        s->p_ref_last_pa = out->p_ref_pa;
        return out->spool_cmd;
    }
    ramp_step(s, in);
    if (s->safe == SUP_SAFE_DISABLE)
        return s->cfg.failsafe_spool;
    if (!in->p_ref_override) {
        /* Hold without a good pressure: the hold law, open loop on the spool. */
        struct hold_coef c;
        struct hold_in h;
        struct hold_out o;
        hold_coef_of(s, &c);
        hold_in_of(s, in, out->dp_base_pas, &h);
        hold_step(&c, &s->hold, &h, &o);
        return o.spool_cmd;
    }
    return out->spool_cmd;
}
