/* can_valvesim - a CiA 408 valve amplifier on a CAN interface (the device simulator's valve):
 * boot-up, NMT, SDO set-up, the control word state machine, TPDO1 with the spool position,
 * heartbeat, EMCY on its own faults. Faults on command line: --stop-heartbeat-at T,
 * --emcy-at T (code 0x5000), --fault-hold-at T.
 *
 * usage: can_valvesim IFNAME NODE SECONDS [--stop-heartbeat-at T] [--emcy-at T] */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "cia408.h"

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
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
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        fprintf(stderr, "can_valvesim: no CAN socket: %s\n", strerror(errno));
        return 1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "can_valvesim: no interface %s: %s\n", ifname, strerror(errno));
        return 1;
    }
    struct sockaddr_can addr = {.can_family = AF_CAN, .can_ifindex = ifr.ifr_ifindex};
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "can_valvesim: bind: %s\n", strerror(errno));
        return 1;
    }
    struct c408_valve v;
    c408_valve_init(&v, (uint8_t)node);
    uint64_t t0 = mono_ns(), next = t0;
    while ((double)(mono_ns() - t0) * 1e-9 < seconds) {
        next += 1000000ULL;
        struct timespec ts = {(time_t)(next / 1000000000ULL), (long)(next % 1000000000ULL)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        double t = (double)(mono_ns() - t0) * 1e-9;
        if (t_hb >= 0 && t >= t_hb)
            v.stop_heartbeat = true;
        if (t_emcy >= 0 && t >= t_emcy) {
            v.emcy_pending = true;
            v.emcy_code = 0x5000;
            t_emcy = -1;
        }
        if (t_fh >= 0 && t >= t_fh) {
            v.go_fault_hold = true;
            t_fh = -1;
        }
        struct co_frame rx[32], tx[16];
        int n = 0;
        while (n < 32) {
            struct can_frame f;
            if (recv(fd, &f, sizeof f, MSG_DONTWAIT) != (ssize_t)sizeof f)
                break;
            rx[n].id = f.can_id & CAN_SFF_MASK;
            rx[n].len = f.can_dlc;
            memcpy(rx[n].data, f.data, 8);
            n++;
        }
        int nt = c408_valve_step(&v, mono_ns(), 0.001, rx, n, tx, 16);
        for (int i = 0; i < nt; i++) {
            struct can_frame f;
            memset(&f, 0, sizeof f);
            f.can_id = tx[i].id;
            f.can_dlc = tx[i].len;
            memcpy(f.data, tx[i].data, 8);
            send(fd, &f, sizeof f, MSG_DONTWAIT);
        }
    }
    printf("can_valvesim: node %d ended in %s\n", node, d408_state_name(v.state));
    close(fd);
    return 0;
}
