/* can_vm_test - run inside the qemu harness: the SocketCAN valve backend against can_valvesim
 * on a vcan interface. Brings the valve up, runs ticks at 1 kHz with a moving set-point, and
 * checks the outcome it is told to expect: "run" (up, tracking, no fault), "heartbeat" (the
 * valve's heartbeat stops: a heartbeat-lost fault), "emcy" (the valve sends EMCY: an EMCY
 * fault). Exit 0 when the outcome is the expected one. Also prints what a tick of the backend
 * costs on this kernel stack (a figure, not a check). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hal_can.h"
#include "hal_clock.h"

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: can_vm_test IFNAME SECONDS run|heartbeat|emcy\n");
        return 2;
    }
    double seconds = atof(argv[2]);
    const char *expect = argv[3];
    /* Emulation runs timers late by tens of ms: the defaults are generous enough. */
    struct c408_master_cfg cfg = c408_master_defaults(5); /* accumctl run's */
    static struct hal_can c;
    char err[256];
    if (hal_can_open(&c, argv[1], &cfg, err, sizeof err) != 0) {
        printf("CANTEST %s FAIL open: %s\n", expect, err);
        return 1;
    }
    uint64_t t0 = hal_mono_ns(), next = t0;
    double t_run = -1, max_err = 0.0;
    long ticks = 0;
    uint64_t tick_sum_ns = 0, tick_max_ns = 0; /* hal_can_tick: recv drain, step, send */
    while ((double)(hal_mono_ns() - t0) * 1e-9 < seconds) {
        next += 1000000ULL;
        struct timespec ts = {(time_t)(next / 1000000000ULL), (long)(next % 1000000000ULL)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        double t = (double)(hal_mono_ns() - t0) * 1e-9;
        double sp = 0.3 * sin(2.0 * M_PI * 0.5 * t);
        uint64_t a = hal_mono_ns();
        hal_can_tick(&c, a, sp);
        uint64_t cost = hal_mono_ns() - a;
        tick_sum_ns += cost;
        if (cost > tick_max_ns)
            tick_max_ns = cost;
        ticks++;
        if (c.m.phase == C408_RUN && t_run < 0)
            t_run = t;
        if (c.m.phase == C408_RUN && t_run >= 0 && t > t_run + 0.2) {
            double e = fabs(d408_raw_to_spool(c.m.actual_raw) - sp);
            if (e > max_err)
                max_err = e;
        }
        if (c.m.phase == C408_FAULT)
            break;
    }
    printf("CANTEST %s: %ld ticks, RUN at %.0f ms, phase %d, fault '%s', emcy 0x%04X, valve %s, "
           "rx %lu tx %lu enobufs %lu, tracking error %.3f\n",
           expect, ticks, t_run * 1e3, c.m.phase, c408_fault_name(c.m.fault), c.m.emcy_code,
           d408_state_name(c.m.valve_state), c.rx_frames, c.tx_frames, c.enobufs, max_err);
    int ok;
    if (!strcmp(expect, "run"))
        ok = t_run >= 0 && c.m.phase == C408_RUN && max_err < 0.1;
    else if (!strcmp(expect, "heartbeat"))
        ok = t_run >= 0 && c.m.fault == C408_HEARTBEAT_LOST;
    else
        ok = t_run >= 0 && c.m.fault == C408_EMCY && c.m.emcy_code == 0x5000;
    printf("CANTEST %s: hal_can_tick (socket recv + master step + send) mean %.1f us, max %.1f us "
           "(emulated CPU)\n",
           expect, ticks ? (double)tick_sum_ns / (double)ticks * 1e-3 : 0.0,
           (double)tick_max_ns * 1e-3);
    printf("CANTEST %s %s\n", expect, ok ? "PASS" : "FAIL");
    hal_can_close(&c);
    return ok ? 0 : 1;
}
