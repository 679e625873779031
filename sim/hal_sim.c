/* hal_sim.c - see hal_sim.h. */
#include "hal_sim.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "rng.h"

#define MAX_LATENCY_TICKS 100000

enum { CH_LOADCELL, CH_PRESSURE, CH_POSITION, CH_VP, CH_VE, CH_COUNT };

struct channel {
    struct sensor_model m;
    struct rng rng;
    double *ring; /* true values of the last latency_ticks + 1 ticks */
    uint64_t *ring_t;
    int ring_len;
    int head; /* index of the newest value */
    int latency_ticks;
    int period_ticks; /* ticks between samples */
    int countdown;    /* ticks to the next sample */
    struct hal_sample held;
};

struct hal_sim {
    struct plant_params pp;
    struct plant_friction fr0; /* the friction at creation, for hal_sim_set_friction_scale */
    struct plant_state ps;
    struct profile prof;
    struct hal_sim_config cfg;
    struct channel ch[CH_COUNT];
    double spool_cmd;
    bool pq_on;             /* the valve in p/Q: its own loop drives the spool */
    double pq_set_pa, pq_q; /* its set-point and flow limit */
    struct pqv_state pq_st;
    struct rng pq_rng; /* the valve transducer's noise */
    int pq_sub;        /* its periods per tick */
    uint64_t tick;
    uint64_t tick_ns;
    uint64_t now_ns;
    struct timespec wall0;
    double v_e_ref_now, v_p_ref_now; /* the line's references held over this tick */
    struct poll {
        int period_ticks; /* 0: no poll */
        int countdown;
        struct hal_sample held;
    } poll[HAL_SIM_POLL_COUNT];
    int n_polled; /* signals with a poll stage */
    struct delay {
        int ticks; /* 0: no delay stage */
        bool filled;
        int head;
        struct hal_sample ring[HAL_SIM_DELAY_MAX + 1];
        struct hal_sample out;
    } dly[HAL_SIM_POLL_COUNT];
    int n_delayed; /* signals with a delay stage */
};

static int channel_init(struct channel *c, const struct sensor_model *m, double tick_s,
                        uint64_t seed, const char *name, char *err, size_t errlen)
{
    c->m = *m;
    if (!(m->rate_hz > 0.0) || !(m->latency_s >= 0.0) || !(m->noise_sd >= 0.0) ||
        !(m->resolution >= 0.0)) {
        snprintf(err, errlen,
                 "sim: %s sensor: rate %g Hz must be > 0; latency %g s, noise %g and "
                 "resolution %g must be >= 0",
                 name, m->rate_hz, m->latency_s, m->noise_sd, m->resolution);
        return -1;
    }
    double lt = floor(m->latency_s / tick_s + 0.5);
    if (lt > MAX_LATENCY_TICKS) {
        snprintf(err, errlen, "sim: %s sensor latency %g s exceeds %d ticks", name, m->latency_s,
                 MAX_LATENCY_TICKS);
        return -1;
    }
    c->latency_ticks = (int)lt;
    double pt = floor(1.0 / (m->rate_hz * tick_s) + 0.5);
    c->period_ticks = pt < 1.0 ? 1 : (int)pt;
    c->ring_len = c->latency_ticks + 1;
    c->ring = calloc((size_t)c->ring_len, sizeof *c->ring);
    c->ring_t = calloc((size_t)c->ring_len, sizeof *c->ring_t);
    if (!c->ring || !c->ring_t) {
        snprintf(err, errlen, "sim: out of memory");
        return -1;
    }
    c->head = 0;
    c->countdown = 0;
    rng_seed(&c->rng, seed);
    c->held.value = 0.0;
    c->held.t_ns = 0;
    c->held.status = HAL_NO_DATA;
    return 0;
}

static void channel_fill(struct channel *c, double v, uint64_t t_ns)
{
    for (int i = 0; i < c->ring_len; i++) {
        c->ring[i] = v;
        c->ring_t[i] = t_ns;
    }
}

/* Pushes this tick's true value; on a sample tick, the delayed value becomes the reading. */
static void channel_tick(struct channel *c, double v, uint64_t t_ns)
{
    if (++c->head == c->ring_len)
        c->head = 0;
    c->ring[c->head] = v;
    c->ring_t[c->head] = t_ns;
    if (--c->countdown > 0 && c->held.status == HAL_OK)
        return;
    c->countdown = c->period_ticks;
    int oldest = c->head + 1 == c->ring_len ? 0 : c->head + 1; /* latency_ticks ago */
    double x = c->ring[oldest];
    if (c->m.noise_sd > 0.0)
        x += c->m.noise_sd * rng_gauss(&c->rng);
    if (c->m.resolution > 0.0)
        x = c->m.resolution * floor(x / c->m.resolution + 0.5);
    c->held.value = x;
    c->held.t_ns = c->ring_t[oldest];
    c->held.status = HAL_OK;
}

static double loadcell_truth(const struct hal_sim *s)
{
    /* In the averaged model every span carries t_c; in the span model the load cell reads its
     * own span. */
    int j = s->cfg.load_cell_span == 0 ? s->pp.n_spans : s->cfg.load_cell_span;
    return plant_span_tension(&s->pp, &s->ps, j);
}

static double pressure_truth(const struct hal_sim *s)
{
    return s->cfg.pressure_at == 1 ? s->ps.p_port_pa : s->ps.p_c_pa;
}

/* The line PLC's references are digital and current. */
static struct hal_sample ref_sample(const struct hal_sim *s, double v)
{
    return (struct hal_sample){.value = v, .t_ns = s->now_ns, .status = HAL_OK};
}

static void sample_all(struct hal_sim *s)
{
    uint64_t t = s->now_ns;
    channel_tick(&s->ch[CH_LOADCELL], loadcell_truth(s), t);
    channel_tick(&s->ch[CH_PRESSURE], pressure_truth(s), t);
    channel_tick(&s->ch[CH_POSITION], s->ps.x_c_m, t);
    channel_tick(&s->ch[CH_VP], s->ps.v_p_mps, t);
    channel_tick(&s->ch[CH_VE], s->ps.v_e_mps, t);
    if (s->n_polled == 0 && s->n_delayed == 0)
        return;
    const struct hal_sample src[HAL_SIM_POLL_COUNT] = {s->ch[CH_LOADCELL].held,
                                                       s->ch[CH_PRESSURE].held,
                                                       s->ch[CH_POSITION].held,
                                                       s->ch[CH_VP].held,
                                                       s->ch[CH_VE].held,
                                                       ref_sample(s, s->v_p_ref_now),
                                                       ref_sample(s, s->v_e_ref_now)};
    for (int i = 0; i < HAL_SIM_POLL_COUNT; i++) {
        struct delay *d = &s->dly[i];
        if (d->ticks > 0) {
            /* the ring holds the last ticks + 1 readings; out is the oldest */
            const int len = d->ticks + 1;
            if (!d->filled) {
                for (int k = 0; k < len; k++)
                    d->ring[k] = src[i];
                d->filled = true;
            }
            d->head = d->head + 1 == len ? 0 : d->head + 1;
            d->ring[d->head] = src[i];
            d->out = d->ring[d->head + 1 == len ? 0 : d->head + 1];
        }
        struct poll *q = &s->poll[i];
        if (q->period_ticks > 0 && --q->countdown <= 0) {
            q->countdown = q->period_ticks;
            q->held = src[i];
        }
    }
}

/* What the controller reads of signal i: the source, or its last poll. */
static struct hal_sample polled(const struct hal_sim *s, int i, struct hal_sample src)
{
    if (s->poll[i].period_ticks > 0)
        return s->poll[i].held;
    return s->dly[i].ticks > 0 ? s->dly[i].out : src;
}

struct hal_sim *hal_sim_create(const struct plant_params *pp, const struct profile *prof,
                               const struct hal_sim_config *cfg, double x_c0_m, double p_c0_pa,
                               char *err, size_t errlen)
{
    if (plant_params_check(pp, err, errlen) != 0)
        return NULL;
    if (!(cfg->tick_s > 0.0)) {
        snprintf(err, errlen, "sim: tick %g s must be > 0", cfg->tick_s);
        return NULL;
    }
    if (cfg->load_cell_span < 0 || cfg->load_cell_span > pp->n_spans) {
        snprintf(err, errlen, "sim: load-cell span %d must be 0 (exit span) or 1..%d",
                 cfg->load_cell_span, pp->n_spans);
        return NULL;
    }
    if (!(x_c0_m >= 0.0 && x_c0_m <= pp->travel_m)) {
        snprintf(err, errlen, "sim: start position %g m must lie in the travel 0..%g m", x_c0_m,
                 pp->travel_m);
        return NULL;
    }
    if (cfg->pq.rate_hz != 0.0 && pqv_params_check(&cfg->pq, err, errlen) != 0)
        return NULL;
    struct hal_sim *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "sim: out of memory");
        return NULL;
    }
    s->pp = *pp;
    s->fr0 = pp->fr;
    s->prof = *prof;
    s->cfg = *cfg;
    s->tick_ns = (uint64_t)llround(cfg->tick_s * 1e9);
    s->pq_sub =
        cfg->pq.rate_hz > 0.0 ? (int)fmax(1.0, nearbyint(cfg->pq.rate_hz * cfg->tick_s)) : 0;
    const struct sensor_model *models[CH_COUNT] = {&cfg->load_cell, &cfg->pressure, &cfg->position,
                                                   &cfg->speed, &cfg->speed};
    static const char *const names[CH_COUNT] = {"load-cell", "pressure", "position",
                                                "process-speed", "exit-speed"};
    for (int i = 0; i < HAL_SIM_POLL_COUNT; i++) {
        double hz = cfg->poll_hz[i];
        if (!(hz >= 0.0) || (hz > 0.0 && 1.0 / hz < cfg->tick_s * 0.5)) {
            snprintf(err, errlen,
                     "sim: poll rate %g Hz of signal %d must be 0 (none) or at most "
                     "twice the tick rate",
                     hz, i);
            hal_sim_destroy(s);
            return NULL;
        }
        double pt = hz > 0.0 ? floor(1.0 / (hz * cfg->tick_s) + 0.5) : 0.0;
        s->poll[i].period_ticks = hz > 0.0 && pt < 1.0 ? 1 : (int)pt;
        s->n_polled += s->poll[i].period_ticks > 0;
        s->poll[i].countdown = 0;
        s->poll[i].held = (struct hal_sample){.value = 0.0, .t_ns = 0, .status = HAL_NO_DATA};
        int dt = cfg->delay_ticks[i];
        if (dt < 0 || dt > HAL_SIM_DELAY_MAX || (dt > 0 && s->poll[i].period_ticks > 0)) {
            snprintf(err, errlen,
                     "sim: delay of %d ticks on signal %d must be 0 .. %d, and 0 with a poll", dt,
                     i, HAL_SIM_DELAY_MAX);
            hal_sim_destroy(s);
            return NULL;
        }
        s->dly[i].ticks = dt;
        s->n_delayed += dt > 0;
    }
    for (int i = 0; i < CH_COUNT; i++) {
        if (channel_init(&s->ch[i], models[i], cfg->tick_s, cfg->seed * 16 + (uint64_t)i + 1,
                         names[i], err, errlen) != 0) {
            hal_sim_destroy(s);
            return NULL;
        }
    }
    plant_init_equilibrium(&s->pp, &s->ps, x_c0_m, p_c0_pa, profile_exit_ref(prof, 0.0));
    s->ps.v_p_mps = profile_process_ref(prof, 0.0);
    s->spool_cmd = s->ps.x_v;
    s->v_e_ref_now = profile_exit_ref(prof, 0.0);
    s->v_p_ref_now = s->ps.v_p_mps;
    channel_fill(&s->ch[CH_LOADCELL], loadcell_truth(s), 0);
    channel_fill(&s->ch[CH_PRESSURE], pressure_truth(s), 0);
    channel_fill(&s->ch[CH_POSITION], s->ps.x_c_m, 0);
    channel_fill(&s->ch[CH_VP], s->ps.v_p_mps, 0);
    channel_fill(&s->ch[CH_VE], s->ps.v_e_mps, 0);
    sample_all(s);
    clock_gettime(CLOCK_MONOTONIC, &s->wall0);
    return s;
}

void hal_sim_destroy(struct hal_sim *s)
{
    if (!s)
        return;
    for (int i = 0; i < CH_COUNT; i++) {
        free(s->ch[i].ring);
        free(s->ch[i].ring_t);
    }
    free(s);
}

/* --- clock --- */
static uint64_t sim_now(void *be)
{
    return ((struct hal_sim *)be)->now_ns;
}

static int sim_wait_until(void *be, uint64_t deadline_ns)
{
    struct hal_sim *s = be;
    while (s->now_ns + s->tick_ns <= deadline_ns) {
        /* Zero-order hold of the command and the line references over the tick (the reference
         * at the tick's start was computed at the end of the last one). */
        struct plant_input in = {
            .spool_cmd = s->spool_cmd,
            .v_p_ref_mps = s->v_p_ref_now,
            .v_e_ref_mps = s->v_e_ref_now,
        };
        if (s->pq_on) {
            /* The valve's electronics between the plant's steps, each of its periods on what
             * its transducer reads at the port then. */
            double h = s->cfg.tick_s / s->pq_sub;
            /* The transducer's noise a function of the plant's tick alone, so that a run whose
             * valve loop starts later (over a bus) sees the same noise at the same plant time. */
            rng_seed(&s->pq_rng, (s->cfg.seed * 16 + 15) * 0x9e3779b97f4a7c15ULL ^ s->tick);
            for (int k = 0; k < s->pq_sub; k++) {
                double p_tr = s->ps.p_port_pa + s->cfg.pq.noise_pa * rng_gauss(&s->pq_rng);
                in.spool_cmd = pqv_step(&s->cfg.pq, &s->pq_st, s->pq_set_pa, s->pq_q, p_tr, h);
                plant_advance(&s->pp, &s->ps, &in, h);
            }
            s->spool_cmd = in.spool_cmd;
        } else {
            plant_advance(&s->pp, &s->ps, &in, s->cfg.tick_s);
        }
        s->tick++;
        s->now_ns = s->tick * s->tick_ns;
        s->v_e_ref_now = profile_exit_ref(&s->prof, (double)s->now_ns * 1e-9);
        s->v_p_ref_now = profile_process_ref(&s->prof, (double)s->now_ns * 1e-9);
        sample_all(s);
    }
    if (s->cfg.realtime) {
        struct timespec ts = s->wall0;
        uint64_t ns = (uint64_t)ts.tv_nsec + s->now_ns;
        ts.tv_sec += (time_t)(ns / 1000000000ULL);
        ts.tv_nsec = (long)(ns % 1000000000ULL);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) != 0) {
        }
    }
    return 0;
}

void hal_sim_repace(struct hal_sim *s)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    uint64_t wall = (uint64_t)now.tv_sec * 1000000000ULL + (uint64_t)now.tv_nsec - s->now_ns;
    s->wall0.tv_sec = (time_t)(wall / 1000000000ULL);
    s->wall0.tv_nsec = (long)(wall % 1000000000ULL);
}

static const struct hal_clock_ops sim_clock_ops = {.now_ns = sim_now, .wait_until = sim_wait_until};

/* --- valve --- */
static int sim_valve_write(void *be, double cmd)
{
    struct hal_sim *s = be;
    if (!isfinite(cmd))
        return -1;
    s->pq_on = false;
    s->spool_cmd = cmd < -1.0 ? -1.0 : (cmd > 1.0 ? 1.0 : cmd);
    return 0;
}

static int sim_valve_read(void *be, struct hal_sample *out)
{
    struct hal_sim *s = be;
    out->value = s->ps.x_v;
    out->t_ns = s->now_ns;
    out->status = HAL_OK;
    return 0;
}

static int sim_valve_write_pq(void *be, double p_set_pa, double q_limit)
{
    struct hal_sim *s = be;
    if (s->pq_sub == 0 || !isfinite(q_limit))
        return -1; /* no pressure controller configured, or no flow limit */
    if (!isfinite(p_set_pa))
        return 0; /* no set-point yet: the valve keeps what it has */
    if (!s->pq_on) {
        /* Switched to pressure control: bumpless from the spool and the pressure there are. */
        pqv_start(&s->pq_st, pqv_transducer(&s->cfg.pq, s->ps.p_port_pa), s->ps.x_v);
        s->pq_on = true;
    }
    s->pq_set_pa = p_set_pa;
    s->pq_q = q_limit < 0.0 ? 0.0 : (q_limit > 1.0 ? 1.0 : q_limit);
    return 0;
}

static int sim_valve_read_pressure(void *be, struct hal_sample *out)
{
    struct hal_sim *s = be;
    out->value = s->pq_on ? s->pq_st.p_f : pqv_transducer(&s->cfg.pq, s->ps.p_port_pa);
    out->t_ns = s->now_ns;
    out->status = HAL_OK;
    return 0;
}

static const struct hal_valve_ops sim_valve_ops = {.write = sim_valve_write,
                                                   .read_actual = sim_valve_read,
                                                   .write_pq = sim_valve_write_pq,
                                                   .read_pressure = sim_valve_read_pressure};

/* --- sensors: the backend data of each is its channel; the sim is reached through it --- */

static int sim_loadcell_read(void *be, struct hal_sample *out)
{
    const struct hal_sim *s = be;
    *out = polled(s, HAL_SIM_POLL_LOAD_CELL, s->ch[CH_LOADCELL].held);
    return 0;
}
static int sim_pressure_read(void *be, struct hal_sample *out)
{
    const struct hal_sim *s = be;
    *out = polled(s, HAL_SIM_POLL_PRESSURE, s->ch[CH_PRESSURE].held);
    return 0;
}
static int sim_position_read(void *be, struct hal_sample *out)
{
    const struct hal_sim *s = be;
    *out = polled(s, HAL_SIM_POLL_POSITION, s->ch[CH_POSITION].held);
    return 0;
}
static int sim_speeds_read(void *be, struct hal_line_speeds *out)
{
    const struct hal_sim *s = be;
    out->v_p = polled(s, HAL_SIM_POLL_VP, s->ch[CH_VP].held);
    out->v_e = polled(s, HAL_SIM_POLL_VE, s->ch[CH_VE].held);
    out->v_p_ref = polled(s, HAL_SIM_POLL_VP_REF, ref_sample(s, s->v_p_ref_now));
    out->v_e_ref = polled(s, HAL_SIM_POLL_VE_REF, ref_sample(s, s->v_e_ref_now));
    return 0;
}

static const struct hal_sensor_ops sim_loadcell_ops = {.read = sim_loadcell_read};
static const struct hal_sensor_ops sim_pressure_ops = {.read = sim_pressure_read};
static const struct hal_sensor_ops sim_position_ops = {.read = sim_position_read};
static const struct hal_speeds_ops sim_speeds_ops = {.read = sim_speeds_read};

void hal_sim_bind(struct hal_sim *s, struct hal *h)
{
    h->clock = (struct hal_clock){&sim_clock_ops, s};
    h->valve = (struct hal_valve){&sim_valve_ops, s};
    h->load_cell = (struct hal_sensor){&sim_loadcell_ops, s};
    h->pressure = (struct hal_sensor){&sim_pressure_ops, s};
    h->position = (struct hal_sensor){&sim_position_ops, s};
    h->speeds = (struct hal_speeds){&sim_speeds_ops, s};
}

void hal_sim_truth(const struct hal_sim *s, struct hal_sim_truth *out)
{
    out->time_s = (double)s->now_ns * 1e-9;
    out->x_c_m = s->ps.x_c_m;
    out->v_c_mps = s->ps.v_c_mps;
    out->t_loadcell_n = loadcell_truth(s);
    out->t_avg_n = s->ps.t_c_n;
    out->p_c_pa = s->ps.p_c_pa;
    out->spool = s->ps.x_v;
    out->friction_n = s->ps.friction_n;
    out->v_p_mps = s->ps.v_p_mps;
    out->v_e_mps = s->ps.v_e_mps;
    out->v_e_ref_mps = s->v_e_ref_now;
    out->v_p_ref_mps = s->v_p_ref_now;
    out->stuck = s->ps.stuck;
}

const struct plant_state *hal_sim_plant(const struct hal_sim *s)
{
    return &s->ps;
}

const struct plant_params *hal_sim_params(const struct hal_sim *s)
{
    return &s->pp;
}

void hal_sim_set_profile(struct hal_sim *s, const struct profile *prof)
{
    s->prof = *prof;
    /* The reference held over the next tick is the new profile's at this tick's time. */
    s->v_e_ref_now = profile_exit_ref(&s->prof, (double)s->now_ns * 1e-9);
    s->v_p_ref_now = profile_process_ref(&s->prof, (double)s->now_ns * 1e-9);
}

int hal_sim_set_friction_scale(struct hal_sim *s, double scale)
{
    if (!(scale > 0.0 && scale <= 10.0))
        return -1;
    struct plant_friction *f = &s->pp.fr;
    const struct plant_friction *f0 = &s->fr0;
    f->coulomb_up_n = f0->coulomb_up_n * scale;
    f->static_up_n = f0->static_up_n * scale;
    f->viscous_up_nspm = f0->viscous_up_nspm * scale;
    f->coulomb_down_n = f0->coulomb_down_n * scale;
    f->static_down_n = f0->static_down_n * scale;
    f->viscous_down_nspm = f0->viscous_down_nspm * scale;
    return 0;
}
