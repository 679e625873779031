/* can_vm_test - run inside the qemu harness: the SocketCAN valve backend against can_valvesim
 * on a vcan interface. Brings the valve up, runs ticks at 1 kHz with a moving set-point, and
 * checks the outcome it is told to expect: "run" (up, tracking, no fault), "heartbeat" (the
 * valve's heartbeat stops: a heartbeat-lost fault), "emcy" (the valve sends EMCY: an EMCY
 * fault), "busoff" (0.3 s after RUN another socket on the interface sends a bus-off error
 * frame, as a controller's driver would: the kernel delivers it through the backend's error
 * filter and the master faults, C408_BUS). It ends at the fault or after SECONDS. Exit 0 when
 * the outcome is the expected one. Also prints what a tick of the backend costs on this kernel
 * stack (a figure, not a check). */
#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <math.h>
#include <net/if.h>
#include <stdio.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "hal_can.h"
#include "hal_clock.h"

/* A bus-off error frame on ifname from a socket of its own; 0, or -1 with errno. */
static int send_bus_off(const char *ifname)
{
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0)
        return -1;
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    struct sockaddr_can addr = {.can_family = AF_CAN};
    int rc = -1;
    if (ioctl(fd, SIOCGIFINDEX, &ifr) == 0) {
        addr.can_ifindex = ifr.ifr_ifindex;
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
        f.can_dlc = CAN_ERR_DLC;
        if (bind(fd, (struct sockaddr *)&addr, sizeof addr) == 0 &&
            write(fd, &f, sizeof f) == (ssize_t)sizeof f)
            rc = 0;
    }
    int e = errno;
    close(fd);
    errno = e;
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: can_vm_test IFNAME SECONDS run|heartbeat|emcy|busoff "
                        "[CONSUMER_MS VALVE_TIMEOUT_MS]\n");
        return 2;
    }
    double seconds = atof(argv[2]);
    const char *expect = argv[3];
    /* accumctl run's settings; on an emulated CPU under load the heartbeat timeouts can be
     * raised (the valve's consumer timeout, ours for the valve's heartbeat), since a stall of
     * the emulator longer than a timeout is a heartbeat loss to the protocol. */
    struct c408_master_cfg cfg = c408_master_defaults(5);
    if (argc >= 6) {
        cfg.consumer_hb_ms = (uint16_t)atoi(argv[4]);
        cfg.valve_hb_timeout_ms = (uint16_t)atoi(argv[5]);
    }
    static struct hal_can c;
    char err[256];
    if (hal_can_open(&c, argv[1], &cfg, err, sizeof err) != 0) {
        printf("CANTEST %s FAIL open: %s\n", expect, err);
        return 1;
    }
    uint64_t t0 = hal_mono_ns(), next = t0;
    double t_run = -1, max_err = 0.0;
    enum { HIST = 1024 };
    static double hist_sp[HIST], hist_t[HIST];
    long ticks = 0;
    bool busoff = !strcmp(expect, "busoff"), sent = false;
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
        /* Tracking: the spool the valve reports lies within the set-points sent over the last
         * 250 ms (its own lag is a few ms; a stall of the emulator delays the report, not
         * where it lands). */
        hist_sp[ticks % HIST] = sp;
        hist_t[ticks % HIST] = t;
        if (c.m.phase == C408_RUN && t_run >= 0 && t > t_run + 0.2) {
            double lo = sp, hi = sp;
            for (long i = 1; i < HIST && i <= ticks; i++) {
                long j = (ticks - i) % HIST;
                if (t - hist_t[j] > 0.25)
                    break;
                lo = fmin(lo, hist_sp[j]);
                hi = fmax(hi, hist_sp[j]);
            }
            double act = d408_raw_to_spool(c.m.actual_raw);
            double e = act < lo ? lo - act : (act > hi ? act - hi : 0.0);
            if (e > max_err)
                max_err = e;
        }
        if (busoff && !sent && t_run >= 0 && t > t_run + 0.3) {
            sent = true;
            if (send_bus_off(argv[1]) != 0) {
                printf("CANTEST busoff FAIL: the kernel refused the error frame: %s\n",
                       strerror(errno));
                break;
            }
        }
        if (c.m.phase == C408_FAULT)
            break;
    }
    printf("CANTEST %s: %ld ticks, RUN at %.0f ms, phase %d, fault '%s', emcy 0x%04X, valve %s, "
           "rx %lu tx %lu enobufs %lu, bus-off frames %lu, tracking error %.3f\n",
           expect, ticks, t_run * 1e3, c.m.phase, c408_fault_name(c.m.fault), c.m.emcy_code,
           d408_state_name(c.m.valve_state), c.rx_frames, c.tx_frames, c.enobufs, c.bus_off,
           max_err);
    int ok;
    if (!strcmp(expect, "run"))
        ok = t_run >= 0 && c.m.phase == C408_RUN && max_err < 0.02;
    else if (!strcmp(expect, "heartbeat"))
        ok = t_run >= 0 && c.m.fault == C408_HEARTBEAT_LOST;
    else if (busoff)
        ok = t_run >= 0 && sent && c.m.fault == C408_BUS && c.bus_off == 1;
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
