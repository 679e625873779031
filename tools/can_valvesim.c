/* can_valvesim - a CiA 408 valve amplifier on a CAN interface (the device simulator's valve):
 * boot-up, NMT, SDO set-up, the control word state machine, TPDO1 with the spool position,
 * heartbeat, EMCY on its own faults. Faults on command line: --stop-heartbeat-at T,
 * --emcy-at T (code 0x5000), --fault-hold-at T, each T seconds after the valve first became
 * ACTIVE (so a fault always finds the controller running, however long its bring-up took on a
 * slow machine). It prints a line once its socket is open ("ready") and one when it is first
 * ACTIVE, and runs for SECONDS (or until SIGTERM).
 *
 * usage: can_valvesim IFNAME NODE SECONDS [--stop-heartbeat-at T] [--emcy-at T]
 *                     [--fault-hold-at T] */
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "can_valve_dev.h"
#include "hal_clock.h"

static volatile sig_atomic_t stop;
static void on_term(int s)
{
    (void)s;
    stop = 1;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: can_valvesim IFNAME NODE SECONDS [--stop-heartbeat-at T] "
                        "[--emcy-at T] [--fault-hold-at T]\n");
        return 2;
    }
    const char *ifname = argv[1];
    int node = atoi(argv[2]);
    double seconds = atof(argv[3]);
    double t_hb = -1, t_emcy = -1, t_fh = -1;
    for (int i = 4; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--stop-heartbeat-at"))
            t_hb = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--emcy-at"))
            t_emcy = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--fault-hold-at"))
            t_fh = atof(argv[i + 1]);
    }
    static struct can_valve_dev d;
    char err[256];
    if (can_valve_dev_open(&d, ifname, (uint8_t)node, err, sizeof err) != 0) {
        fprintf(stderr, "can_valvesim: %s\n", err);
        return 1;
    }
    printf("can_valvesim: node %d on %s ready\n", node, ifname);
    fflush(stdout);
    signal(SIGTERM, on_term);
    struct c408_valve *v = &d.v;
    uint64_t t0 = hal_mono_ns(), next = t0, t_active = 0;
    bool active = false;
    while (!stop && (double)(hal_mono_ns() - t0) * 1e-9 < seconds) {
        next += 1000000ULL;
        struct timespec ts = {(time_t)(next / 1000000000ULL), (long)(next % 1000000000ULL)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        if (!active && v->state == D408_ACTIVE) {
            active = true;
            t_active = hal_mono_ns();
            printf("can_valvesim: node %d ACTIVE %.3f s after its start\n", node,
                   (double)(t_active - t0) * 1e-9);
            fflush(stdout);
        }
        if (!active) {
            can_valve_dev_tick(&d, hal_mono_ns(), 0.001);
            continue;
        }
        double t = (double)(hal_mono_ns() - t_active) * 1e-9;
        if (t_hb >= 0 && t >= t_hb)
            v->stop_heartbeat = true;
        if (t_emcy >= 0 && t >= t_emcy) {
            v->emcy_pending = true;
            v->emcy_code = 0x5000;
            t_emcy = -1;
        }
        if (t_fh >= 0 && t >= t_fh) {
            v->go_fault_hold = true;
            t_fh = -1;
        }
        can_valve_dev_tick(&d, hal_mono_ns(), 0.001);
    }
    printf("can_valvesim: node %d ended in %s\n", node, d408_state_name(v->state));
    can_valve_dev_close(&d);
    return 0;
}
