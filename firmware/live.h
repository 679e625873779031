/* live.h - the controller on real devices: the Modbus backend's sensors, the valve on SocketCAN
 * (CiA 408) and the wall clock, for a given time, with a summary at the end: `accumctl run`,
 * with the supervisor, its event log (log.events), the command socket (sock.path), the HMI tags
 * (hmi.*) and the real-time set-up (rt.*). */
#ifndef LIVE_H
#define LIVE_H

#include <stdbool.h>
#include <stddef.h>

#include "params.h"

/* The valve's CAN interface and node come from the configuration (can.interface,
 * can.valve.node), which --can and --node set. */
struct live_opts {
    double seconds;
    const char *csv; /* a log of the run, every log.decimation-th tick, or NULL */
    bool forever;    /* until SIGTERM (the daemon), not for seconds */
    int (*reload)(struct accum_config *out); /* SIGHUP: the configuration again */
};

/* SIGTERM and SIGINT ramp to the safe pressure and stop, SIGHUP reloads: see
 * ctlsock_catch_signals. The program calls it first thing; live_run calls it too. */
void live_catch_signals(void);

/* Runs and prints the summary. 0, or 1 with err naming what failed (the interface, the bus). */
int live_run(const struct accum_config *cfg, const struct live_opts *o, char *err, size_t errlen);

/* accumctl run --check-rt: the real-time set-up, then the bare loop (no devices) for seconds
 * after 1 s of warm-up; prints its timing (latency, period, execution: min, mean, p99, max, the
 * latency histogram) and its page faults. */
int live_check_rt(const struct accum_config *cfg, double seconds, char *err, size_t errlen);

#endif
