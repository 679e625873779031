/* The supervisor on the sim backends, with faults injected between the plant's sensors (or
 * valve) and the loop: each fault is detected within its budget, leads to its reaction, and is
 * in the event log; a latched fault clears only on an acknowledgement once its cause is gone. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>

#include "check.h"
#include "hal_sim.h"
#include "can_valve_dev.h"
#include "hal_can.h"
#include "hal_clock.h"
#include "inject.h"
#include "params.h"
#include "runner.h"
#include "sim_fixture.h"
#include "supervisor.h"
#include "units.h"

/* One run's trace, per tick. */
#define MAX_T 80000
static struct trace {
    int state[MAX_T];
    int mode[MAX_T];
    double spool_cmd[MAX_T];
    double p_true_pa[MAX_T];
    double p_ref_pa[MAX_T];
    double t_true_n[MAX_T];
} tr;
static char events[64][128];
static int n_events;
static struct hal_sim *hs;

static void hook(void *user, const struct runner_record *rec)
{
    struct supervisor *s = user;
    uint64_t k = rec->tick;
    if (k < MAX_T) {
        tr.state[k] = rec->sup_state;
        tr.mode[k] = rec->out.mode;
        tr.spool_cmd[k] = rec->out.spool_cmd;
        tr.p_ref_pa[k] = rec->out.p_ref_pa;
        struct hal_sim_truth t;
        hal_sim_truth(hs, &t);
        tr.p_true_pa[k] = t.p_c_pa;
        tr.t_true_n[k] = t.t_loadcell_n;
    }
    struct sup_event e;
    while (sup_next_event(s, &e))
        if (n_events < 64)
            sup_event_format(&e, events[n_events++], sizeof events[0]);
}

static struct accum_config cfg;
static struct supervisor sup;
static int shutdown_tick = -1, safe_tick = -1;
static double hold_trim_hz = -1; /* >= 0: sup.hold_trim_hz for the next run */

/* The sim HAL on cfg's roll change, in balance at its start, bound to h. */
static struct hal_sim *sim_at_roll_change(struct hal *h)
{
    struct profile pr;
    fx_roll_change(&cfg, &pr);
    return fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n), h);
}

/* Runs `ticks` of the roll change (A at 2 s) with the injection `kind` (inject.h), calling ack at
 * ack_tick (or never: -1) and raising the overrun fault at overrun_tick (or never). */
static void run(int kind, double from_s, double to_s, int ticks, int ack_tick, int overrun_tick)
{
    fx_defaults(&cfg, NULL);
    if (hold_trim_hz >= 0)
        cfg.sup.hold_trim_hz = hold_trim_hz;
    fx_finalize(&cfg);
    static struct hal h;
    hs = sim_at_roll_change(&h);
    static struct inj j;
    inj_bind(&j, &h, kind, from_s, to_s);
    sup_init(&sup, &cfg.sup, &cfg.ctl.model);
    struct runner r;
    struct runner_limits lim = fx_limits(&cfg);
    n_events = 0;
    runner_init(&r, &h, &cfg.ctl, &lim, hook, &sup);
    runner_set_supervisor(&r, &sup);
    for (int k = 0; k < ticks; k++) {
        if (k == ack_tick)
            sup_ack(&sup);
        if (k == overrun_tick)
            r.timing.fault = true; /* as runner_tick latches it (test_runner shows when) */
        if (k == shutdown_tick)
            sup_shutdown(&sup);
        assert_int_equal(runner_tick(&r), 0);
        if (safe_tick < 0 && sup_safe_reached(&sup))
            safe_tick = k;
    }
    hal_sim_destroy(hs);
}

static bool logged(const char *what)
{
    for (int i = 0; i < n_events; i++)
        if (strstr(events[i], what))
            return true;
    return false;
}

/* The first tick at or after `from` in state st, or -1. */
static int first_state(int st, int from, int to)
{
    for (int k = from; k < to; k++)
        if (tr.state[k] == st)
            return k;
    return -1;
}

static void test_clean_run(void **st)
{
    (void)st;
    run(INJ_NONE, 0, 0, 12000, -1, -1);
    assert_int_equal(tr.state[0], SUP_RUN); /* the sim's inputs are there from tick 0 */
    assert_int_equal(first_state(SUP_FAULT, 0, 12000), -1);
    assert_true(logged("STATE RUN"));
    assert_false(logged("FAULT"));
}

/* A load-cell fault of each kind: detected within its budget; the loop goes on pressure-only
 * (still RUN, the compensation on), with the event in the log. */
static void load_cell_case(int kind, const char *event, int budget_ticks)
{
    int t0 = 5000; /* 5 s: the carriage is moving (A at 2 s) */
    run(kind, t0 * 1e-3, 30.0, 12000, -1, -1);
    int k = -1;
    for (int i = t0; i < 12000; i++)
        if (tr.mode[i] == CTL_MODE_PRESSURE_ONLY) {
            k = i;
            break;
        }
    print_message("%s: pressure-only %d ticks after the injection\n", event, k - t0);
    assert_true(k >= t0 && k - t0 <= budget_ticks);
    assert_int_equal(first_state(SUP_FAULT, 0, 12000), -1); /* degraded, not stopped */
    assert_int_equal(tr.state[11999], SUP_RUN);
    assert_int_equal(tr.mode[11999], CTL_MODE_PRESSURE_ONLY);
    assert_true(logged(event));
    for (int i = 0; i < t0; i++)
        assert_int_equal(tr.mode[i], CTL_MODE_CASCADE);
}

static void test_load_cell_stale(void **st)
{
    (void)st;
    load_cell_case(INJ_LOAD_CELL_STALE, "FAULT load_cell.stale", 101); /* max_age 0.1 s + 1 tick */
}

static void test_load_cell_nan(void **st)
{
    (void)st;
    load_cell_case(INJ_LOAD_CELL_NAN, "FAULT load_cell.nan", 1);
}

static void test_load_cell_range(void **st)
{
    (void)st;
    load_cell_case(INJ_LOAD_CELL_RANGE, "FAULT load_cell.range", 1);
}

static void test_load_cell_frozen(void **st)
{
    (void)st;
    load_cell_case(INJ_LOAD_CELL_FROZEN, "FAULT load_cell.frozen",
                   500 + 200); /* frozen_time + 0.2 s */
}

/* The pressure transmitter stale, the carriage at rest (before A): FAULT within max_age + 1
 * tick; the safe state holds the last good pressure open loop (the spool that feeds the
 * leakage there), and the true pressure stays within 20 psi of it for 0.5 s. */
static void test_pressure_stale(void **st)
{
    (void)st;
    int t0 = 1000;
    run(INJ_PRESSURE_STALE, t0 * 1e-3, 30.0, 2000, -1, -1);
    int k = first_state(SUP_FAULT, 0, 2000);
    print_message("pressure stale: FAULT %d ticks after the injection\n", k - t0);
    int limit = (int)lround(cfg.max_age_pressure_s / cfg.hal.tick_s) + 1; /* max_age + 1 tick */
    assert_true(k >= t0 && k - t0 <= limit);
    assert_true(logged("FAULT pressure.stale"));
    assert_true(logged("STATE FAULT"));
    double p_last = tr.p_true_pa[t0];
    for (int i = k + 1; i < 1500; i++) {
        assert_near_lt(tr.spool_cmd[i], tr.spool_cmd[k + 1], 1e-12); /* open loop, held */
        assert_near_lt(tr.p_true_pa[i], p_last, 20 * PSI);
    }
    assert_int_equal(tr.state[1999], SUP_FAULT); /* latched */
}

/* The default configuration and its roll change (for the breakpoints' times). */
static void default_roll_change(struct accum_config *c, struct profile *pr)
{
    fx_config(c, NULL);
    fx_roll_change(c, pr);
}

/* The pressure transmitter lost while the carriage moves: the hold feeds the motion's flow as well
 * as the leakage, so the strip neither goes slack (rising, BC) nor is pulled toward the supply
 * pressure (descending, EF). Before, with the leakage alone, the rising carriage stopped and the
 * tension fell to 0 lbf, and the descending one drove it to about 9,800 lbf (found by the soak).
 * Over 3 s of hold from the middle of each stretch: the tension within 250 lbf of the set-point,
 * the pressure within 80 psi of where it was. */
static void hold_while_moving(const char *what, double at_s)
{
    int t0 = (int)(at_s * 1e3);
    run(INJ_PRESSURE_STALE, at_s, 60.0, t0 + 3000, -1, -1);
    int k = first_state(SUP_FAULT, t0, t0 + 100);
    assert_true(k >= t0);
    double t_min = INFINITY, t_max = -INFINITY, dp_max = 0.0;
    for (int i = k; i < t0 + 3000; i++) {
        t_min = fmin(t_min, tr.t_true_n[i]);
        t_max = fmax(t_max, tr.t_true_n[i]);
        dp_max = fmax(dp_max, fabs(tr.p_true_pa[i] - tr.p_true_pa[t0]));
        assert_int_equal(tr.state[i], SUP_FAULT);
    }
    print_message("pressure stale %s at %.1f s: tension %.1f .. %.1f lbf over 3 s of hold, "
                  "pressure within %.1f psi\n",
                  what, at_s, t_min / LBF, t_max / LBF, dp_max / PSI);
    assert_above(t_min, cfg.ctl.t_ref_n - 250 * LBF);
    assert_below(t_max, cfg.ctl.t_ref_n + 250 * LBF);
    assert_below(dp_max, 80 * PSI);
}

static void test_pressure_stale_moving(void **st)
{
    (void)st;
    struct accum_config c;
    struct profile pr;
    default_roll_change(&c, &pr);
    /* breakpoints: A (1), B (2), C (3), D (4), E (5), F (6) */
    double b = pr.t_s[2], cc = pr.t_s[3], e = pr.t_s[5], f = pr.t_s[6];
    print_message("B %.1f s, C %.1f s, E %.1f s, F %.1f s\n", b, cc, e, f);
    double at_ef = fmin(e + 10.0, 0.5 * (e + f));
    assert_below(at_ef + 3.5, MAX_T * 1e-3);
    assert_below(at_ef + 3.0, f);
    hold_while_moving("rising (BC)", 0.5 * (b + cc));
    hold_while_moving("descending (EF)", at_ef);
}

/* The largest |tension - set-point| over ticks [a, b), lbf. */
static double dev_max_lbf(int a, int b)
{
    double d = 0.0;
    for (int i = a; i < b; i++)
        d = fmax(d, fabs(tr.t_true_n[i] - cfg.ctl.t_ref_n));
    return d / LBF;
}

/* A long hold across the reversal: the pressure transmitter lost 0.85 s after C (the carriage
 * slowing to its top) and not back for the rest of the run. The hold feeds the rate of the
 * reference's smooth part, which follows the motion (the friction flips from up to down at D),
 * and closes a tension loop of its own on the spool (sup.hold_trim_hz). Without that loop
 * (0 Hz) the hold's flow error drives the tension 300 lbf up within 20 s of descent; with it,
 * the reversal's peak stays under 120 lbf and the descent within 15 lbf once settled. */
static void test_pressure_stale_reversal(void **st)
{
    (void)st;
    struct accum_config c;
    struct profile pr;
    default_roll_change(&c, &pr);
    double t0 = pr.t_s[3] + 0.85, te = pr.t_s[5]; /* C + 0.85 s, E */
    int k0 = (int)(t0 * 1e3), ke = (int)((te + 2.0) * 1e3), k1 = (int)((te + 20.0) * 1e3);
    assert_true(k1 <= MAX_T);
    assert_below(te + 20.0, pr.t_s[6]);
    double peak[2], settled[2];
    const double hz[2] = {0.0, c.sup.hold_trim_hz};
    for (int i = 0; i < 2; i++) {
        hold_trim_hz = hz[i];
        run(INJ_PRESSURE_STALE, t0, 1e6, k1, -1, -1);
        assert_int_equal(tr.state[k1 - 1], SUP_FAULT);
        peak[i] = dev_max_lbf(k0, k1);
        settled[i] = dev_max_lbf(ke, k1);
    }
    hold_trim_hz = -1;
    print_message("pressure stale from C + 0.85 s to E + 20 s: peak %.1f lbf, from E + 2 s "
                  "%.1f lbf (without the hold's tension loop: %.1f, %.1f)\n",
                  peak[1], settled[1], peak[0], settled[0]);
    assert_below(peak[1], 120.0);
    assert_below(settled[1], 15.0);
    assert_above(settled[0], 250.0);
}

/* Back to RUN in the middle of the motion: a 0.45 s dropout of the pressure transmitter while
 * the carriage descends, acknowledged 6 s later. The loops take over from the hold without a
 * bump: the motion estimate ran on while they were off (ctl_in.motion_ok), so the compensation
 * and the trim's tracking already followed the motion. Before, the estimate stepped from 0 to
 * the motion on the enable, and every such return kicked the tension 80 lbf within 20 ms (the
 * soak's disturbed roll changes). */
static void test_back_to_run_in_motion(void **st)
{
    (void)st;
    struct accum_config c;
    struct profile pr;
    default_roll_change(&c, &pr);
    double t0 = pr.t_s[5] + 5.0; /* E + 5 s: descending steadily */
    int k0 = (int)(t0 * 1e3), ka = k0 + 6000, k1 = ka + 3000;
    assert_true(k1 <= MAX_T);
    assert_below((k1 + 1000) * 1e-3, pr.t_s[6]);
    run(INJ_PRESSURE_STALE, t0, t0 + 0.45, k1, ka, -1);
    int kr = first_state(SUP_RUN, ka, k1);
    assert_true(kr >= ka && kr <= ka + 1);
    double before = dev_max_lbf(ka - 1000, ka), after = dev_max_lbf(kr, k1);
    print_message("back to RUN at %.2f s, descending: tension within %.1f lbf the second before, "
                  "%.1f lbf the 3 s after\n",
                  kr * 1e-3, before, after);
    assert_below(after, 15.0);
}

/* The valve's HAL reports a fault (the CAN HAL does on a lost heartbeat, an EMCY or bus-off):
 * FAULT on the next tick, the valve commanded to its fail-safe spool. */
static void test_valve_fault(void **st)
{
    (void)st;
    int t0 = 5000;
    run(INJ_VALVE_FAULT, t0 * 1e-3, 30.0, 6000, -1, -1);
    int k = first_state(SUP_FAULT, 0, 6000);
    assert_true(k >= t0 && k - t0 <= 1);
    assert_true(logged("FAULT valve"));
    for (int i = k; i < 6000; i++) {
        assert_true(tr.spool_cmd[i] == cfg.sup.failsafe_spool);
        assert_int_equal(tr.mode[i], CTL_MODE_OFF);
    }
}

/* An overrun fault: FAULT at once; the safe state ramps the pressure to sup.safe_pressure at
 * sup.ramp_rate, closed loop. */
static void test_overrun_ramps(void **st)
{
    (void)st;
    int t0 = 1000; /* at rest */
    run(INJ_NONE, 0, 0, 5000, -1, t0);
    int k = first_state(SUP_FAULT, 0, 5000);
    assert_int_equal(k, t0);
    assert_true(logged("FAULT overrun"));
    double p_safe = cfg.sup.safe_pressure_pa, rate = cfg.sup.ramp_rate_pas;
    /* The reference moves at the ramp's rate... */
    double dref = (tr.p_ref_pa[t0 + 500] - tr.p_ref_pa[t0 + 100]) / 0.4;
    assert_near_lt(dref, -rate, 0.02 * rate);
    /* ... and the pressure arrives at the safe pressure: about 180 psi at 100 psi/s. */
    assert_near_lt(tr.p_true_pa[4999], p_safe, 10 * PSI);
    assert_int_equal(tr.state[4999], SUP_FAULT);
}

/* A fault whose cause is gone stays latched until acknowledged; the ack clears it, back to RUN.
 * An ack while the cause stands clears nothing. */
static void test_latched_until_ack(void **st)
{
    (void)st;
    /* The valve fault from 1 s to 1.5 s; an ack at 1.2 s (cause standing) and at 2 s. */
    run(INJ_VALVE_FAULT, 1.0, 1.5, 2000, 1200, -1);
    assert_int_equal(tr.state[1600], SUP_FAULT);
    assert_int_equal(tr.state[1999], SUP_FAULT); /* the ack at 1.2 s came too early */
    assert_false(logged("CLEAR valve"));
    run(INJ_VALVE_FAULT, 1.0, 1.5, 3000, 2000, -1);
    assert_int_equal(tr.state[1999], SUP_FAULT);
    assert_int_equal(tr.state[2001], SUP_RUN);
    assert_true(logged("ACK"));
    assert_true(logged("CLEAR valve"));
}

/* SIGTERM's path: the shutdown ramps to the safe pressure; it is reached after the ramp's
 * time, and the event says why. */
static void test_shutdown_ramps_to_safe(void **st)
{
    (void)st;
    shutdown_tick = 1000;
    safe_tick = -1;
    run(INJ_NONE, 0, 0, 5000, -1, -1);
    shutdown_tick = -1;
    assert_true(logged("FAULT shutdown"));
    double ramp_s = (tr.p_ref_pa[999] - cfg.sup.safe_pressure_pa) / cfg.sup.ramp_rate_pas;
    print_message("shutdown: safe after %d ticks (ramp %.2f s)\n", safe_tick - 1000, ramp_s);
    assert_true(safe_tick > 1000);
    assert_at_least((safe_tick - 1000) * 1e-3, ramp_s - 0.01);
    assert_at_most((safe_tick - 1000) * 1e-3, ramp_s + 1.0);
}

/* CAN bus-off through the CAN valve HAL itself: its socket is one end of a socketpair (this
 * kernel has no CAN; qemu_can runs the same HAL on vcan), the sensors are the sim's. An error
 * frame with CAN_ERR_BUSOFF arrives: the HAL's master faults (C408_BUS), read_actual() says
 * HAL_FAULT, and the supervisor enters FAULT on that tick with the valve disabled (its
 * fail-safe spool) and the event in the log. */
static void test_can_bus_off(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    static struct hal h;
    hs = sim_at_roll_change(&h);
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
    static struct hal_can can;
    struct c408_master_cfg cc = c408_master_defaults(5); /* as accumctl run's */
    hal_can_attach(&can, sv[0], "socketpair", &cc);
    hal_can_bind(&can, &h);
    sup_init(&sup, &cfg.sup, &cfg.ctl.model);
    struct runner r;
    struct runner_limits lim = fx_limits(&cfg);
    n_events = 0;
    runner_init(&r, &h, &cfg.ctl, &lim, hook, &sup);
    runner_set_supervisor(&r, &sup);
    for (int k = 0; k < 100; k++)
        assert_int_equal(runner_tick(&r), 0);
    assert_int_equal(tr.state[99], SUP_INIT); /* the valve not brought up: nobody answers */
    assert_int_equal(first_state(SUP_FAULT, 0, 100), -1);
    struct can_frame ef;
    memset(&ef, 0, sizeof ef);
    ef.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
    ef.can_dlc = CAN_ERR_DLC;
    assert_int_equal(write(sv[1], &ef, sizeof ef), (ssize_t)sizeof ef);
    for (int k = 100; k < 200; k++)
        assert_int_equal(runner_tick(&r), 0);
    /* The frame is read in tick 100's valve write; read_actual() says so at tick 101. */
    int k = first_state(SUP_FAULT, 100, 200);
    print_message("bus-off: FAULT at tick %d (the frame arrived before tick 100)\n", k);
    assert_true(k >= 100 && k <= 101);
    assert_int_equal(can.bus_off, 1);
    assert_int_equal(can.m.fault, C408_BUS);
    assert_true(logged("FAULT valve"));
    for (int i = k; i < 200; i++)
        assert_true(tr.spool_cmd[i] == cfg.sup.failsafe_spool);
    hal_can_close(&can);
    close(sv[1]);
    hal_sim_destroy(hs);
}

/* The valve's heartbeat lost, through the CAN valve HAL itself: the master and the simulated
 * amplifier on the two ends of a socketpair bring the valve up (the supervisor reaches RUN), then
 * the amplifier stops (its heartbeat with it). Within the master's heartbeat timeout (400 ms)
 * and a tick, the HAL reports the fault and the supervisor is in FAULT with the fail-safe
 * spool, the event in the log. The master's timers run on the loop's clock, the sim's synthetic
 * one, and the amplifier is ticked on the same clock: the tick of the fault is the same on every
 * run, whatever the machine's load. */
static void test_can_heartbeat_lost(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    static struct hal h;
    hs = sim_at_roll_change(&h);
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
    static struct hal_can can;
    static struct can_valve_dev dev;
    struct c408_master_cfg cc = c408_master_defaults(5); /* as accumctl run's */
    hal_can_attach(&can, sv[0], "socketpair", &cc);
    hal_can_bind(&can, &h);
    can_valve_dev_attach(&dev, sv[1], 5);
    sup_init(&sup, &cfg.sup, &cfg.ctl.model);
    struct runner r;
    struct runner_limits lim = {.max_age_load_cell_s = 100,
                                .max_age_pressure_s = 100,
                                .max_age_speed_s = 100}; /* the sim's sensors: no staleness here */
    n_events = 0;
    runner_init(&r, &h, &cfg.ctl, &lim, hook, &sup);
    runner_set_supervisor(&r, &sup);
    int k = 0, k_run = -1, k_stop = -1, k_fault = -1;
    for (; k < MAX_T && k_fault < 0; k++) {
        if (k_stop < 0) {
            can_valve_dev_tick(&dev, h.clock.ops->now_ns(h.clock.be), 0.001);
        } else {
            /* The bus goes on taking the master's frames; nobody answers. */
            struct can_frame f;
            while (recv(sv[1], &f, sizeof f, MSG_DONTWAIT) > 0) {
            }
        }
        assert_int_equal(runner_tick(&r), 0);
        if (k_run < 0 && tr.state[k] == SUP_RUN)
            k_run = k;
        if (k_run >= 0 && k_stop < 0 && k >= k_run + 200)
            k_stop = k; /* the amplifier stops: no more heartbeat */
        if (k_stop >= 0 && tr.state[k] == SUP_FAULT)
            k_fault = k;
    }
    print_message("CAN heartbeat: RUN at tick %d, amplifier stopped at %d, FAULT at %d (%d ms "
                  "after), master fault '%s'\n",
                  k_run, k_stop, k_fault, k_fault - k_stop, c408_fault_name(can.m.fault));
    assert_true(k_run >= 0);
    assert_true(k_fault > k_stop);
    assert_int_equal(can.m.fault, C408_HEARTBEAT_LOST);
    /* The last heartbeat came up to one period (50 ms) before the stop; the master faults once
     * 400 ms have passed without one, and the supervisor sees it on the next tick. */
    assert_true(k_fault - k_stop >= 400 - 50 && k_fault - k_stop <= 400 + 2);
    assert_true(logged("FAULT valve"));
    assert_true(tr.spool_cmd[k_fault] == cfg.sup.failsafe_spool);
    hal_can_close(&can);
    close(sv[1]);
    hal_sim_destroy(hs);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_clean_run),
        cmocka_unit_test(test_load_cell_stale),
        cmocka_unit_test(test_load_cell_nan),
        cmocka_unit_test(test_load_cell_range),
        cmocka_unit_test(test_load_cell_frozen),
        cmocka_unit_test(test_pressure_stale),
        cmocka_unit_test(test_pressure_stale_moving),
        cmocka_unit_test(test_pressure_stale_reversal),
        cmocka_unit_test(test_back_to_run_in_motion),
        cmocka_unit_test(test_valve_fault),
        cmocka_unit_test(test_overrun_ramps),
        cmocka_unit_test(test_latched_until_ack),
        cmocka_unit_test(test_shutdown_ramps_to_safe),
        cmocka_unit_test(test_can_bus_off),
        cmocka_unit_test(test_can_heartbeat_lost),
    };
    return accum_run_tests(tests, NULL, NULL);
}
