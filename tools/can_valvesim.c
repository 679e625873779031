/* can_valvesim - a CiA 408 valve amplifier on a CAN interface (the device simulator's valve):
 * boot-up, NMT, SDO set-up, the control word state machine, TPDO1 with the spool position,
 * heartbeat, EMCY on its own faults. Faults on command line: --stop-heartbeat-at T,
 * --emcy-at T (code 0x5000), --fault-hold-at T.
 *
 * usage: can_valvesim IFNAME NODE SECONDS [--stop-heartbeat-at T] [--emcy-at T] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "can_valve_dev.h"
#include "hal_clock.h"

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
    struct c408_valve *v = &d.v;
    uint64_t t0 = hal_mono_ns(), next = t0;
    while ((double)(hal_mono_ns() - t0) * 1e-9 < seconds) {
        next += 1000000ULL;
        struct timespec ts = {(time_t)(next / 1000000000ULL), (long)(next % 1000000000ULL)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        double t = (double)(hal_mono_ns() - t0) * 1e-9;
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
