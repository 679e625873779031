/* sim.c - see sim.h. */
#include "sim.h"
#include "units.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>

#include "busrig.h"
#include "hal_modbus.h"
#include "ctlsock.h"
#include "eventlog.h"
#include "fsutil.h"
#include "plot.h"
#include "hmi.h"
#include "hal_sim.h"
#include "inject.h"
#include "rt.h"
#include "recorder.h"
#include "replay.h"
#include "runner.h"

/* Set by the handlers, read by the loop: the one kind of mutable state at file scope here, since
 * a signal handler has no run to reach (everything else is the run's, in its struct sim_app).
 * Lock-free atomics, not volatile sig_atomic_t, since the handler may run in another thread (the
 * command socket's, the HMI's). */
_Static_assert(ATOMIC_INT_LOCK_FREE == 2, "the signal flags are lock-free");
static atomic_int hup_flag, stop_signal;
static void on_hup(int s)
{
    (void)s;
    atomic_store(&hup_flag, 1);
}
static void on_stop(int s)
{
    int none = 0;
    atomic_compare_exchange_strong(&stop_signal, &none, s); /* the first one names the stop */
}

void sim_catch_signals(void)
{
    ctlsock_catch_signals(on_stop, on_hup);
}

const char *sim_signal_name(int sig)
{
    return sig == SIGINT    ? "SIGINT"
           : sig == SIGTERM ? "SIGTERM"
           : sig == SIGHUP  ? "SIGHUP"
                            : "a signal";
}

int sim_check_outputs(const struct accum_config *cfg, const struct sim_outputs *o, char *err,
                      size_t errlen)
{
    if (o->hmi && !o->socket_path) {
        snprintf(err, errlen,
                 "--hmi needs --socket PATH: the HMI's tags are the command socket's status, "
                 "and their writes go through its command handler");
        return -1;
    }
    if (!o->socket_path)
        return 0;
    if (ctlsock_path_fits("--socket", o->socket_path, err, errlen) != 0)
        return -1;
    if (cfg->sim.scenario == SCN_STEP) {
        snprintf(err, errlen,
                 "--socket: not with the step scenario (it steps the set-point itself)");
        return -1;
    }
    return 0;
}

struct sim_ctx {
    struct ctlsock *cs; /* the command socket, or NULL */
    const struct runner *r;
    struct hal_sim *hs;
    const struct busrig *rig; /* over the buses, or NULL */
    struct recorder *recd;    /* the flight recorder, or NULL */
    FILE *csv;
    int decimation;
    double t_ref_n;
    double spool_max;
    double window_start_s;
    /* metrics */
    double peak, sum_sq, peak_meas;
    unsigned long n;
    double t_min, t_max, p_max, p_min;
    unsigned long sat_ticks;
    bool pq; /* the valve closes the pressure loop */
    double dt;
    double x_max;
    double steady[2 * PROFILE_MAX_ROLL_CHANGES][2];
    int n_steady;
    double steady_sq;
    unsigned long steady_n;
    bool was_stuck;
    unsigned long sticks;
    const struct profile *pr;
    int n_spans;
    double fc_up, fc_down, load;
    double win[2], pre[2];
    int n_rc;
    double rc_start[PROFILE_MAX_ROLL_CHANGES];
    double rc_peak[PROFILE_MAX_ROLL_CHANGES], rc_sq[PROFILE_MAX_ROLL_CHANGES];
    unsigned long rc_n[PROFILE_MAX_ROLL_CHANGES];
    double win_meas, win_true, pre_meas, pre_true;
    unsigned long n_win, n_pre;
};

static void hook(void *user, const struct runner_record *rec)
{
    struct sim_ctx *x = user;
    if (x->cs)
        ctlsock_publish(x->cs, rec, x->r);
    /* Over the buses the plant waits for the valve's bring-up: its time is the scenario's. */
    if (x->rig && !x->rig->running)
        return;
    struct hal_sim_truth tr;
    hal_sim_truth(x->hs, &tr);
    if (x->recd) {
        struct rec_row row;
        rec_row_sim(&row, rec, &tr);
        recorder_push(x->recd, &row, rec->t_ns);
    }
    double t = tr.time_s;
    uint64_t plant_tick = (uint64_t)llround(t / x->dt);
    if (tr.p_c_pa > x->p_max)
        x->p_max = tr.p_c_pa;
    if (tr.p_c_pa < x->p_min)
        x->p_min = tr.p_c_pa;
    if (tr.x_c_m > x->x_max)
        x->x_max = tr.x_c_m;
    if (t >= x->window_start_s) {
        double d = tr.t_loadcell_n - x->t_ref_n;
        double dm = rec->in.t_meas_n - x->t_ref_n;
        if (fabs(d) > x->peak)
            x->peak = fabs(d);
        if (fabs(dm) > x->peak_meas)
            x->peak_meas = fabs(dm);
        x->sum_sq += d * d;
        x->n++;
        int k = x->n_rc - 1;
        while (k > 0 && t < x->rc_start[k])
            k--;
        if (k >= 0) {
            if (fabs(d) > x->rc_peak[k])
                x->rc_peak[k] = fabs(d);
            x->rc_sq[k] += d * d;
            x->rc_n[k]++;
        }
        if (tr.t_loadcell_n < x->t_min)
            x->t_min = tr.t_loadcell_n;
        if (tr.t_loadcell_n > x->t_max)
            x->t_max = tr.t_loadcell_n;
    }
    for (int k = 0; k < x->n_steady; k++) {
        if (t >= x->steady[k][0] && t < x->steady[k][1]) {
            double d = tr.t_loadcell_n - x->t_ref_n;
            x->steady_sq += d * d;
            x->steady_n++;
        }
    }
    /* Sticking while the line asks for motion (more than 0.2 in/s of eq. 4). */
    double v_dem = (x->pr->v_p_mps - tr.v_e_ref_mps) / x->n_spans;
    if (tr.stuck && !x->was_stuck && fabs(v_dem) > 0.2 * INCH && t > x->window_start_s)
        x->sticks++;
    x->was_stuck = tr.stuck;
    x->fc_up = rec->out.fc_up_est_n;
    x->fc_down = rec->out.fc_down_est_n;
    x->load = rec->out.load_est_n;
    if (t >= x->win[0] && t < x->win[1]) {
        x->win_meas += rec->in.t_meas_n;
        x->win_true += tr.t_loadcell_n;
        x->n_win++;
    }
    if (t >= x->pre[0] && t < x->pre[1]) {
        x->pre_meas += rec->in.t_meas_n;
        x->pre_true += tr.t_loadcell_n;
        x->n_pre++;
    }
    /* With a p/Q valve the command is a flow limit: saturated is the valve's own spool there. */
    if (fabs(x->pq ? tr.spool : rec->out.spool_cmd) >= x->spool_max * (x->pq ? 0.999 : 1.0))
        x->sat_ticks++;
    if (x->csv && plant_tick % (uint64_t)x->decimation == 0) {
        fprintf(
            x->csv,
            "%.4f,%.4f,%.4f,%.4f,%.5f,%.5f,%.3f,%.3f,%.6f,%.3f,%.3f,%.3f,%.2f,%s,%.1f,%.1f,%.3f,"
            "%.4f,%.4f\n",
            t, rec->in.v_p_mps / FTMIN, rec->in.v_e_mps / FTMIN, tr.v_e_ref_mps / FTMIN,
            tr.x_c_m / INCH, tr.v_c_mps / INCH, tr.p_c_pa / PSI, rec->out.p_ref_pa / PSI,
            rec->out.spool_cmd, rec->in.t_meas_n / LBF, tr.t_loadcell_n / LBF, tr.t_avg_n / LBF,
            tr.friction_n / LBF, ctl_mode_name(rec->out.mode), rec->out.fc_up_est_n / LBF,
            rec->out.fc_down_est_n / LBF, rec->in.p_meas_pa / PSI, rec->x_c_meas_m / INCH,
            tr.v_p_ref_mps / FTMIN);
    }
}

static int build_profile(const struct accum_config *cfg, struct profile *pr, char *err,
                         size_t errlen)
{
    const struct sim_settings *s = &cfg->sim;
    switch (s->scenario) {
    case SCN_ROLL_CHANGE:
        if (profile_roll_change(&cfg->rc, cfg->plant.n_spans, pr, err, errlen) != 0)
            return -1;
        break;
    case SCN_HOLD:
        profile_hold(cfg->rc.v_process_mps, s->hold_s, pr);
        break;
    case SCN_STEP:
        if (profile_slow_exit(cfg->rc.v_process_mps, s->step_slowdown_mps, 1.0, 2.0,
                              s->step_duration_s, pr, err, errlen) != 0)
            return -1;
        break;
    default:
        snprintf(err, errlen, "sim.scenario: %d unknown", s->scenario);
        return -1;
    }
    double top = cfg->sim.x_start_m + profile_max_rise(pr, cfg->plant.n_spans);
    if (top > cfg->plant.travel_m) {
        snprintf(err, errlen,
                 "profile: the carriage would rise to %.1f in, above plant.travel = %.1f in; "
                 "lower sim.x_start or shorten profile.bc",
                 top / INCH, cfg->plant.travel_m / INCH);
        return -1;
    }
    return 0;
}

/* The hook's context: the metrics' windows from the profile (steady motion, each roll change,
 * the asked-for means). */
static void ctx_init(struct sim_ctx *x, const struct accum_config *cfg, const struct sim_outputs *o,
                     const struct profile *pr, struct hal_sim *hs, const struct busrig *rig)
{
    memset(x, 0, sizeof *x);
    x->hs = hs;
    x->rig = rig;
    x->decimation = cfg->log_decimation;
    x->t_ref_n = cfg->ctl.t_ref_n;
    x->spool_max = cfg->spool_max;
    x->pq = cfg->ctl.pq;
    x->window_start_s = pr->t_motion_s;
    x->t_min = INFINITY;
    x->t_max = -INFINITY;
    x->p_min = INFINITY;
    x->p_max = -INFINITY;
    x->dt = cfg->loop_period_s;
    x->pr = pr;
    x->n_spans = cfg->plant.n_spans;
    x->was_stuck = true;
    /* Steady motion: BC from 2 s after B, EF from 5 s after E (7 breakpoints a roll change). */
    for (int k = 0; k < pr->n_rc; k++) {
        int b = 2 + 7 * k, e = 5 + 7 * k;
        if (e + 1 >= pr->n)
            break;
        x->steady[x->n_steady][0] = pr->t_s[b] + 2.0;
        x->steady[x->n_steady][1] = pr->t_s[b + 1];
        x->n_steady++;
        x->steady[x->n_steady][0] = pr->t_s[e] + 5.0;
        x->steady[x->n_steady][1] = pr->t_s[e + 1];
        x->n_steady++;
    }
    x->n_rc = pr->n_rc;
    for (int k = 0; k < pr->n_rc; k++)
        x->rc_start[k] = pr->t_rc_start_s[k];
    x->win[0] = o->win_t0_s;
    x->win[1] = o->win_t1_s;
    x->pre[0] = o->pre_t0_s;
    x->pre[1] = o->pre_t1_s;
}

/* The summary from the hook's metrics and the end state (all but the run's length and time). */
static void fill_summary(struct sim_summary *sum, const struct sim_ctx *x,
                         const struct accum_config *cfg, const struct profile *pr,
                         const struct plant_state *ps, const struct supervisor *sup,
                         const char *polled)
{
    memset(sum, 0, sizeof *sum);
    snprintf(sum->polled, sizeof sum->polled, "%s", polled);
    sum->final_state = sup_state_name(sup->state);
    sum->scenario = scenario_name(cfg->sim.scenario);
    sum->strategy = ctl_strategy_name(cfg->ctl.strategy);
    sum->t_ref_lbf = cfg->ctl.t_ref_n / LBF;
    sum->peak_dev_lbf = x->peak / LBF;
    sum->rms_dev_lbf = x->n ? sqrt(x->sum_sq / (double)x->n) / LBF : 0.0;
    sum->peak_dev_pct = 100.0 * x->peak / cfg->ctl.t_ref_n;
    sum->rms_dev_pct = 100.0 * (x->n ? sqrt(x->sum_sq / (double)x->n) : 0.0) / cfg->ctl.t_ref_n;
    sum->peak_dev_meas_lbf = x->peak_meas / LBF;
    sum->min_tension_lbf = x->t_min / LBF;
    sum->max_tension_lbf = x->t_max / LBF;
    sum->max_pressure_psi = x->p_max / PSI;
    sum->min_pressure_psi = x->p_min / PSI;
    sum->valve_saturated_s = (double)x->sat_ticks * cfg->loop_period_s;
    sum->carriage_return_error_in = (ps->x_c_m - cfg->sim.x_start_m) / INCH;
    sum->carriage_max_rise_in = (x->x_max - cfg->sim.x_start_m) / INCH;
    sum->window_start_s = pr->t_motion_s;
    sum->plant_events = ps->events;
    sum->plant_substeps = ps->substeps;
    sum->steady_rms_lbf = x->steady_n ? sqrt(x->steady_sq / (double)x->steady_n) / LBF : 0.0;
    sum->sticks_in_motion = x->sticks;
    sum->fc_up_est_lbf = x->fc_up / LBF;
    sum->fc_down_est_lbf = x->fc_down / LBF;
    sum->load_est_lbf = x->load / LBF;
    sum->n_rc = x->n_rc;
    for (int k = 0; k < x->n_rc; k++) {
        sum->rc_peak_lbf[k] = x->rc_peak[k] / LBF;
        sum->rc_rms_lbf[k] = x->rc_n[k] ? sqrt(x->rc_sq[k] / (double)x->rc_n[k]) / LBF : 0.0;
    }
    sum->win_mean_meas_lbf = x->n_win ? x->win_meas / (double)x->n_win / LBF : NAN;
    sum->win_mean_true_lbf = x->n_win ? x->win_true / (double)x->n_win / LBF : NAN;
    sum->pre_mean_meas_lbf = x->n_pre ? x->pre_meas / (double)x->n_pre / LBF : NAN;
    sum->pre_mean_true_lbf = x->n_pre ? x->pre_true / (double)x->n_pre / LBF : NAN;
    for (int f = 0; f < SUPF_COUNT; f++)
        if (sup->latched[f]) {
            size_t n = strlen(sum->faults);
            snprintf(sum->faults + n, sizeof sum->faults - n, "%s%s", n ? ", " : "",
                     sup_fault_name(f));
        }
}

/* One run's state, made at the start of sim_run and freed at its end, so that nothing of a run
 * outlives it and runs can follow one another in one process. The supervisor, the runner, the
 * recorder, the HMI and the rig are large: allocated once with the rest, not on the stack and
 * not on the loop's path. */
struct sim_app {
    const struct accum_config *cfg;
    const struct sim_outputs *o;
    const struct replay_log *rl; /* the log replayed, or NULL: the scenario's profile */
    struct profile pr;
    double p0; /* the cylinder pressure the plant starts at */
    struct hal_sim_config hc;
    char polled[sizeof((struct sim_summary *)0)->polled];
    char on_can[sizeof((struct sim_summary *)0)->can];
    struct hal_sim *hs;
    struct hal h;
    struct busrig rig_store;
    struct busrig *rig; /* &rig_store over the buses, else NULL */
    struct sim_ctx x;
    struct supervisor sup;
    struct ctlsock cs;
    struct hmi hm;
    struct recorder recd;
    const char *csv_path;
    char tmp_csv[4096];
    struct outfile csv_out;
    struct ctl_coef coef;
    struct runner_limits lim;
    struct inj inj;
    struct eventlog ev;
    struct runner r;
    struct timespec w0, w1;
    uint64_t n_ticks;
    const char *stop_why; /* the run stopped short: the event log's last line */
    int stopped;          /* SIGINT or SIGTERM: the run ends at this tick boundary */
    double t_stop;        /* the plant's time then */
    /* sim_run's, for --replay: the log and the configuration the plant starts from */
    struct replay_log log;
    struct accum_config replay_cfg;
};

/* The command socket and the HMI, then the flight recorder, whose ring the socket's server
 * reads; each only if the run has it. */
static void close_socket(struct sim_ctx *x, struct hmi *hm)
{
    if (x->cs) {
        hmi_stop(hm);
        ctlsock_close(x->cs);
        x->cs = NULL;
    }
    if (x->recd) {
        recorder_close(x->recd);
        x->recd = NULL;
    }
}

static void teardown(struct hal_sim *hs, struct busrig *rig)
{
    if (rig)
        busrig_close(rig);
    hal_sim_destroy(hs);
}

/* The signals configured on CAN: named in on_can, and in process their two ticks' age as a
 * delay stage after the sensor. A CAN sensor's fault needs the rig's device (--bus). */
static int sim_can_sensors(const struct accum_config *cfg, const struct sim_outputs *o,
                           struct hal_sim_config *hc, char *on_can, size_t len, char *err,
                           size_t errlen)
{
    if (cfg->sim.can_fault != SIM_CAN_FAULT_NONE && !o->bus) {
        snprintf(err, errlen,
                 "sim.can_fault: a CAN sensor's fault is injected in the --bus rig's simulated "
                 "device; run with --bus tcp or --bus rtu");
        return -1;
    }
    const int sig[CAN_SENSOR_COUNT] = {HAL_SIM_POLL_LOAD_CELL, HAL_SIM_POLL_PRESSURE};
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        struct c404_master_cfg sc;
        if (!config_can_sensor(cfg, i, &sc))
            continue;
        size_t n = strlen(on_can);
        snprintf(on_can + n, len - n, "%s%s node %u, a SYNC every tick", n ? ", " : "",
                 can_sensor_names[i], (unsigned)sc.node);
        hc->delay_ticks[sig[i]] = o->bus ? 0 : 2;
    }
    return 0;
}

/* The line's profile (the scenario's, or the log's table), the plant's HAL with its sampling
 * stages, and over the buses the rig. 0, or the run's status with the message in err. */
static int sim_make_plant(struct sim_app *a, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    if (a->rl)
        profile_replay(&a->rl->tab, &a->pr);
    else if (build_profile(cfg, &a->pr, err, errlen) != 0)
        return 2;
    /* Start at the pressure that holds the set-point tension, or the log's. */
    a->p0 = (cfg->plant.m_c_kg * cfg->plant.g_mps2 + cfg->plant.n_spans * cfg->ctl.t_ref_n) /
            cfg->plant.a_cyl_m2;
    if (cfg->ctl.strategy == CTL_STRATEGY_PAPER)
        a->p0 = cfg->ctl.p_ref_pa;
    if (a->rl)
        a->p0 = a->rl->p0_pa;
    char msg[256];
    /* A signal configured on Modbus reaches the controller as the backend polls it: sampled at
     * its modbus.<signal>.rate (the transaction's own time is not modelled). Over the buses the
     * backend itself polls, and the plant's sensors are read directly. */
    _Static_assert((int)MBS_COUNT == (int)HAL_SIM_POLL_COUNT &&
                       (int)MBS_PRESSURE == (int)HAL_SIM_POLL_PRESSURE &&
                       (int)MBS_VE_REF == (int)HAL_SIM_POLL_VE_REF,
                   "the sim's poll stages follow the Modbus signals");
    a->hc = cfg->hal;
    for (int i = 0; i < MBS_COUNT; i++) {
        a->hc.poll_hz[i] = cfg->mb.sig[i].enabled && !o->bus ? cfg->mb.sig[i].rate_hz : 0.0;
        if (cfg->mb.sig[i].enabled) {
            size_t n = strlen(a->polled);
            snprintf(a->polled + n, sizeof a->polled - n, "%s%s %g Hz", n ? ", " : "",
                     hal_modbus_signal_name(i), cfg->mb.sig[i].rate_hz);
        }
    }
    /* A CAN sensor's sample answers the SYNC of one tick and is drained on the next, after the
     * loop's read: the loop sees it two ticks after the plant's sensor gave it. Over the buses
     * the rig's CiA 404 devices do that; in process a delay stage after the sensor models it. */
    if (sim_can_sensors(cfg, o, &a->hc, a->on_can, sizeof a->on_can, err, errlen) != 0)
        return 2;
    a->hs = hal_sim_create(&cfg->plant, &a->pr, &a->hc, cfg->sim.x_start_m, a->p0, msg, sizeof msg);
    if (!a->hs) {
        snprintf(err, errlen, "%s", msg);
        return 2;
    }
    hal_sim_bind(a->hs, &a->h);
    if (o->bus) {
        if (busrig_open(&a->rig_store, cfg, o->bus, a->hs, msg, sizeof msg) != 0) {
            snprintf(err, errlen, "--bus %s: %s", busrig_transport_name(o->bus), msg);
            hal_sim_destroy(a->hs);
            return 1;
        }
        a->rig = &a->rig_store;
        busrig_bind(a->rig, &a->h);
    }
    return 0;
}

/* The hook's context, the supervisor, the flight recorder and the command socket with its HMI.
 * The command socket comes before any output is opened: a socket refused (its path another
 * file, or another controller's) must not cost the CSV, the event log or the JSON of the run
 * that is there. 0, or 1 with the message in err and the plant torn down. */
static int sim_start_services(struct sim_app *a, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    ctx_init(&a->x, cfg, o, &a->pr, a->hs, a->rig);
    sup_init(&a->sup, &cfg->sup, &cfg->ctl.model);

    /* The flight recorder, where its files have somewhere to go or `record` someone to ask;
     * before the socket, whose `record` streams from it. */
    if (o->events_path || o->socket_path || cfg->rec.dir[0]) {
        if (recorder_init(&a->recd, &cfg->rec, cfg->loop_period_s, &a->sup, o->events_path, err,
                          errlen) != 0 ||
            (cfg->hal.realtime && recorder_start_thread(&a->recd, err, errlen) != 0)) {
            recorder_close(&a->recd);
            teardown(a->hs, a->rig);
            return 1;
        }
        a->x.recd = &a->recd;
    }
    if (o->socket_path) {
        int rc_sock = 0;
        if (ctlsock_init(&a->cs, cfg, &a->sup, o->events_path, err, errlen) != 0) {
            rc_sock = 1;
        } else {
            a->cs.opt = "--socket";
            snprintf(a->cs.cfg->sock_path, sizeof a->cs.cfg->sock_path, "%s", o->socket_path);
            a->cs.stream = recorder_serve;
            a->cs.stream_user = &a->recd;
            if (ctlsock_listen(&a->cs, err, errlen) != 0) {
                ctlsock_close(&a->cs);
                rc_sock = 1;
            } else if (o->hmi && hmi_start(&a->hm, cfg, &a->cs, err, errlen) != 0) {
                ctlsock_close(&a->cs);
                rc_sock = 1;
            }
        }
        if (rc_sock) {
            close_socket(&a->x, &a->hm);
            teardown(a->hs, a->rig);
            return rc_sock;
        }
        a->x.cs = &a->cs;
        a->cs.reload = o->reload;
    }
    return 0;
}

/* A run given up before its loop: the CSV not kept, the socket, the HMI and the recorder
 * stopped, the plant torn down. Returns the run's status, 1. */
static int sim_abandon(struct sim_app *a)
{
    if (a->x.csv)
        outfile_abort(&a->csv_out);
    close_socket(&a->x, &a->hm);
    teardown(a->hs, a->rig);
    return 1;
}

/* The CSV (--csv, or beside --plot's image), the fault injection, the event log and --rt's
 * set-up. 0, or 1 with the message in err and everything the run had made undone. */
static int sim_open_outputs(struct sim_app *a, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    a->csv_path = o->csv_path;
    if (!a->csv_path && o->plot_path) {
        snprintf(a->tmp_csv, sizeof a->tmp_csv, "%s.csv", o->plot_path);
        a->csv_path = a->tmp_csv;
    }
    if (a->csv_path) {
        a->x.csv = outfile_open(&a->csv_out, a->csv_path, OUT_STREAM, err, errlen);
        if (!a->x.csv) {
            snprintf(err, errlen, "%s: cannot write CSV: %s", a->csv_path, strerror(errno));
            return sim_abandon(a);
        }
        fprintf(a->x.csv, "time_s,v_p_ftmin,v_e_ftmin,v_e_ref_ftmin,x_c_in,v_c_ins,p_c_psi,"
                          "p_ref_psi,spool_cmd,t_meas_lbf,t_true_lbf,t_avg_lbf,friction_lbf,mode,"
                          "fc_up_est_lbf,fc_down_est_lbf,p_meas_psi,x_meas_in,v_p_ref_ftmin\n");
    }

    a->coef = cfg->ctl;
    a->lim = (struct runner_limits){.max_age_load_cell_s = cfg->max_age_load_cell_s,
                                    .max_age_pressure_s = cfg->max_age_pressure_s,
                                    .max_age_speed_s = cfg->max_age_speed_s};
    inj_bind(&a->inj, &a->h, cfg->sim.fault, cfg->sim.fault_at_s,
             cfg->sim.fault_at_s + cfg->sim.fault_for_s);
    a->ev = (struct eventlog){.fd = -1};
    if (o->events_path && eventlog_open(&a->ev, o->events_path, &a->sup, err, errlen) != 0)
        return sim_abandon(a);
    if (a->ev.fd >= 0) {
        /* A log that cannot be written is found before the run, not after it. */
        eventlog_note(&a->ev, "accumctl sim: start (loop time 0 s)");
        if (eventlog_error(&a->ev, err, errlen) != 0) {
            eventlog_close(&a->ev, NULL);
            return sim_abandon(a);
        }
    }
    /* --rt: accumctl run's set-up, after every I/O thread has started (the buses', the
     * command socket's, the HMI's): it moves them off the loop's CPU and out of its policy. */
    if (o->rt) {
        char rtmsg[512];
        if (rt_setup(&cfg->rt, rtmsg, sizeof rtmsg) != 0) {
            snprintf(err, errlen, "rt.require is on and the real-time set-up failed: %s", rtmsg);
            if (a->ev.fd >= 0)
                eventlog_close(&a->ev, "accumctl sim: the real-time set-up failed");
            return sim_abandon(a);
        }
        fprintf(stderr, "sim: real-time: %s\n", rtmsg);
    }
    return 0;
}

/* The loop, tick by tick to the profile's end, a signal's stop or a failure (stop_why, with
 * the message in err). */
static void sim_loop(struct sim_app *a, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    struct busrig *rig = a->rig;
    runner_init(&a->r, &a->h, &a->coef, &a->lim, hook, &a->x);
    runner_set_supervisor(&a->r, &a->sup);
    a->r.keep_stats = o->socket_path != NULL; /* the command socket's status shows them */
    if (a->x.cs) {
        a->r.coef = ctlsock_coef(&a->cs);
        a->x.r = &a->r;
    }

    clock_gettime(CLOCK_MONOTONIC, &a->w0);
    a->n_ticks = (uint64_t)llround(a->pr.t_end_s / cfg->loop_period_s);
    /* Over the buses the valve's bring-up comes first (about 20 ticks); a valve that does not
     * come up in this long never will. */
    const double bringup_s = 10.0;
    const uint64_t bringup_ticks = (uint64_t)llround(bringup_s / cfg->loop_period_s);
    bool stepped = false;
    for (uint64_t k = 0;; k++) {
        double t_plant = (double)(rig ? rig->plant_ticks : k) * cfg->loop_period_s;
        if (rig ? rig->plant_ticks >= a->n_ticks && rig->running : k > a->n_ticks)
            break;
        if (atomic_load_explicit(&stop_signal, memory_order_relaxed)) {
            a->stopped = atomic_load(&stop_signal);
            a->t_stop = t_plant;
            break;
        }
        if (rig && !rig->running && k > bringup_ticks) {
            snprintf(err, errlen,
                     "--bus %s: the valve did not come up over the socketpair in %.0f s (master "
                     "phase %d, fault '%s', amplifier %s)",
                     busrig_transport_name(o->bus), bringup_s, rig->can.m.phase,
                     c408_fault_name(rig->can.m.fault), d408_state_name(rig->dev.v.state));
            a->stop_why = "accumctl sim: the valve did not come up";
            break;
        }
        /* Set-point step of the step scenario, applied at a tick boundary. */
        if (cfg->sim.scenario == SCN_STEP && !stepped && t_plant >= cfg->sim.step_at_s) {
            a->coef.t_ref_n = cfg->ctl.t_ref_n + cfg->sim.step_n;
            a->x.t_ref_n = a->coef.t_ref_n;
            stepped = true;
        }
        if (a->x.cs && atomic_load_explicit(&hup_flag, memory_order_relaxed) &&
            atomic_exchange(&hup_flag, 0)) {
            ctlsock_request_reload(&a->cs);
        }
        if (a->x.cs)
            ctlsock_tick(&a->cs, &a->r, &a->sup);
        if (runner_tick(&a->r) != 0) {
            if (rig)
                snprintf(err, errlen, "--bus %s: %s", busrig_transport_name(o->bus), rig->err);
            else
                snprintf(err, errlen, "sim: clock failed at tick %llu", (unsigned long long)k);
            a->stop_why = "accumctl sim: the clock failed";
            break;
        }
        /* Between ticks (the sim's loop is not real-time): the events to the log, the faults
         * to the summary. */
        if (a->x.recd && !a->recd.threaded)
            recorder_poll(&a->recd, false);
        if (a->ev.fd >= 0) {
            eventlog_drain(&a->ev);
        } else {
            struct sup_event e;
            while (sup_next_event(&a->sup, &e)) {
            }
        }
    }
}

/* After the loop: the event log's last line, the CSV kept, the summary, then the JSON and the
 * plot. The run's status, with the message in err. */
static int sim_finish(struct sim_app *a, struct sim_summary *sum, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    close_socket(&a->x, &a->hm);
    if (a->stop_why) {
        if (a->x.csv)
            outfile_abort(&a->csv_out);
        if (a->ev.fd >= 0)
            eventlog_close(&a->ev, a->stop_why);
        teardown(a->hs, a->rig);
        return 1;
    }
    /* The run's other outputs are still written when the event log failed; its error is the
     * one returned, at the end. */
    char ev_err[4400] = "";
    if (a->ev.fd >= 0 && a->stopped) {
        char note[128];
        snprintf(note, sizeof note, "accumctl sim: stopped by %s at loop time %.3f s",
                 sim_signal_name(a->stopped), a->t_stop);
        eventlog_close(&a->ev, note);
        eventlog_error(&a->ev, ev_err, sizeof ev_err);
    } else if (a->ev.fd >= 0) {
        eventlog_close(&a->ev, "accumctl sim: end");
        eventlog_error(&a->ev, ev_err, sizeof ev_err);
    }
    clock_gettime(CLOCK_MONOTONIC, &a->w1);
    int rc = 0;
    if (a->x.csv && outfile_close(&a->csv_out, err, errlen) != 0)
        rc = 1;

    fill_summary(sum, &a->x, cfg, &a->pr, hal_sim_plant(a->hs), &a->sup, a->polled);
    if (a->rl)
        sum->scenario = "replay";
    snprintf(sum->can, sizeof sum->can, "%s", a->on_can);
    sum->scenario_seconds = (double)a->n_ticks * cfg->loop_period_s;
    sum->sim_seconds = a->stopped ? a->t_stop : sum->scenario_seconds;
    sum->stop_signal = a->stopped;
    sum->wall_seconds =
        (double)(a->w1.tv_sec - a->w0.tv_sec) + 1e-9 * (double)(a->w1.tv_nsec - a->w0.tv_nsec);
    sum->ticks = (unsigned long)a->r.ticks;
    if (a->rig)
        busrig_describe(a->rig, sum->bus, sizeof sum->bus);
    teardown(a->hs, a->rig);
    if (rc != 0)
        return rc;

    if (o->json_path && sim_summary_write_json(sum, o->json_path, err, errlen) != 0)
        return 1;
    if (o->plot_path) {
        char title[128];
        snprintf(title, sizeof title, "%s, strategy %s", sum->scenario, sum->strategy);
        if (sim_plot(a->csv_path, o->plot_path, title, err, errlen) != 0)
            return 1;
    }
    if (ev_err[0]) {
        snprintf(err, errlen, "%s", ev_err);
        return 1;
    }
    return 0;
}

/* The run of a's configuration, its line from the scenario's profile or (a->rl) a log's
 * table. */
static int sim_run_on(struct sim_app *a, struct sim_summary *sum, char *err, size_t errlen)
{
    int rc = sim_check_outputs(a->cfg, a->o, err, errlen) ? 2 : 0;
    if (rc == 0)
        rc = sim_make_plant(a, err, errlen);
    if (rc == 0)
        rc = sim_start_services(a, err, errlen);
    if (rc == 0)
        rc = sim_open_outputs(a, err, errlen);
    if (rc != 0)
        return rc;
    sim_loop(a, err, errlen);
    return sim_finish(a, sum, err, errlen);
}

/* --replay: the log read whole before the run (the loop allocates nothing and reads no file),
 * and the plant started where the log starts. */
static int sim_replay(struct sim_app *a, struct sim_summary *sum, char *err, size_t errlen)
{
    const struct accum_config *cfg = a->cfg;
    const struct sim_outputs *o = a->o;
    if (cfg->sim.scenario == SCN_STEP) {
        snprintf(err, errlen, "--replay: not with the step scenario (the log is the scenario)");
        return 2;
    }
    if (replay_load(o->replay_path, &a->log, err, errlen) != 0)
        return 2;
    if (!a->log.has_v_p_ref)
        fprintf(stderr,
                "sim: --replay %s: no column v_p_ref_ftmin (a log from before it was "
                "recorded): the process speed v_p stands for its reference, and the tension "
                "carries its encoder's noise\n",
                o->replay_path);
    /* The plant starts where the log does: its carriage position and its pressure. */
    a->replay_cfg = *cfg;
    a->replay_cfg.sim.x_start_m = a->log.x0_m;
    a->cfg = &a->replay_cfg;
    a->rl = &a->log;
    int rc = sim_run_on(a, sum, err, errlen);
    replay_free(&a->log);
    return rc;
}

int sim_run(const struct accum_config *cfg, const struct sim_outputs *o, struct sim_summary *sum,
            char *err, size_t errlen)
{
    sum->refused = false;
    struct sim_app *a = calloc(1, sizeof *a);
    if (!a) {
        snprintf(err, errlen, "sim: out of memory");
        return -1;
    }
    a->cfg = cfg;
    a->o = o;
    a->ev.fd = -1;
    /* Inside, each stage says how it failed as the command line would (1 the run, 2 what it
     * was given); outside, -1 and which of the two. */
    int rc = o->replay_path ? sim_replay(a, sum, err, errlen) : sim_run_on(a, sum, err, errlen);
    free(a);
    if (rc == 0)
        return 0;
    sum->refused = rc == 2;
    return -1;
}

void sim_summary_print(const struct sim_summary *s, FILE *out)
{
    fprintf(out, "%s, strategy %s: %.1f s simulated in %.2f s wall (%.0fx real time)\n",
            s->scenario, s->strategy, s->sim_seconds, s->wall_seconds,
            s->wall_seconds > 0 ? s->sim_seconds / s->wall_seconds : 0.0);
    if (s->stop_signal)
        fprintf(out, "  stopped by %-13s at %.3f s of the scenario's %.1f s\n",
                sim_signal_name(s->stop_signal), s->sim_seconds, s->scenario_seconds);
    if (s->bus[0])
        fprintf(out, "  over the buses           %s\n", s->bus);
    else if (s->polled[0])
        fprintf(out, "  polled as over Modbus    %s\n", s->polled);
    if (s->can[0] && !s->bus[0])
        fprintf(out, "  sampled as over CAN      %s (two ticks late)\n", s->can);
    if (s->faults[0])
        fprintf(out, "  supervisor               %s, faults latched: %s\n", s->final_state,
                s->faults);
    fprintf(out, "  tension set-point        %9.1f lbf  (%.0f N)\n", s->t_ref_lbf,
            s->t_ref_lbf * LBF);
    fprintf(out, "  peak deviation           %9.1f lbf  (%.2f %% of set-point)\n", s->peak_dev_lbf,
            s->peak_dev_pct);
    fprintf(out, "  RMS deviation            %9.2f lbf  (%.3f %%)\n", s->rms_dev_lbf,
            s->rms_dev_pct);
    fprintf(out, "  peak deviation, measured %9.1f lbf  (load-cell reading, with its noise)\n",
            s->peak_dev_meas_lbf);
    fprintf(out, "  tension range            %9.1f .. %.1f lbf\n", s->min_tension_lbf,
            s->max_tension_lbf);
    fprintf(out, "  pressure range           %9.1f .. %.1f psi  (max %.2f MPa)\n",
            s->min_pressure_psi, s->max_pressure_psi, s->max_pressure_psi * PSI * 1e-6);
    if (s->n_rc > 1)
        for (int k = 0; k < s->n_rc; k++)
            fprintf(out, "  roll change %d            %9.1f lbf peak, %.2f lbf RMS\n", k + 1,
                    s->rc_peak_lbf[k], s->rc_rms_lbf[k]);
    fprintf(out, "  RMS in steady motion     %9.2f lbf  (BC and EF)\n", s->steady_rms_lbf);
    fprintf(out, "  valve saturated          %9.3f s\n", s->valve_saturated_s);
    fprintf(out, "  carriage rise, max       %9.2f in\n", s->carriage_max_rise_in);
    fprintf(out, "  carriage return error    %9.3f in\n", s->carriage_return_error_in);
    fprintf(out, "  (deviations of the true load-cell span tension from t=%.1f s to the end)\n",
            s->window_start_s);
}

int sim_summary_write_json(const struct sim_summary *s, const char *path, char *err, size_t errlen)
{
    struct outfile out;
    FILE *f = outfile_open(&out, path, OUT_REPLACE, err, errlen);
    if (!f) {
        snprintf(err, errlen, "%s: cannot write JSON summary: %s", path, strerror(errno));
        return -1;
    }
    fprintf(f,
            "{\n  \"scenario\": \"%s\",\n  \"strategy\": \"%s\",\n  \"t_ref_lbf\": %.3f,\n"
            "  \"peak_dev_lbf\": %.3f,\n  \"rms_dev_lbf\": %.4f,\n  \"peak_dev_pct\": %.4f,\n"
            "  \"rms_dev_pct\": %.5f,\n  \"peak_dev_meas_lbf\": %.3f,\n"
            "  \"min_tension_lbf\": %.3f,\n  \"max_tension_lbf\": %.3f,\n"
            "  \"max_pressure_psi\": %.3f,\n  \"min_pressure_psi\": %.3f,\n"
            "  \"valve_saturated_s\": %.4f,\n  \"carriage_return_error_in\": %.4f,\n"
            "  \"carriage_max_rise_in\": %.3f,\n  \"window_start_s\": %.3f,\n"
            "  \"sim_seconds\": %.3f,\n  \"wall_seconds\": %.3f,\n  \"ticks\": %lu,\n"
            "  \"plant_events\": %lu,\n",
            s->scenario, s->strategy, s->t_ref_lbf, s->peak_dev_lbf, s->rms_dev_lbf,
            s->peak_dev_pct, s->rms_dev_pct, s->peak_dev_meas_lbf, s->min_tension_lbf,
            s->max_tension_lbf, s->max_pressure_psi, s->min_pressure_psi, s->valve_saturated_s,
            s->carriage_return_error_in, s->carriage_max_rise_in, s->window_start_s, s->sim_seconds,
            s->wall_seconds, s->ticks, s->plant_events);
    fprintf(f,
            "  \"steady_rms_lbf\": %.4f,\n  \"sticks_in_motion\": %lu,\n"
            "  \"fc_up_est_lbf\": %.1f,\n  \"fc_down_est_lbf\": %.1f,\n  \"load_est_lbf\": %.1f,\n",
            s->steady_rms_lbf, s->sticks_in_motion, s->fc_up_est_lbf, s->fc_down_est_lbf,
            s->load_est_lbf);
    /* A run cut short by SIGINT or SIGTERM says so: its figures are of the part it ran. */
    if (s->stop_signal)
        fprintf(f, "  \"stopped_by\": \"%s\",\n", sim_signal_name(s->stop_signal));
    else
        fprintf(f, "  \"stopped_by\": null,\n");
    fprintf(f, "  \"roll_change_peak_lbf\": [");
    for (int k = 0; k < s->n_rc; k++)
        fprintf(f, "%s%.3f", k ? ", " : "", s->rc_peak_lbf[k]);
    fprintf(f, "],\n  \"roll_change_rms_lbf\": [");
    for (int k = 0; k < s->n_rc; k++)
        fprintf(f, "%s%.4f", k ? ", " : "", s->rc_rms_lbf[k]);
    fprintf(f, "]\n}\n");
    return outfile_close(&out, err, errlen);
}

int sim_plot(const char *csv_path, const char *png_path, const char *title, char *err,
             size_t errlen)
{
    char gp[4096];
    snprintf(gp, sizeof gp, "%s.gp", png_path);
    /* The script is kept beside the image to be run again, from wherever: its paths absolute.
     * Each path's room is large: on the heap, not the stack. */
    enum { ABS_LEN = 8400 };
    char *png_abs = malloc(2 * ABS_LEN), *csv_abs = png_abs ? png_abs + ABS_LEN : NULL;
    if (!png_abs) {
        snprintf(err, errlen, "%s: out of memory", gp);
        return -1;
    }
    if (gp_path(png_path, png_abs, ABS_LEN, err, errlen) != 0 ||
        gp_path(csv_path, csv_abs, ABS_LEN, err, errlen) != 0) {
        free(png_abs);
        return -1;
    }
    struct outfile out;
    FILE *f = outfile_open(&out, gp, OUT_REPLACE, err, errlen);
    if (!f) {
        snprintf(err, errlen, "%s: cannot write plot script: %s", gp, strerror(errno));
        free(png_abs);
        return -1;
    }
    fprintf(f,
            "set terminal pngcairo size 1200,1400 font 'Sans,10'\n"
            "set output '%s'\n"
            "set datafile separator ','\n"
            "set key autotitle columnhead outside right top\n"
            "set grid\n"
            "set multiplot layout 4,1 title '%s'\n"
            "set lmargin 12\nset rmargin 28\n"
            "set ylabel 'tension (lbf)'\n"
            "plot '%s' using 1:10 with lines lc rgb '#b0b0b0' title 'measured', "
            "'' using 1:11 with lines lw 2 lc rgb '#1f77b4' title 'true (load-cell span)'\n"
            "set ylabel 'pressure (psi)'\n"
            "plot '%s' using 1:7 with lines lw 2 lc rgb '#d62728' title 'P_c', "
            "'' using 1:8 with lines lc rgb '#ff9896' title 'P_{ref}'\n"
            "set ylabel 'carriage (in)'\n"
            "set y2label 'velocity (in/s)'\nset y2tics\nset ytics nomirror\n"
            "plot '%s' using 1:5 with lines lw 2 lc rgb '#2ca02c' title 'x_c', "
            "'' using 1:6 axes x1y2 with lines lc rgb '#98df8a' title 'v_c'\n"
            "unset y2label\nunset y2tics\nset ytics mirror\n"
            "set ylabel 'line speed (ft/min)'\nset xlabel 'time (s)'\n"
            "plot '%s' using 1:2 with lines lw 2 lc rgb '#9467bd' title 'v_p', "
            "'' using 1:3 with lines lw 2 lc rgb '#8c564b' title 'v_e', "
            "'' using 1:4 with lines dt 2 lc rgb '#e377c2' title 'v_e reference'\n"
            "unset multiplot\n",
            png_abs, title, csv_abs, csv_abs, csv_abs, csv_abs);
    free(png_abs);
    if (outfile_close(&out, err, errlen) != 0)
        return -1;
    const char *png[] = {png_path};
    return gnuplot_run(gp, png, 1, false, err, errlen);
}
