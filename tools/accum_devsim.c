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
 * time: a late controller tick no longer lets the plant run on under an old command, and a late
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

int main(int argc, char **argv)
{
    static struct accum_config cfg;
    char err[512];
    config_defaults(&cfg);
    int port = 1502;
    double seconds = 3600.0, f0 = -1, f1 = -1;
    int fault = MBF_NONE;
    bool fault_by_signal = false;
    const char *fault_kind = "";
    const char *can_if = NULL, *csv_path = NULL;
    int node = 0, lc_node = 0, pt_node = 0; /* --node, else can.valve.node */
    bool lockstep = false;
    int can_fault = -1; /* an index into can_fault_kinds */
    double cf0 = 0.0, cf1 = 0.0;
    const char *can_fault_arg = "";
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--lockstep")) {
            lockstep = true;
            continue;
        }
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "accum_devsim: %s needs a value\n", a);
            return 2;
        }
        i++;
        if (!strcmp(a, "--config")) {
            if (config_load_ini(&cfg, v, err, sizeof err) != 0)
                goto bad;
        } else if (!strcmp(a, "--set")) {
            if (param_set_assignment(&cfg, v, err, sizeof err) != 0)
                goto bad;
        } else if (!strcmp(a, "--port")) {
            port = atoi(v);
        } else if (!strcmp(a, "--can")) {
            can_if = v;
        } else if (!strcmp(a, "--node")) {
            node = atoi(v);
            if (node < 1 || node > 127) {
                fprintf(stderr, "accum_devsim: --node %s: a CANopen node id is 1..127\n", v);
                return 2;
            }
        } else if (!strcmp(a, "--can-load-cell") || !strcmp(a, "--can-pressure")) {
            int n = atoi(v);
            if (n < 1 || n > 127) {
                fprintf(stderr, "accum_devsim: %s %s: a CANopen node id is 1..127\n", a, v);
                return 2;
            }
            *(!strcmp(a, "--can-load-cell") ? &lc_node : &pt_node) = n;
        } else if (!strcmp(a, "--can-fault")) {
            if (parse_can_fault(v, &can_fault, &cf0, &cf1, err, sizeof err) != 0)
                goto bad;
            can_fault_arg = v;
        } else if (!strcmp(a, "--csv")) {
            csv_path = v;
        } else if (!strcmp(a, "--seconds")) {
            seconds = atof(v);
        } else if (!strcmp(a, "--fault")) {
            char kind[32], tail[2];
            if (sscanf(v, "%31[a-z]@signal%1s", kind, tail) == 1 &&
                !strcmp(v + strlen(kind), "@signal")) {
                fault_by_signal = true;
            } else if (sscanf(v, "%31[a-z]@%lf-%lf%1s", kind, &f0, &f1, tail) != 3) {
                fprintf(stderr, "accum_devsim: --fault %s: expected KIND@T0-T1 or KIND@signal\n",
                        v);
                return 2;
            }
            fault = !strcmp(kind, "silent")      ? MBF_SILENT
                    : !strcmp(kind, "late")      ? MBF_LATE
                    : !strcmp(kind, "exception") ? MBF_EXCEPTION
                    : !strcmp(kind, "drop")      ? MBF_DROP
                                                 : -1;
            if (fault < 0) {
                fprintf(stderr, "accum_devsim: --fault %s: unknown kind\n", kind);
                return 2;
            }
            fault_kind = v;
        } else {
            fprintf(stderr, "accum_devsim: unknown option %s\n", a);
            return 2;
        }
    }
    if (lockstep && !can_if) {
        fprintf(stderr, "accum_devsim: --lockstep needs --can (the plant steps on the master's "
                        "SYNC)\n");
        return 2;
    }
    if ((lc_node || pt_node) && !can_if) {
        fprintf(stderr, "accum_devsim: --can-load-cell and --can-pressure need --can (the "
                        "sensors are on the valve's CAN interface)\n");
        return 2;
    }
    if (can_fault >= 0 && !(can_fault < 2 ? lc_node : pt_node)) {
        fprintf(stderr, "accum_devsim: --can-fault %s: the %s is not on CAN (no %s)\n",
                can_fault_arg, can_fault < 2 ? "load cell" : "pressure transmitter",
                can_fault < 2 ? "--can-load-cell" : "--can-pressure");
        return 2;
    }
    cfg.hal.realtime = !lockstep;
    if (config_finalize(&cfg, err, sizeof err) != 0)
        goto bad;
    if (!node)
        node = cfg.can.valve_node;
    if ((lc_node && (lc_node == node || lc_node == pt_node)) || (pt_node && pt_node == node)) {
        fprintf(stderr,
                "accum_devsim: CAN nodes valve %d, load cell %d, pressure %d: each its own\n", node,
                lc_node, pt_node);
        return 2;
    }
    if (lockstep && cfg.can.sync_period_s > 0.0) {
        fprintf(stderr,
                "accum_devsim: --lockstep steps the plant one tick per SYNC: it needs "
                "can.sync_period 0 (a SYNC every tick), not %g ms\n",
                cfg.can.sync_period_s * 1e3);
        return 2;
    }
    /* The closed loop: a hold (line running, carriage still) unless a scenario is set. */
    struct profile pr;
    if (cfg.sim.scenario == SCN_ROLL_CHANGE) {
        if (profile_roll_change(&cfg.rc, cfg.plant.n_spans, &pr, err, sizeof err) != 0)
            goto bad;
    } else {
        profile_hold(cfg.rc.v_process_mps, seconds, &pr);
    }
    double p0 = (cfg.plant.m_c_kg * cfg.plant.g_mps2 + cfg.plant.n_spans * cfg.ctl.t_ref_n) /
                cfg.plant.a_cyl_m2;
    struct hal_sim *hs =
        hal_sim_create(&cfg.plant, &pr, &cfg.hal, cfg.sim.x_start_m, p0, err, sizeof err);
    if (!hs)
        goto bad;
    struct hal h;
    hal_sim_bind(hs, &h);
    struct runner r;
    struct runner_limits lim = {.max_age_load_cell_s = cfg.max_age_load_cell_s,
                                .max_age_pressure_s = cfg.max_age_pressure_s,
                                .max_age_speed_s = cfg.max_age_speed_s};
    runner_init(&r, &h, &cfg.ctl, &lim, NULL, NULL);
    static struct can_valve_dev valve;
    if (can_if && can_valve_dev_open(&valve, can_if, (uint8_t)node, err, sizeof err) != 0)
        goto bad;
    valve.v.p_range_pa = cfg.hal.pq.range_pa; /* its transducer, for a p/Q master */
    static struct can_sensor_dev sens;
    sens.fd = -1;
    int k_lc = -1, k_pt = -1;
    if (lc_node || pt_node) {
        uint8_t nodes[2];
        int n_s = 0;
        if (lc_node)
            nodes[k_lc = n_s++] = (uint8_t)lc_node;
        if (pt_node)
            nodes[k_pt = n_s++] = (uint8_t)pt_node;
        if (can_sensor_dev_open(&sens, can_if, nodes, n_s, err, sizeof err) != 0)
            goto bad;
    }
    FILE *csv = NULL;
    static struct outfile csv_out;
    if (csv_path) {
        csv = outfile_open(&csv_out, csv_path, OUT_STREAM, err, sizeof err);
        if (!csv) {
            snprintf(err, sizeof err, "--csv %.400s: %s", csv_path, strerror(errno));
            goto bad;
        }
        /* A buffer large enough that the run writes to the file at the end, not in the loop. */
        static char csv_buf[1 << 22];
        setvbuf(csv, csv_buf, _IOFBF, sizeof csv_buf);
        fprintf(csv, "t_s,tension_lbf,p_cyl_psi,spool,x_c_in,v_c_in_s,stuck\n");
    }
    static struct mb_slave sl;
    memset(&sl, 0, sizeof sl);
    sl.tcp = 1;
    snprintf(sl.host, sizeof sl.host, "127.0.0.1");
    sl.port = port;
    /* The fault's signals go to this thread, not to the slave's (which they would interrupt):
     * the slave's thread starts with them blocked. */
    sigset_t usr, old_mask;
    sigemptyset(&usr);
    sigaddset(&usr, SIGUSR1);
    sigaddset(&usr, SIGUSR2);
    pthread_sigmask(SIG_BLOCK, &usr, &old_mask);
    int started = mb_slave_start(&sl, err, sizeof err);
    pthread_sigmask(SIG_SETMASK, &old_mask, NULL);
    if (started != 0)
        goto bad;
    static struct sensor_bank bank;
    sensor_bank_init(&bank, &sl, &cfg.mb);
    int n_on = 0;
    for (int i = 0; i < MBS_COUNT; i++)
        n_on += cfg.mb.sig[i].enabled;
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    if (fault_by_signal) {
        signal(SIGUSR1, on_fault_signal);
        signal(SIGUSR2, on_fault_signal);
    }
    printf("accum_devsim: %d signals on 127.0.0.1:%d, the plant on %s\n", n_on, sl.port,
           lockstep ? "the master's SYNC (lock-step)" : "the wall clock");
    fflush(stdout);
    bool fault_on = false, can_fault_on = false;
    long ticks = (long)(seconds / cfg.hal.tick_s);
    uint64_t tick_ns = (uint64_t)(cfg.hal.tick_s * 1e9 + 0.5);
    double dev_peak_n = 0.0, dev_peak_t = 0.0;
    double rc_peak_n[PROFILE_MAX_ROLL_CHANGES] = {0};
    int rc = 0; /* the roll change under way: from its A to the next one's, as accumctl sim's */
    bool held = can_if != NULL;
    uint64_t t_open_ns = hal_mono_ns();
    int last_state = -1;
    for (long k = 0; k < ticks && !stop; k++) {
        if (held) {
            /* Waiting for the controller: the amplifier runs, the plant stays where it is, and
             * the valve reports it so (a p/Q master takes the loop's pressure from its TPDO1 as
             * soon as it is ACTIVE). */
            can_valve_dev_sense(&valve, &h.valve);
            can_valve_dev_tick(&valve, hal_mono_ns(), cfg.hal.tick_s);
            if (valve.v.state == D408_ACTIVE) {
                held = false;
                hal_sim_repace(hs);
                printf("accum_devsim: valve ACTIVE %.2f s after start; the plant runs from now\n",
                       (double)(hal_mono_ns() - t_open_ns) * 1e-9);
                fflush(stdout);
            } else {
                struct timespec ts = {0, (long)tick_ns};
                nanosleep(&ts, NULL);
                k--;
                if ((double)(hal_mono_ns() - t_open_ns) * 1e-9 > seconds)
                    break;
            }
        }
        if (held) {
            /* the sensors still read, the plant's initial state */
        } else if (can_if && lockstep) {
            /* One plant tick per SYNC; between them the amplifier still answers (SDO, NMT,
             * heartbeats) on the wall clock. */
            bool synced = false, late = false;
            while (!stop) {
                if (can_valve_dev_tick_sync(&valve, hal_mono_ns(), 0.0)) {
                    synced = true;
                    break;
                }
                report_state(&valve, &last_state, t_open_ns);
                if ((double)(hal_mono_ns() - t_open_ns) * 1e-9 > seconds) {
                    late = true;
                    break;
                }
                struct pollfd pf = {.fd = valve.fd, .events = POLLIN};
                (void)poll(&pf, 1, 2);
            }
            if (!synced || late)
                break;
            report_state(&valve, &last_state, t_open_ns);
            if (step_plant(&h, &valve, tick_ns) != 0)
                break;
        } else if (can_if) {
            can_valve_dev_tick(&valve, hal_mono_ns(), cfg.hal.tick_s);
            report_state(&valve, &last_state, t_open_ns);
            if (step_plant(&h, &valve, tick_ns) != 0)
                break;
        } else {
            runner_tick(&r);
        }
        struct hal_sim_truth tr;
        hal_sim_truth(hs, &tr);
        /* The window of accumctl sim's peak: the carriage's motion to the scenario's end, while
         * the controller is in charge (the valve ACTIVE, with --can). */
        bool in_charge = !can_if || valve.v.state == D408_ACTIVE;
        if (!held && in_charge && tr.time_s >= pr.t_motion_s && tr.time_s <= pr.t_end_s) {
            double d = fabs(tr.t_loadcell_n - cfg.ctl.t_ref_n);
            while (rc + 1 < pr.n_rc && tr.time_s >= pr.t_rc_start_s[rc + 1])
                rc++;
            if (pr.n_rc > 0 && d > rc_peak_n[rc])
                rc_peak_n[rc] = d;
            if (d > dev_peak_n) {
                dev_peak_n = d;
                dev_peak_t = tr.time_s;
            }
        }
        if (csv && !held && k % 10 == 0)
            fprintf(csv, "%.3f,%.2f,%.2f,%.5f,%.3f,%.3f,%d\n", tr.time_s, tr.t_loadcell_n / LBF,
                    tr.p_c_pa / PSI, tr.spool, tr.x_c_m / INCH, tr.v_c_mps / INCH, tr.stuck);
        double t = k * cfg.hal.tick_s;
        if (fault != MBF_NONE) {
            bool on = fault_by_signal ? fault_signalled != 0 : (t >= f0 && t < f1);
            mb_slave_fault(&sl, on ? fault : MBF_NONE, 100);
            if (on != fault_on) {
                printf("accum_devsim: fault %.*s %s at %.3f s\n", (int)strcspn(fault_kind, "@"),
                       fault_kind, on ? "on" : "off", t);
                fflush(stdout);
                fault_on = on;
            }
        }
        /* The bank every tick: the registers hold what the sensors read now (each sensor's own
         * rate and latency are its sensor.* model's). */
        sensor_bank_update(&bank, &h);
        if (sens.fd >= 0) {
            /* The CAN sensors answer the SYNCs that came with what the plant's sensors read. */
            struct hal_sample x;
            if (k_lc >= 0) {
                h.load_cell.ops->read(h.load_cell.be, &x);
                sens.dev[k_lc].pv = x.value;
                sens.dev[k_lc].ai_status = x.status == HAL_OK ? 0 : 0x01; /* not valid */
            }
            if (k_pt >= 0) {
                h.pressure.ops->read(h.pressure.be, &x);
                sens.dev[k_pt].pv = x.value / 1e5;
                sens.dev[k_pt].ai_status = x.status == HAL_OK ? 0 : 0x01; /* not valid */
            }
            if (can_fault >= 0) {
                bool on = t >= cf0 && t < cf1;
                struct c404_device *d = &sens.dev[can_fault < 2 ? k_lc : k_pt];
                if (can_fault % 2 == 0)
                    d->stop_heartbeat = on;
                else
                    d->stop_tpdo = on;
                if (on != can_fault_on) {
                    printf("accum_devsim: CAN fault %s %s at %.3f s (monotonic clock %.3f s)\n",
                           can_fault_kinds[can_fault], on ? "on" : "off", t,
                           (double)hal_mono_ns() * 1e-9);
                    fflush(stdout);
                    can_fault_on = on;
                }
            }
            can_sensor_dev_tick(&sens, hal_mono_ns());
        }
    }
    mb_slave_stop(&sl);
    printf("accum_devsim: served %lu requests\n", atomic_load(&sl.requests));
    if (can_if) {
        printf("accum_devsim: valve node %d ended in %s, CAN rx %lu tx %lu (send errors %lu)\n",
               node, d408_state_name(valve.v.state), valve.rx_frames, valve.tx_frames,
               valve.tx_errors);
        if (lockstep)
            printf("accum_devsim: lock-step: %lu SYNCs stepped the plant\n", valve.syncs);
        can_valve_dev_close(&valve);
        if (sens.fd >= 0) {
            for (int k = 0; k < sens.n; k++)
                printf("accum_devsim: CAN sensor node %u: %lu SYNCs, %lu TPDOs\n",
                       (unsigned)sens.dev[k].node, sens.dev[k].syncs, sens.dev[k].tpdo_sent);
            can_sensor_dev_close(&sens);
        }
    }
    struct hal_sim_truth end;
    hal_sim_truth(hs, &end);
    printf("accum_devsim: peak tension deviation %.1f lbf (%.0f N) from t=%.1f to %.1f s, at "
           "t=%.2f s; plant time %.2f s at the end\n",
           dev_peak_n / LBF, dev_peak_n, pr.t_motion_s, pr.t_end_s, dev_peak_t, end.time_s);
    if (pr.n_rc > 1) {
        double sum = 0.0;
        for (int k = 0; k < pr.n_rc; k++) {
            printf("accum_devsim: roll change %d peak %.1f lbf\n", k + 1, rc_peak_n[k] / LBF);
            sum += rc_peak_n[k] / LBF;
        }
        printf("accum_devsim: mean of the %d roll changes' peaks %.1f lbf\n", pr.n_rc,
               sum / pr.n_rc);
    }
    hal_sim_destroy(hs);
    if (csv && outfile_close(&csv_out, err, sizeof err) != 0) {
        fprintf(stderr, "accum_devsim: --csv %s\n", err);
        return 1;
    }
    return 0;
bad:
    fprintf(stderr, "accum_devsim: %s\n", err);
    return 2;
}
