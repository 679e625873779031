/* accum_devsim - the plant presented as real devices: the closed loop runs in-process on the
 * wall clock (1 kHz), and every Modbus signal enabled in the configuration is served by one
 * Modbus TCP slave, at the signal's address, type, order, scale and unit, with the value the
 * simulated sensor reads. So accumctl's Modbus backend, mbpoll or a PLC can read the simulated
 * load cell, pressure transmitter, position and line speeds over the real protocol.
 * With --can IFNAME the valve is a CiA 408 amplifier on that CAN interface instead (node
 * --node, can.valve.node by default): the controller is then outside, and the plant's spool follows
 * the set-point the amplifier receives (centre unless it is ACTIVE), with its actual position
 * reported back by TPDO1. The plant is held in its initial equilibrium until the valve is first
 * ACTIVE (as a line waits for its tension controller before it runs): the roll change's clock
 * starts then, as the in-process run's starts with its controller. At the end it prints the
 * tension's peak deviation (true, from the start of the carriage's motion, as accumctl sim counts
 * it), and with profile.count > 1 each roll change's (from its A to the next A) and their mean.
 * With --lockstep (and --can) the plant's clock is the master's SYNC: one tick per SYNC, with the
 * set-point of the RPDO before it, instead of the wall clock. A hardware-in-the-loop rig on a
 * slow or shared machine (an emulated CPU) then gives the controller the plant it would have on
 * time: a late controller tick does not let the plant run on under an old command, and a late
 * simulator catches up tick by tick with the commands that were sent. The plant stands still
 * while the master sends no SYNC (before RUN, in a valve fault, after it stops).
 *
 * usage: accum_devsim [--config F] [--set k=v]... [--port P] [--seconds S]
 *                     [--fault KIND@T0-T1 | --fault KIND@signal]
 *                     (KIND: silent, late, exception, drop)
 *                     [--can IFNAME [--node N] [--lockstep]
 *                      [--can-load-cell N] [--can-pressure N]
 *                      [--can-fault KIND@T | --can-fault KIND@T0-T1]] [--csv FILE]
 *                     (KIND: load_cell_heartbeat, load_cell_tpdo, pressure_heartbeat,
 *                      pressure_tpdo)
 * --can-load-cell N and --can-pressure N put the load cell and the pressure transmitter on the
 * CAN interface too, as CiA 404 measuring devices at those nodes (cia404.h): each answers every
 * SYNC with TPDO1 once the master has mapped it, the load cell's value in N, the transmitter's
 * in bar (a master takes it with scale 1e5), what the plant's sensors read when the frame
 * is answered.
 * --can-fault stops that CAN sensor's heartbeat or its TPDO1 from T (to the end) or from T0 to
 * T1 s of the simulator's time, as sim.can_fault does in accumctl sim's rig; each change is
 * printed as it takes effect, with the monotonic clock, so a test can time the master's
 * reaction.
 * --fault KIND@T0-T1 injects the fault from T0 to T1 s of the simulator's time; KIND@signal
 * injects it from a SIGUSR1 to the next SIGUSR2, as often as they come, so a test turns it on
 * and off at the moments it chooses. Each change is printed as it takes effect ("fault KIND
 * on" / "fault KIND off"). --port 0 serves on a free port that the kernel chooses; the
 * start-up line names it. --csv writes the plant's truth every 10 ms: time, tension,
 * pressure, spool, carriage. */
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "busrig.h"
#include "units.h"
#include "fsutil.h"
#include "can_sensor_dev.h"
#include "can_valve_dev.h"
#include "hal_clock.h"
#include "hal_modbus.h"
#include "hal_sim.h"
#include "mb_slave.h"
#include "params.h"
#include "runner.h"

static volatile sig_atomic_t stop;
static void on_signal(int s)
{
    (void)s;
    stop = 1;
}

/* --fault KIND@signal: on at SIGUSR1, off at SIGUSR2. */
static volatile sig_atomic_t fault_signalled;
static void on_fault_signal(int s)
{
    fault_signalled = s == SIGUSR1;
}

/* --can-fault's kinds: which sensor, and its heartbeat or its TPDO1. */
static const char *const can_fault_kinds[] = {"load_cell_heartbeat", "load_cell_tpdo",
                                              "pressure_heartbeat", "pressure_tpdo"};

/* --can-fault KIND@T or KIND@T0-T1: 0 with *kind, *t0 and *t1 (infinite without T1) set, or -1
 * with err naming the value and what is accepted. */
static int parse_can_fault(const char *v, int *kind, double *t0, double *t1, char *err,
                           size_t errlen)
{
    const char *at = strchr(v, '@');
    size_t n = at ? (size_t)(at - v) : strlen(v);
    *kind = -1;
    for (int k = 0; k < 4; k++)
        if (strlen(can_fault_kinds[k]) == n && !strncmp(v, can_fault_kinds[k], n))
            *kind = k;
    if (*kind < 0) {
        snprintf(err, errlen,
                 "--can-fault %s: unknown kind '%.*s' (load_cell_heartbeat, load_cell_tpdo, "
                 "pressure_heartbeat, pressure_tpdo)",
                 v, (int)n, v);
        return -1;
    }
    char tail[2];
    if (at && sscanf(at + 1, "%lf-%lf%1s", t0, t1, tail) == 2) {
        /* from T0 to T1 */
    } else if (at && sscanf(at + 1, "%lf%1s", t0, tail) == 1) {
        *t1 = INFINITY;
    } else {
        snprintf(err, errlen, "--can-fault %s: expected KIND@T or KIND@T0-T1 (seconds)", v);
        return -1;
    }
    if (!(isfinite(*t0) && *t0 >= 0.0 && *t1 > *t0)) {
        snprintf(err, errlen, "--can-fault %s: the times must be 0 <= T0 < T1 s", v);
        return -1;
    }
    return 0;
}

/* The amplifier's state changes, with the time since the start and on the monotonic clock (the
 * controller's loss shows as ACTIVE -> FAULT_HOLD when its heartbeat stops; a test compares
 * that with when it killed the controller). */
static void report_state(const struct can_valve_dev *v, int *last, uint64_t t0_ns)
{
    if (v->v.state == *last)
        return;
    if (*last >= 0) {
        uint64_t now = hal_mono_ns();
        printf("accum_devsim: valve %s -> %s at %.3f s (monotonic clock %.3f s)\n",
               d408_state_name(*last), d408_state_name(v->v.state), (double)(now - t0_ns) * 1e-9,
               (double)now * 1e-9);
    }
    fflush(stdout);
    *last = v->v.state;
}

/* One plant tick under the amplifier: its spool sent where the amplifier sends it (in p/Q its
 * pressure set-point and flow limit to the valve's own loop), and the plant's spool and the
 * valve's transducer reported back (the next TPDO1). 0, or -1 if the clock failed. */
static int step_plant(struct hal *h, struct can_valve_dev *valve, uint64_t tick_ns)
{
    can_valve_dev_drive(valve, &h->valve);
    uint64_t now = h->clock.ops->now_ns(h->clock.be);
    if (h->clock.ops->wait_until(h->clock.be, now + tick_ns) != 0)
        return -1;
    can_valve_dev_sense(valve, &h->valve);
    return 0;
}

/* The command line's choices. */
struct devsim_opts {
    int port;
    double seconds, f0, f1; /* --seconds; --fault's T0 and T1 */
    int fault;              /* MBF_* */
    bool fault_by_signal;
    const char *fault_kind; /* --fault's value, "" without */
    const char *can_if, *csv_path;
    int node, lc_node, pt_node; /* --node, else can.valve.node */
    bool lockstep;
    int can_fault; /* an index into can_fault_kinds */
    double cf0, cf1;
    const char *can_fault_arg;
};

/* The run: the plant, the devices it is served by, and what the loop measures. */
struct devsim {
    struct devsim_opts o;
    struct accum_config cfg;
    char err[512];
    struct profile pr;
    struct hal_sim *hs;
    struct hal h;
    struct runner r;
    struct can_valve_dev valve;
    struct can_sensor_dev sens;
    int k_lc, k_pt; /* the load cell's and the transmitter's index in sens.dev, or -1 */
    FILE *csv;
    struct outfile csv_out;
    struct mb_slave sl;
    struct sensor_bank bank;
    bool fault_on, can_fault_on;
    uint64_t tick_ns;
    double dev_peak_n, dev_peak_t;
    double rc_peak_n[PROFILE_MAX_ROLL_CHANGES];
    int rc; /* the roll change under way: from its A to the next one's, as accumctl sim's */
    bool held;
    uint64_t t_open_ns;
    int last_state;
};

/* The error in d->err, said; the exit status of a bad use or a failed set-up. */
static int bad(const struct devsim *d)
{
    fprintf(stderr, "accum_devsim: %s\n", d->err);
    return 2;
}

/* --fault KIND@T0-T1 or KIND@signal. 0, or 2 (said on stderr). */
static int parse_fault(struct devsim_opts *o, const char *v)
{
    char kind[32], tail[2];
    if (sscanf(v, "%31[a-z]@signal%1s", kind, tail) == 1 && !strcmp(v + strlen(kind), "@signal")) {
        o->fault_by_signal = true;
    } else if (sscanf(v, "%31[a-z]@%lf-%lf%1s", kind, &o->f0, &o->f1, tail) != 3) {
        fprintf(stderr, "accum_devsim: --fault %s: expected KIND@T0-T1 or KIND@signal\n", v);
        return 2;
    }
    o->fault = !strcmp(kind, "silent")      ? MBF_SILENT
               : !strcmp(kind, "late")      ? MBF_LATE
               : !strcmp(kind, "exception") ? MBF_EXCEPTION
               : !strcmp(kind, "drop")      ? MBF_DROP
                                            : -1;
    if (o->fault < 0) {
        fprintf(stderr, "accum_devsim: --fault %s: unknown kind\n", kind);
        return 2;
    }
    o->fault_kind = v;
    return 0;
}

/* A CANopen node id option's value: 1..127, or 0 (said on stderr). */
static int node_id(const char *opt, const char *v)
{
    int n = atoi(v);
    if (n < 1 || n > 127) {
        fprintf(stderr, "accum_devsim: %s %s: a CANopen node id is 1..127\n", opt, v);
        return 0;
    }
    return n;
}

/* The options, each in turn, onto the default configuration. 0, or 2 (said on stderr). */
static int parse_args(struct devsim *d, int argc, char **argv)
{
    struct devsim_opts *o = &d->o;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--lockstep")) {
            o->lockstep = true;
            continue;
        }
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "accum_devsim: %s needs a value\n", a);
            return 2;
        }
        i++;
        if (!strcmp(a, "--config")) {
            if (config_load_ini(&d->cfg, v, d->err, sizeof d->err) != 0)
                return bad(d);
        } else if (!strcmp(a, "--set")) {
            if (param_set_assignment(&d->cfg, v, d->err, sizeof d->err) != 0)
                return bad(d);
        } else if (!strcmp(a, "--port")) {
            o->port = atoi(v);
        } else if (!strcmp(a, "--can")) {
            o->can_if = v;
        } else if (!strcmp(a, "--node")) {
            if (!(o->node = node_id(a, v)))
                return 2;
        } else if (!strcmp(a, "--can-load-cell") || !strcmp(a, "--can-pressure")) {
            int n = node_id(a, v);
            if (!n)
                return 2;
            *(!strcmp(a, "--can-load-cell") ? &o->lc_node : &o->pt_node) = n;
        } else if (!strcmp(a, "--can-fault")) {
            if (parse_can_fault(v, &o->can_fault, &o->cf0, &o->cf1, d->err, sizeof d->err) != 0)
                return bad(d);
            o->can_fault_arg = v;
        } else if (!strcmp(a, "--csv")) {
            o->csv_path = v;
        } else if (!strcmp(a, "--seconds")) {
            o->seconds = atof(v);
        } else if (!strcmp(a, "--fault")) {
            if (parse_fault(o, v) != 0)
                return 2;
        } else {
            fprintf(stderr, "accum_devsim: unknown option %s\n", a);
            return 2;
        }
    }
    return 0;
}

/* The options that only go together, the configuration finalized, the CAN nodes apart. 0, or
 * 2 (said on stderr). */
static int check_args(struct devsim *d)
{
    struct devsim_opts *o = &d->o;
    if (o->lockstep && !o->can_if) {
        fprintf(stderr, "accum_devsim: --lockstep needs --can (the plant steps on the master's "
                        "SYNC)\n");
        return 2;
    }
    if ((o->lc_node || o->pt_node) && !o->can_if) {
        fprintf(stderr, "accum_devsim: --can-load-cell and --can-pressure need --can (the "
                        "sensors are on the valve's CAN interface)\n");
        return 2;
    }
    if (o->can_fault >= 0 && !(o->can_fault < 2 ? o->lc_node : o->pt_node)) {
        fprintf(stderr, "accum_devsim: --can-fault %s: the %s is not on CAN (no %s)\n",
                o->can_fault_arg, o->can_fault < 2 ? "load cell" : "pressure transmitter",
                o->can_fault < 2 ? "--can-load-cell" : "--can-pressure");
        return 2;
    }
    d->cfg.hal.realtime = !o->lockstep;
    if (config_finalize(&d->cfg, d->err, sizeof d->err) != 0)
        return bad(d);
    if (!o->node)
        o->node = d->cfg.can.valve_node;
    if ((o->lc_node && (o->lc_node == o->node || o->lc_node == o->pt_node)) ||
        (o->pt_node && o->pt_node == o->node)) {
        fprintf(stderr,
                "accum_devsim: CAN nodes valve %d, load cell %d, pressure %d: each its own\n",
                o->node, o->lc_node, o->pt_node);
        return 2;
    }
    if (o->lockstep && d->cfg.can.sync_period_s > 0.0) {
        fprintf(stderr,
                "accum_devsim: --lockstep steps the plant one tick per SYNC: it needs "
                "can.sync_period 0 (a SYNC every tick), not %g ms\n",
                d->cfg.can.sync_period_s * 1e3);
        return 2;
    }
    return 0;
}

/* The plant on its profile and the in-process loop; then the CAN valve and sensors, if any.
 * 0, or -1 with d->err. */
static int open_plant(struct devsim *d)
{
    struct accum_config *cfg = &d->cfg;
    /* The closed loop: a hold (line running, carriage still) unless a scenario is set. */
    if (cfg->sim.scenario == SCN_ROLL_CHANGE) {
        if (profile_roll_change(&cfg->rc, cfg->plant.n_spans, &d->pr, d->err, sizeof d->err) != 0)
            return -1;
    } else {
        profile_hold(cfg->rc.v_process_mps, d->o.seconds, &d->pr);
    }
    double p0 = (cfg->plant.m_c_kg * cfg->plant.g_mps2 + cfg->plant.n_spans * cfg->ctl.t_ref_n) /
                cfg->plant.a_cyl_m2;
    d->hs = hal_sim_create(&cfg->plant, &d->pr, &cfg->hal, cfg->sim.x_start_m, p0, d->err,
                           sizeof d->err);
    if (!d->hs)
        return -1;
    hal_sim_bind(d->hs, &d->h);
    struct runner_limits lim = {.max_age_load_cell_s = cfg->max_age_load_cell_s,
                                .max_age_pressure_s = cfg->max_age_pressure_s,
                                .max_age_speed_s = cfg->max_age_speed_s};
    runner_init(&d->r, &d->h, &cfg->ctl, &lim, NULL, NULL);
    if (d->o.can_if &&
        can_valve_dev_open(&d->valve, d->o.can_if, (uint8_t)d->o.node, d->err, sizeof d->err) != 0)
        return -1;
    d->valve.v.p_range_pa = cfg->hal.pq.range_pa; /* its transducer, for a p/Q master */
    d->sens.fd = -1;
    d->k_lc = -1;
    d->k_pt = -1;
    if (d->o.lc_node || d->o.pt_node) {
        uint8_t nodes[2];
        int n_s = 0;
        if (d->o.lc_node)
            nodes[d->k_lc = n_s++] = (uint8_t)d->o.lc_node;
        if (d->o.pt_node)
            nodes[d->k_pt = n_s++] = (uint8_t)d->o.pt_node;
        if (can_sensor_dev_open(&d->sens, d->o.can_if, nodes, n_s, d->err, sizeof d->err) != 0)
            return -1;
    }
    return 0;
}

/* The CSV, the Modbus slave and its sensor bank, the signals; the start-up line. 0, or -1
 * with d->err. */
static int open_outputs(struct devsim *d)
{
    if (d->o.csv_path) {
        d->csv = outfile_open(&d->csv_out, d->o.csv_path, OUT_STREAM, d->err, sizeof d->err);
        if (!d->csv) {
            snprintf(d->err, sizeof d->err, "--csv %.400s: %s", d->o.csv_path, strerror(errno));
            return -1;
        }
        /* A buffer large enough that the run writes to the file at the end, not in the loop. */
        static char csv_buf[1 << 22];
        setvbuf(d->csv, csv_buf, _IOFBF, sizeof csv_buf);
        fprintf(d->csv, "t_s,tension_lbf,p_cyl_psi,spool,x_c_in,v_c_in_s,stuck\n");
    }
    memset(&d->sl, 0, sizeof d->sl);
    d->sl.tcp = 1;
    snprintf(d->sl.host, sizeof d->sl.host, "127.0.0.1");
    d->sl.port = d->o.port;
    /* The fault's signals go to this thread, not to the slave's (which they would interrupt):
     * the slave's thread starts with them blocked. */
    sigset_t usr, old_mask;
    sigemptyset(&usr);
    sigaddset(&usr, SIGUSR1);
    sigaddset(&usr, SIGUSR2);
    pthread_sigmask(SIG_BLOCK, &usr, &old_mask);
    int started = mb_slave_start(&d->sl, d->err, sizeof d->err);
    pthread_sigmask(SIG_SETMASK, &old_mask, NULL);
    if (started != 0)
        return -1;
    sensor_bank_init(&d->bank, &d->sl, &d->cfg.mb);
    int n_on = 0;
    for (int i = 0; i < MBS_COUNT; i++)
        n_on += d->cfg.mb.sig[i].enabled;
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    if (d->o.fault_by_signal) {
        signal(SIGUSR1, on_fault_signal);
        signal(SIGUSR2, on_fault_signal);
    }
    printf("accum_devsim: %d signals on 127.0.0.1:%d, the plant on %s\n", n_on, d->sl.port,
           d->o.lockstep ? "the master's SYNC (lock-step)" : "the wall clock");
    fflush(stdout);
    return 0;
}

/* Waiting for the controller: the amplifier runs, the plant stays where it is, and the valve
 * reports it so (a p/Q master takes the loop's pressure from its TPDO1 as soon as it is
 * ACTIVE). Until it is, the tick does not count (*k goes back one). 1 if the run's time is
 * over, else 0. */
static int wait_for_valve(struct devsim *d, long *k)
{
    can_valve_dev_sense(&d->valve, &d->h.valve);
    can_valve_dev_tick(&d->valve, hal_mono_ns(), d->cfg.loop_period_s);
    if (d->valve.v.state == D408_ACTIVE) {
        d->held = false;
        hal_sim_repace(d->hs);
        printf("accum_devsim: valve ACTIVE %.2f s after start; the plant runs from now\n",
               (double)(hal_mono_ns() - d->t_open_ns) * 1e-9);
        fflush(stdout);
        return 0;
    }
    struct timespec ts = {0, (long)d->tick_ns};
    nanosleep(&ts, NULL);
    (*k)--;
    return (double)(hal_mono_ns() - d->t_open_ns) * 1e-9 > d->o.seconds;
}

/* One plant tick: under the CAN amplifier (on its SYNC with --lockstep, else on the wall
 * clock) or under the in-process loop; none while held. 1 if the run ends here, else 0. */
static int plant_tick(struct devsim *d)
{
    if (d->held) {
        /* the sensors still read, the plant's initial state */
    } else if (d->o.can_if && d->o.lockstep) {
        /* One plant tick per SYNC; between them the amplifier still answers (SDO, NMT,
         * heartbeats) on the wall clock. */
        bool synced = false, late = false;
        while (!stop) {
            if (can_valve_dev_tick_sync(&d->valve, hal_mono_ns(), 0.0)) {
                synced = true;
                break;
            }
            report_state(&d->valve, &d->last_state, d->t_open_ns);
            if ((double)(hal_mono_ns() - d->t_open_ns) * 1e-9 > d->o.seconds) {
                late = true;
                break;
            }
            struct pollfd pf = {.fd = d->valve.fd, .events = POLLIN};
            (void)poll(&pf, 1, 2);
        }
        if (!synced || late)
            return 1;
        report_state(&d->valve, &d->last_state, d->t_open_ns);
        if (step_plant(&d->h, &d->valve, d->tick_ns) != 0)
            return 1;
    } else if (d->o.can_if) {
        can_valve_dev_tick(&d->valve, hal_mono_ns(), d->cfg.loop_period_s);
        report_state(&d->valve, &d->last_state, d->t_open_ns);
        if (step_plant(&d->h, &d->valve, d->tick_ns) != 0)
            return 1;
    } else {
        runner_tick(&d->r);
    }
    return 0;
}

/* The plant's truth after tick k: the peaks, and the CSV row every 10 ms. */
static void measure(struct devsim *d, long k)
{
    const struct profile *pr = &d->pr;
    struct hal_sim_truth tr;
    hal_sim_truth(d->hs, &tr);
    /* The window of accumctl sim's peak: the carriage's motion to the scenario's end, while
     * the controller is in charge (the valve ACTIVE, with --can). */
    bool in_charge = !d->o.can_if || d->valve.v.state == D408_ACTIVE;
    if (!d->held && in_charge && tr.time_s >= pr->t_motion_s && tr.time_s <= pr->t_end_s) {
        double dv = fabs(tr.t_loadcell_n - d->cfg.ctl.t_ref_n);
        while (d->rc + 1 < pr->n_rc && tr.time_s >= pr->t_rc_start_s[d->rc + 1])
            d->rc++;
        if (pr->n_rc > 0 && dv > d->rc_peak_n[d->rc])
            d->rc_peak_n[d->rc] = dv;
        if (dv > d->dev_peak_n) {
            d->dev_peak_n = dv;
            d->dev_peak_t = tr.time_s;
        }
    }
    if (d->csv && !d->held && k % 10 == 0)
        fprintf(d->csv, "%.3f,%.2f,%.2f,%.5f,%.3f,%.3f,%d\n", tr.time_s, tr.t_loadcell_n / LBF,
                tr.p_c_pa / PSI, tr.spool, tr.x_c_m / INCH, tr.v_c_mps / INCH, tr.stuck);
}

/* The Modbus fault at simulator time t: on or off as --fault says, each change printed. */
static void modbus_fault(struct devsim *d, double t)
{
    const struct devsim_opts *o = &d->o;
    bool on = o->fault_by_signal ? fault_signalled != 0 : (t >= o->f0 && t < o->f1);
    mb_slave_fault(&d->sl, on ? o->fault : MBF_NONE, 100);
    if (on != d->fault_on) {
        printf("accum_devsim: fault %.*s %s at %.3f s\n", (int)strcspn(o->fault_kind, "@"),
               o->fault_kind, on ? "on" : "off", t);
        fflush(stdout);
        d->fault_on = on;
    }
}

/* The CAN sensors answer the SYNCs that came with what the plant's sensors read, and
 * --can-fault silences one of them at simulator time t. */
static void can_sensors(struct devsim *d, double t)
{
    const struct devsim_opts *o = &d->o;
    struct can_sensor_dev *sens = &d->sens;
    struct hal_sample x;
    if (d->k_lc >= 0) {
        d->h.load_cell.ops->read(d->h.load_cell.be, &x);
        sens->dev[d->k_lc].pv = x.value;
        sens->dev[d->k_lc].ai_status = x.status == HAL_OK ? 0 : 0x01; /* not valid */
    }
    if (d->k_pt >= 0) {
        d->h.pressure.ops->read(d->h.pressure.be, &x);
        sens->dev[d->k_pt].pv = x.value / 1e5;
        sens->dev[d->k_pt].ai_status = x.status == HAL_OK ? 0 : 0x01; /* not valid */
    }
    if (o->can_fault >= 0) {
        bool on = t >= o->cf0 && t < o->cf1;
        struct c404_device *dev = &sens->dev[o->can_fault < 2 ? d->k_lc : d->k_pt];
        if (o->can_fault % 2 == 0)
            dev->stop_heartbeat = on;
        else
            dev->stop_tpdo = on;
        if (on != d->can_fault_on) {
            printf("accum_devsim: CAN fault %s %s at %.3f s (monotonic clock %.3f s)\n",
                   can_fault_kinds[o->can_fault], on ? "on" : "off", t,
                   (double)hal_mono_ns() * 1e-9);
            fflush(stdout);
            d->can_fault_on = on;
        }
    }
    can_sensor_dev_tick(sens, hal_mono_ns());
}

/* The run: tick by tick until --seconds or a signal. */
static void run(struct devsim *d)
{
    long ticks = (long)(d->o.seconds / d->cfg.loop_period_s);
    d->tick_ns = (uint64_t)(d->cfg.loop_period_s * 1e9 + 0.5);
    d->held = d->o.can_if != NULL;
    d->t_open_ns = hal_mono_ns();
    d->last_state = -1;
    for (long k = 0; k < ticks && !stop; k++) {
        if (d->held && wait_for_valve(d, &k))
            break;
        if (plant_tick(d))
            break;
        measure(d, k);
        double t = k * d->cfg.loop_period_s;
        if (d->o.fault != MBF_NONE)
            modbus_fault(d, t);
        /* The bank every tick: the registers hold what the sensors read now (each sensor's own
         * rate and latency are its sensor.* model's). */
        sensor_bank_update(&d->bank, &d->h);
        if (d->sens.fd >= 0)
            can_sensors(d, t);
    }
}

/* What the devices did, the peaks; the devices closed. The exit status. */
static int finish(struct devsim *d)
{
    const struct profile *pr = &d->pr;
    mb_slave_stop(&d->sl);
    printf("accum_devsim: served %lu requests\n", atomic_load(&d->sl.requests));
    if (d->o.can_if) {
        const struct can_valve_dev *valve = &d->valve;
        printf("accum_devsim: valve node %d ended in %s, CAN rx %lu tx %lu (send errors %lu)\n",
               d->o.node, d408_state_name(valve->v.state), valve->rx_frames, valve->tx_frames,
               valve->tx_errors);
        if (d->o.lockstep)
            printf("accum_devsim: lock-step: %lu SYNCs stepped the plant\n", valve->syncs);
        can_valve_dev_close(&d->valve);
        if (d->sens.fd >= 0) {
            for (int k = 0; k < d->sens.n; k++)
                printf("accum_devsim: CAN sensor node %u: %lu SYNCs, %lu TPDOs\n",
                       (unsigned)d->sens.dev[k].node, d->sens.dev[k].syncs,
                       d->sens.dev[k].tpdo_sent);
            can_sensor_dev_close(&d->sens);
        }
    }
    struct hal_sim_truth end;
    hal_sim_truth(d->hs, &end);
    printf("accum_devsim: peak tension deviation %.1f lbf (%.0f N) from t=%.1f to %.1f s, at "
           "t=%.2f s; plant time %.2f s at the end\n",
           d->dev_peak_n / LBF, d->dev_peak_n, pr->t_motion_s, pr->t_end_s, d->dev_peak_t,
           end.time_s);
    if (pr->n_rc > 1) {
        double sum = 0.0;
        for (int k = 0; k < pr->n_rc; k++) {
            printf("accum_devsim: roll change %d peak %.1f lbf\n", k + 1, d->rc_peak_n[k] / LBF);
            sum += d->rc_peak_n[k] / LBF;
        }
        printf("accum_devsim: mean of the %d roll changes' peaks %.1f lbf\n", pr->n_rc,
               sum / pr->n_rc);
    }
    hal_sim_destroy(d->hs);
    if (d->csv && outfile_close(&d->csv_out, d->err, sizeof d->err) != 0) {
        fprintf(stderr, "accum_devsim: --csv %s\n", d->err);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static struct devsim d = {.o = {.port = 1502,
                                    .seconds = 3600.0,
                                    .f0 = -1,
                                    .f1 = -1,
                                    .fault = MBF_NONE,
                                    .fault_kind = "",
                                    .can_fault = -1,
                                    .can_fault_arg = ""}};
    config_defaults(&d.cfg);
    int rc = parse_args(&d, argc, argv);
    if (rc == 0)
        rc = check_args(&d);
    if (rc != 0)
        return rc;
    if (open_plant(&d) != 0 || open_outputs(&d) != 0)
        return bad(&d);
    run(&d);
    return finish(&d);
}
