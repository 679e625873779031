#include "live.h"
#include "units.h"

#include <math.h>
#include <signal.h>
#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <time.h>
#ifdef ACCUM_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctlsock.h"
#include "eventlog.h"
#include "fsutil.h"
#include "hmi.h"
#include "hal_can.h"
#include "hal_cansensor.h"
#include "hal_clock.h"
#include "hal_modbus.h"
#include "recorder.h"
#include "rt.h"
#include "runner.h"
#include "supervisor.h"

/* Set by the handlers, read by the loop: lock-free atomics, not volatile sig_atomic_t, since the
 * handler may run in another thread (Modbus, the event logger, the command socket). The one
 * kind of file-scope state allowed here: a signal handler has no argument to find the run by;
 * everything else a run has is in its struct live_app. */
_Static_assert(ATOMIC_INT_LOCK_FREE == 2, "the signal flags are lock-free");
static atomic_int stop_flag, hup_flag;
static void on_signal(int s)
{
    (void)s;
    atomic_store(&stop_flag, 1);
}
static void on_hup(int s)
{
    (void)s;
    atomic_store(&hup_flag, 1);
}

void live_catch_signals(void)
{
    ctlsock_catch_signals(on_signal, on_hup);
}

/* What the summary needs, gathered by the runner's hook: plain arithmetic, no I/O. */
struct live_stats {
    double t_ref_n;
    uint64_t t0_ns;
    double dev_peak_n; /* measured, from 2 s on */
    double dev_peak_t_s;
    double dev_sq_sum;
    unsigned long n_dev, ticks, t_stale, p_stale;
    double p_min_pa, p_max_pa;
    struct live_row *rows; /* the --csv log, allocated before the loop */
    unsigned long n_rows, max_rows, decimation;
    struct ctlsock *cs; /* the command socket's status */
    struct recorder *recd;
    atomic_ulong alive; /* ticks, for the watchdog thread */
    const struct runner *r;
};

struct live_row {
    float t_s, t_meas_lbf, p_meas_psi, p_ref_psi, p_comp_psi, p_trim_psi, spool_cmd, spool_actual,
        v_hat_in_s;
    unsigned char t_ok, p_ok, v_ref_ok, mode;
};

static int write_csv(const char *path, const struct live_stats *s, char *err, size_t errlen)
{
    struct outfile out;
    char why[4400];
    FILE *f = outfile_open(&out, path, OUT_REPLACE, why, sizeof why);
    if (!f) {
        snprintf(err, errlen, "--csv %s", why);
        return -1;
    }
    fprintf(f, "time_s,t_meas_lbf,p_meas_psi,p_ref_psi,p_comp_psi,p_trim_psi,spool_cmd,spool_"
               "actual,v_hat_ins,"
               "t_ok,p_ok,v_ref_ok,mode\n");
    for (unsigned long i = 0; i < s->n_rows; i++) {
        const struct live_row *w = &s->rows[i];
        fprintf(f, "%.4f,%.2f,%.2f,%.2f,%.2f,%.2f,%.6f,%.6f,%.4f,%d,%d,%d,%s\n", w->t_s,
                w->t_meas_lbf, w->p_meas_psi, w->p_ref_psi, w->p_comp_psi, w->p_trim_psi,
                w->spool_cmd, w->spool_actual, w->v_hat_in_s, w->t_ok, w->p_ok, w->v_ref_ok,
                ctl_mode_name(w->mode));
    }
    if (outfile_close(&out, why, sizeof why) != 0) {
        snprintf(err, errlen, "--csv %s", why);
        return -1;
    }
    return 0;
}

static void hook(void *user, const struct runner_record *rec)
{
    struct live_stats *s = user;
    s->ticks++;
    atomic_store_explicit(&s->alive, s->ticks, memory_order_relaxed);
    if (s->cs)
        ctlsock_publish(s->cs, rec, s->r);
    if (s->recd) {
        struct rec_row row;
        rec_row_loop(&row, rec, (double)(rec->t_ns - s->t0_ns) * 1e-9);
        recorder_push(s->recd, &row, rec->t_ns);
    }
    if (!rec->in.t_ok)
        s->t_stale++;
    if (!rec->in.p_ok)
        s->p_stale++;
    else {
        s->p_min_pa = fmin(s->p_min_pa, rec->in.p_meas_pa);
        s->p_max_pa = fmax(s->p_max_pa, rec->in.p_meas_pa);
    }
    if ((double)(rec->t_ns - s->t0_ns) * 1e-9 >= 2.0 && rec->in.t_ok) {
        double d = rec->in.t_meas_n - s->t_ref_n;
        if (fabs(d) > s->dev_peak_n) {
            s->dev_peak_n = fabs(d);
            s->dev_peak_t_s = (double)(rec->t_ns - s->t0_ns) * 1e-9;
        }
        s->dev_sq_sum += d * d;
        s->n_dev++;
    }
    if (s->rows && s->n_rows < s->max_rows && rec->tick % s->decimation == 0) {
        const double lbf = LBF, psi = PSI;
        s->rows[s->n_rows++] =
            (struct live_row){.t_s = (float)((double)(rec->t_ns - s->t0_ns) * 1e-9),
                              .t_meas_lbf = (float)(rec->in.t_meas_n / lbf),
                              .p_meas_psi = (float)(rec->in.p_meas_pa / psi),
                              .p_ref_psi = (float)(rec->out.p_ref_pa / psi),
                              .p_comp_psi = (float)(rec->out.p_comp_pa / psi),
                              .p_trim_psi = (float)(rec->out.p_trim_pa / psi),
                              .spool_cmd = (float)rec->out.spool_cmd,
                              .spool_actual = (float)rec->in.spool_track,
                              .v_hat_in_s = (float)(rec->out.v_hat_mps / INCH),
                              .t_ok = rec->in.t_ok,
                              .p_ok = rec->in.p_ok,
                              .v_ref_ok = rec->in.v_ref_ok,
                              .mode = (unsigned char)rec->out.mode};
    }
}

static void print_figure(const char *name, const struct rt_figure *f)
{
    if (f->n == 0) {
        printf("  %-22s no samples\n", name);
        return;
    }
    printf("  %-22s min %8.1f  mean %8.1f  p99 %8.1f  p99.9 %8.1f  max %8.1f us\n", name,
           (double)f->min_ns * 1e-3, f->sum_ns / (double)f->n * 1e-3,
           rt_figure_quantile(f, 0.99) * 1e-3, rt_figure_quantile(f, 0.999) * 1e-3,
           (double)f->max_ns * 1e-3);
}

/* The loop's timing: min, mean, p99, max, and the wake-up latency's histogram (its non-empty
 * bins, 1 us wide, up to 2 ms). */
static void print_timing(const struct runner *r, unsigned long minflt, unsigned long majflt,
                         bool histogram)
{
    print_figure("wake-up latency", &r->stats.latency);
    print_figure("period", &r->stats.period);
    print_figure("execution", &r->stats.exec);
    printf("  page faults in the loop after its first second: %lu minor, %lu major\n", minflt,
           majflt);
    if (!histogram)
        return;
    printf("  wake-up latency histogram (us: cycles):");
    int shown = 0;
    for (int i = 0; i <= RT_HIST_US; i++)
        if (r->stats.latency.hist[i]) {
            printf("%s %d%s: %lu", shown % 8 ? "," : "\n   ", i, i == RT_HIST_US ? "+" : "",
                   r->stats.latency.hist[i]);
            shown++;
        }
    printf("\n");
}

/* The bare loop: no devices, the wall clock, the control step on no inputs. */
static int null_read(void *be, struct hal_sample *o)
{
    (void)be;
    *o = (struct hal_sample){.value = NAN, .t_ns = 0, .status = HAL_ABSENT};
    return 0;
}
static int null_speeds(void *be, struct hal_line_speeds *o)
{
    (void)be;
    struct hal_sample x = {.value = NAN, .t_ns = 0, .status = HAL_ABSENT};
    *o = (struct hal_line_speeds){x, x, x, x};
    return 0;
}
static int null_write(void *be, double cmd)
{
    (void)be;
    (void)cmd;
    return 0;
}
static const struct hal_sensor_ops null_sensor = {.read = null_read};
static const struct hal_speeds_ops null_speed_ops = {.read = null_speeds};
static const struct hal_valve_ops null_valve = {.write = null_write, .read_actual = null_read};

int live_check_rt(const struct accum_config *cfg, double seconds, char *err, size_t errlen)
{
    /* The loop's state, with its timing histograms, allocated before the memory is locked. */
    struct runner *r = calloc(1, sizeof *r);
    if (!r) {
        snprintf(err, errlen, "check-rt: out of memory");
        return 1;
    }
    char msg[512];
    int rc = rt_setup(&cfg->rt, msg, sizeof msg);
    printf("check-rt: %s\n", msg);
    if (rc != 0) {
        snprintf(err, errlen, "rt.require is on and the real-time set-up failed: %s", msg);
        free(r);
        return 1;
    }
    struct hal h;
    hal_wall_clock_bind(&h);
    h.load_cell = (struct hal_sensor){&null_sensor, NULL};
    h.pressure = (struct hal_sensor){&null_sensor, NULL};
    h.position = (struct hal_sensor){&null_sensor, NULL};
    h.speeds = (struct hal_speeds){&null_speed_ops, NULL};
    h.valve = (struct hal_valve){&null_valve, NULL};
    struct runner_limits lim = {.max_age_load_cell_s = cfg->max_age_load_cell_s,
                                .max_age_pressure_s = cfg->max_age_pressure_s,
                                .max_age_speed_s = cfg->max_age_speed_s};
    runner_init(r, &h, &cfg->ctl, &lim, NULL, NULL);
    long ticks = (long)(seconds / cfg->loop_period_s), warm = (long)(1.0 / cfg->loop_period_s);
    unsigned long mn0 = 0, mj0 = 0, mn1, mj1;
    signal(SIGINT, on_signal);
    for (long k = 0; k < ticks + warm && !atomic_load_explicit(&stop_flag, memory_order_relaxed);
         k++) {
        if (k == warm) {
            rt_page_faults(&mn0, &mj0);
            runner_init(r, &h, &cfg->ctl, &lim, NULL, NULL); /* the figures from here */
        }
        if (runner_tick(r) != 0) {
            snprintf(err, errlen, "the clock failed at tick %ld", k);
            free(r);
            return 1;
        }
    }
    rt_page_faults(&mn1, &mj1);
    printf("check-rt: %lu cycles of %.3f ms on the bare loop (after 1 s of warm-up), overruns "
           "%lu\n",
           (unsigned long)r->ticks, cfg->loop_period_s * 1e3, r->timing.overruns);
    print_timing(r, mn1 - mn0, mj1 - mj0, true);
    free(r);
    return 0;
}

/* Under systemd: READY once the loop runs, then WATCHDOG (and STATUS) every 250 ms while the
 * loop's cycle count advances; a loop that hangs stops the pings and systemd restarts it (the
 * valve meanwhile goes to its fail-safe on its heartbeat timeout). Its own thread: the loop
 * does no I/O for it. */
struct notifier {
    struct live_stats *st;
    struct ctlsock *cs; /* the loop's published status */
    atomic_bool stop;
    pthread_t th;
    bool running;
};

#ifdef ACCUM_HAVE_SYSTEMD
static int status_state(struct ctlsock *cs)
{
    struct ctl_status s;
    memset(&s, 0, sizeof s);
    ctlsock_status(cs, &s);
    return s.state;
}
#endif

static void *notify_thread(void *arg)
{
    struct notifier *n = arg;
    unsigned long last = 0;
    bool ready = false;
    while (!atomic_load(&n->stop)) {
        struct timespec ts = {0, 250000000L};
        nanosleep(&ts, NULL);
        unsigned long now = atomic_load_explicit(&n->st->alive, memory_order_relaxed);
        if (now == last)
            continue; /* the loop has not moved: no ping */
        last = now;
#ifdef ACCUM_HAVE_SYSTEMD
        char msg[160];
        snprintf(msg, sizeof msg, "%sWATCHDOG=1\nSTATUS=%s, %lu cycles", ready ? "" : "READY=1\n",
                 sup_state_name(status_state(n->cs)), now);
        sd_notify(0, msg);
#endif
        ready = true;
    }
    return NULL;
}

/* Everything one run owns: built at its start, zeroed (as the devices and services expect
 * before they start), and freed at its end with every thread of the run stopped, so that a
 * process can run twice. Allocated once, before the memory is locked; the loop only uses it. */
struct live_app {
    struct hal_modbus mb;
    struct hal_can can;
    struct hal_cansensor csens[CAN_SENSOR_COUNT];
    bool on_can[CAN_SENSOR_COUNT];
    struct hal h;
    struct live_stats st;
    struct supervisor sup;
    struct eventlog ev;
    struct recorder recd;
    struct ctlsock cs;
    struct hmi hm;
    struct runner r;
    struct notifier nt;
    long ticks;             /* the run's length, without --forever */
    long k_stop;            /* the tick a stop was asked for at, or -1 */
    unsigned long mn0, mj0; /* the page faults after the loop's first second */
};

/* The devices: the Modbus backend, the valve's CAN socket and the CAN sensors on it, bound to
 * the loop's HAL on the wall clock. 0, or 1 with err set and nothing left open. */
static int open_devices(struct live_app *a, const struct accum_config *cfg, char *err,
                        size_t errlen)
{
    if (hal_modbus_start(&a->mb, &cfg->mb, err, errlen) != 0)
        return 1;
    struct c408_master_cfg cc = config_can_master(cfg);
    char msg[256];
    if (hal_can_open(&a->can, cfg->can.ifname, &cc, msg, sizeof msg) != 0) {
        snprintf(err, errlen, "--can %s: %s", cfg->can.ifname, msg);
        hal_modbus_stop(&a->mb);
        return 1;
    }
    /* The CANopen sensors on the valve's socket, with its SYNC; added before the bind, which
     * starts every master on the loop's clock. */
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        struct c404_master_cfg sc;
        if (!config_can_sensor(cfg, i, &sc))
            continue;
        if (hal_cansensor_open(&a->csens[i], &a->can, &sc, msg, sizeof msg) != 0) {
            snprintf(err, errlen, "can.%s.node %u on %s: %s",
                     i == CAN_SENSOR_LOAD_CELL ? "load_cell" : "pressure", (unsigned)sc.node,
                     cfg->can.ifname, msg);
            hal_can_close(&a->can);
            hal_modbus_stop(&a->mb);
            return 1;
        }
        a->on_can[i] = true;
    }
    hal_wall_clock_bind(&a->h);
    hal_modbus_bind(&a->mb, &a->h);
    hal_can_bind(&a->can, &a->h);
    if (a->on_can[CAN_SENSOR_LOAD_CELL])
        hal_cansensor_bind(&a->csens[CAN_SENSOR_LOAD_CELL], &a->h.load_cell);
    if (a->on_can[CAN_SENSOR_PRESSURE])
        hal_cansensor_bind(&a->csens[CAN_SENSOR_PRESSURE], &a->h.pressure);
    return 0;
}

/* What runs beside the loop, each after what it needs: the summary's figures (and the --csv
 * rows), the supervisor and its event log, the flight recorder, the command socket, the
 * real-time set-up, the HMI. 0, or 1 with err set, the event log's last line saying what
 * failed, and everything closed, the devices too. */
static int start_services(struct live_app *a, const struct accum_config *cfg,
                          const struct live_opts *o, char *err, size_t errlen)
{
    const char *why = NULL; /* the event log's last line on a failed start */
    a->st.t_ref_n = cfg->ctl.t_ref_n;
    a->st.p_min_pa = INFINITY;
    a->st.p_max_pa = -INFINITY;
    a->ticks = (long)(o->seconds / cfg->loop_period_s);
    if (o->csv) {
        a->st.decimation = (unsigned long)cfg->log_decimation;
        a->st.max_rows = (unsigned long)a->ticks / a->st.decimation + 2;
        a->st.rows = calloc(a->st.max_rows, sizeof *a->st.rows);
        if (!a->st.rows) {
            snprintf(err, errlen, "--csv: no memory for %lu rows", a->st.max_rows);
            goto fail_can;
        }
    }
    sup_init(&a->sup, &cfg->sup, &cfg->ctl.model);
    if (eventlog_open(&a->ev, cfg->events_path, &a->sup, err, errlen) != 0)
        goto fail_can;
    eventlog_set_journal(&a->ev, cfg->events_journal);
    char note[200];
    snprintf(note, sizeof note, "accumctl run: start, valve node %d on %s, %g s",
             cfg->can.valve_node, cfg->can.ifname, o->seconds);
    eventlog_note(&a->ev, note);
    /* The faults' log that cannot be written is found before the loop starts. */
    if (eventlog_error(&a->ev, err, errlen) != 0 || eventlog_start_thread(&a->ev, err, errlen) != 0)
        goto fail_log;
    /* Its ring touched and its writer started before the real-time set-up locks the memory
     * and makes the threads started after it SCHED_FIFO. */
    if (recorder_init(&a->recd, &cfg->rec, cfg->loop_period_s, &a->sup, cfg->events_path, err,
                      errlen) != 0 ||
        recorder_start_thread(&a->recd, err, errlen) != 0) {
        why = "accumctl run: the flight recorder failed";
        goto fail_rec;
    }
    int sock_rc = ctlsock_init(&a->cs, cfg, &a->sup, cfg->events_path, err, errlen);
    if (sock_rc == 0) {
        a->cs.stream = recorder_serve; /* record: the flight recorder's rows */
        a->cs.stream_user = &a->recd;
        sock_rc = ctlsock_listen(&a->cs, err, errlen);
    }
    if (sock_rc != 0) {
        why = "accumctl run: the command socket failed";
        goto fail_sock;
    }
    char rtmsg[512];
    if (rt_setup(&cfg->rt, rtmsg, sizeof rtmsg) != 0) {
        snprintf(err, errlen, "rt.require is on and the real-time set-up failed: %s", rtmsg);
        why = "accumctl run: the real-time set-up failed";
        goto fail_sock;
    }
    printf("run: real-time: %s\n", rtmsg);
    fflush(stdout);
    if (cfg->hmi_enabled && hmi_start(&a->hm, cfg, &a->cs, err, errlen) != 0) {
        why = "accumctl run: the HMI server failed";
        goto fail_sock;
    }
    return 0;

fail_sock:
    ctlsock_close(&a->cs);
fail_rec:
    recorder_close(&a->recd);
fail_log:
    eventlog_close(&a->ev, why);
fail_can:
    free(a->st.rows);
    hal_can_close(&a->can);
    hal_modbus_stop(&a->mb);
    return 1;
}

/* The loop on the devices, with the supervisor, the hook's figures and the command socket's
 * coefficients; the notifier watching it. */
static void start_loop(struct live_app *a, const struct accum_config *cfg,
                       const struct live_opts *o)
{
    struct runner_limits lim = {cfg->max_age_load_cell_s, cfg->max_age_pressure_s,
                                cfg->max_age_speed_s, cfg->rt_overrun_count,
                                cfg->rt_overrun_periods};
    runner_init(&a->r, &a->h, ctlsock_coef(&a->cs), &lim, hook, &a->st);
    runner_set_supervisor(&a->r, &a->sup);
    a->st.cs = &a->cs;
    a->st.recd = &a->recd;
    a->st.r = &a->r;
    a->cs.reload = o->reload;
    atomic_init(&a->st.alive, 0);
    a->nt.st = &a->st;
    a->nt.cs = &a->cs;
    atomic_init(&a->nt.stop, false);
    a->nt.running = rt_thread_create(&a->nt.th, "accum-notify", notify_thread, &a->nt) == 0;
    a->st.t0_ns = hal_mono_ns();
}

/* The loop, for the run's ticks (or --forever) and through a stop's ramp. 0, or 1 with err
 * set if the clock failed. */
static int run_loop(struct live_app *a, const struct accum_config *cfg, const struct live_opts *o,
                    char *err, size_t errlen)
{
    int rc = 0;
    /* SIGTERM or SIGINT: the supervisor ramps to the safe pressure (for at most 10 s), then
     * the run ends. */
    const long shutdown_ticks = (long)(10.0 / cfg->loop_period_s);
    const long ticks = a->ticks;
    long k_stop = -1;
    for (long k = 0; o->forever || k < ticks || k_stop >= 0; k++) {
        if (k_stop < 0 && atomic_load_explicit(&stop_flag, memory_order_relaxed)) {
            sup_shutdown(&a->sup);
            k_stop = k;
        }
        if (k_stop >= 0 && k > k_stop && (sup_safe_reached(&a->sup) || k - k_stop > shutdown_ticks))
            break;
        if (k == (long)(1.0 / cfg->loop_period_s))
            rt_page_faults(&a->mn0, &a->mj0);
        if (atomic_load_explicit(&hup_flag, memory_order_relaxed) &&
            atomic_exchange(&hup_flag, 0)) {
            ctlsock_request_reload(&a->cs); /* the server thread does it */
        }
        ctlsock_tick(&a->cs, &a->r, &a->sup);
        if (runner_tick(&a->r) != 0) {
            snprintf(err, errlen, "the clock failed at tick %ld", k);
            rc = 1;
            break;
        }
    }
    a->k_stop = k_stop;
    return rc;
}

/* The run's summary: the valve and the CAN sensors, the tension and pressure figures, the
 * loop's timing, the supervisor, the Modbus buses. */
static void print_summary(struct live_app *a)
{
    double lbf = LBF, psi = PSI;
    unsigned long mn1, mj1;
    printf("run: %lu ticks on the wall clock, valve %s (phase %d, fault '%s'), CAN rx %lu tx %lu\n",
           a->st.ticks, d408_state_name(a->can.m.valve_state), a->can.m.phase,
           c408_fault_name(a->can.m.fault), a->can.rx_frames, a->can.tx_frames);
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        if (!a->on_can[i])
            continue;
        char reason[200];
        struct hal_sample cur;
        hal_cansensor_sample(&a->csens[i], &cur);
        hal_cansensor_reason(&a->csens[i], reason, sizeof reason);
        printf("  CAN %-9s node %u: %s, %lu TPDOs (%lu malformed), %s\n", can_sensor_names[i],
               (unsigned)a->csens[i].m.cfg.node, hal_status_name(cur.status), a->csens[i].m.tpdo_rx,
               a->csens[i].m.tpdo_malformed, reason);
    }
    printf("  tension set-point          %8.1f lbf\n", a->st.t_ref_n / lbf);
    printf("  peak deviation, measured   %8.1f lbf  (load cell over %s, from t=2 s), at t=%.2f "
           "s\n",
           a->st.dev_peak_n / lbf, a->on_can[CAN_SENSOR_LOAD_CELL] ? "CAN" : "Modbus",
           a->st.dev_peak_t_s);
    printf("  RMS deviation, measured    %8.2f lbf\n",
           a->st.n_dev ? sqrt(a->st.dev_sq_sum / (double)a->st.n_dev) / lbf : NAN);
    printf("  pressure range             %8.1f .. %.1f psi\n", a->st.p_min_pa / psi,
           a->st.p_max_pa / psi);
    printf("  ticks without a fresh load cell %lu, pressure %lu\n", a->st.t_stale, a->st.p_stale);
    printf("  overruns %lu (deadlines skipped %lu, latest start %.3f ms late)%s%s\n",
           a->r.timing.overruns, a->r.timing.skipped, (double)a->r.timing.max_late_ns * 1e-6,
           a->r.timing.fault ? "; FAULT: " : "", a->r.timing.fault ? a->r.timing.fault_reason : "");
    rt_page_faults(&mn1, &mj1);
    print_timing(&a->r, a->mn0 ? mn1 - a->mn0 : 0, a->mj0 ? mj1 - a->mj0 : 0, false);
    char faults[200] = "";
    for (int f = 0; f < SUPF_COUNT; f++)
        if (a->sup.latched[f]) {
            size_t n = strlen(faults);
            snprintf(faults + n, sizeof faults - n, "%s%s", n ? ", " : "", sup_fault_name(f));
        }
    printf("  supervisor %s%s%s%s\n", sup_state_name(a->sup.state),
           faults[0] ? ", faults latched: " : "", faults,
           a->k_stop >= 0 ? (sup_safe_reached(&a->sup) ? "; stopped at the safe pressure"
                                                       : "; stopped (the safe pressure not "
                                                         "reached within 10 s)")
                          : "");
    double wall_s = (double)(hal_mono_ns() - a->st.t0_ns) * 1e-9;
    for (int k = 0; k < a->mb.n_bus; k++) {
        const struct mb_bus *b = &a->mb.bus[k];
        unsigned long n = atomic_load(&b->st.reads);
        char counts[1024];
        mb_stats_format(&b->st, counts, sizeof counts);
        printf("  Modbus bus %d: %.0f reads/s; %s\n", k + 1, wall_s > 0 ? (double)n / wall_s : 0.0,
               counts);
    }
}

/* Everything stopped, the socket's server before the recorder whose ring it reads, the event
 * log last; its and the recorder's figures, and the --csv log. Returns rc, or 1 if the CSV or
 * the event log failed. */
static int stop_run(struct live_app *a, const struct accum_config *cfg, const struct live_opts *o,
                    int rc, char *err, size_t errlen)
{
    if (a->nt.running) {
        atomic_store(&a->nt.stop, true);
        pthread_join(a->nt.th, NULL);
    }
#ifdef ACCUM_HAVE_SYSTEMD
    sd_notify(0, "STOPPING=1");
#endif
    hmi_stop(&a->hm);
    ctlsock_close(&a->cs);
    recorder_close(&a->recd); /* after the socket's server, which reads the ring */
    hal_can_close(&a->can);
    hal_modbus_stop(&a->mb);
    char note[200];
    snprintf(note, sizeof note, "accumctl run: stop, state %s", sup_state_name(a->sup.state));
    eventlog_close(&a->ev, note); /* stops the thread, drains, notes */
    printf("  event log %s: %lu lines, %lu faults\n", cfg->events_path, a->ev.lines, a->ev.faults);
    if (a->recd.files)
        printf("  flight recorder: %lu fault file%s, the last %s\n", a->recd.files,
               a->recd.files == 1 ? "" : "s", a->recd.last_file);
    if (a->recd.write_errors)
        printf("  flight recorder: %lu fault file%s not written: %s\n", a->recd.write_errors,
               a->recd.write_errors == 1 ? "" : "s", a->recd.last_err);
    if (o->csv && write_csv(o->csv, &a->st, err, errlen) != 0)
        rc = 1;
    else if (rc == 0 && eventlog_error(&a->ev, err, errlen) != 0)
        rc = 1;
    free(a->st.rows);
    return rc;
}

int live_run(const struct accum_config *cfg, const struct live_opts *o, char *err, size_t errlen)
{
    /* Again, for a caller that has not (a stop or a reload asked for during the start-up is
     * taken once the loop runs). */
    live_catch_signals();
    struct live_app *a = calloc(1, sizeof *a);
    if (!a) {
        snprintf(err, errlen, "run: out of memory");
        return 1;
    }
    int rc = 1;
    if (open_devices(a, cfg, err, errlen) == 0 && start_services(a, cfg, o, err, errlen) == 0) {
        start_loop(a, cfg, o);
        rc = run_loop(a, cfg, o, err, errlen);
        print_summary(a);
        rc = stop_run(a, cfg, o, rc, err, errlen);
    }
    free(a);
    return rc;
}
