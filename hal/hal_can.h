/* hal_can.h - the valve on SocketCAN: a CiA 408 amplifier driven by the master of cia408.h over
 * a raw CAN socket, and the CANopen sensors on the same bus (cia404.h, bound by hal_cansensor).
 * Bound as the HAL's valve: write() hands the set-point on and runs one tick of the master (frames
 * in, the master's step, frames out, all non-blocking); read_actual() gives the spool position the
 * valve reports, with its status (HAL_FAULT when the master has faulted: heartbeat lost, EMCY, SDO
 * abort, enable timeout, bus-off or error-passive, a full send queue). The socket passes only this
 * node's frames (CAN_RAW_FILTER) and the controller's error frames (CAN_RAW_ERR_FILTER: bus-off,
 * error-passive, restarted).
 *
 * The bus has one SYNC producer, here: the valve's SYNC (c408_master_cfg.sync, sent while the
 * valve runs) and the sensors' are the same frame, sent once a tick before the RPDO. With a
 * sensor on the bus it goes out every tick from the first, since the sensors sample on it. Its
 * time and count are what the sensors' samples are stamped with. */
#ifndef HAL_CAN_H
#define HAL_CAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cia404.h"
#include "cia408.h"
#include "hal.h"

#define HAL_CAN_MAX_SENSORS 4

struct hal_can {
    int fd;
    char ifname[32];
    struct hal_clock clock; /* the loop's, from hal_can_bind; none: the monotonic clock */
    struct c408_master m;
    unsigned long rx_frames, tx_frames, enobufs, bus_off, error_passive, restarted, rx_errors;
    bool bus_fault;
    bool can_socket;              /* fd is a CAN socket (its filters are ours to set) */
    struct co_sync_producer sync; /* the bus's one SYNC */
    bool sync_valve;              /* the valve's configuration asks for SYNC while it runs */
    bool sync_always;             /* every tick (a sensor samples on it) */
    struct c404_master *sensor[HAL_CAN_MAX_SENSORS];
    int n_sensors;
};

/* Opens and filters the socket on ifname; the master starts its bring-up on the first
 * write(). Returns 0, or -1 with a message (no CAN in this kernel, no such interface). */
int hal_can_open(struct hal_can *c, const char *ifname, const struct c408_master_cfg *cfg,
                 char *err, size_t errlen);
void hal_can_close(struct hal_can *c);

/* The same backend on a socket already open that carries struct can_frame datagrams (a test's
 * socketpair standing in for the bus, where the kernel has no CAN); the HAL owns fd then. */
void hal_can_attach(struct hal_can *c, int fd, const char *name, const struct c408_master_cfg *cfg);

/* A frame as read from the socket: an error frame is counted (bus-off and error-passive set
 * bus_fault) and gives 0; an extended or remote frame is dropped (0); a data frame is copied to
 * out with its length clamped to 8 (1). Exposed for the fuzzer. */
struct can_frame;
int hal_can_take(struct hal_can *c, const struct can_frame *f, struct co_frame *out);

/* The masters' part of a tick on frames already taken: a bus fault faults them, then the valve's
 * step, each sensor's (told the SYNC sent last), and the SYNC if one is due, first in tx.
 * Returns the number of frames to send. */
int hal_can_step(struct hal_can *c, uint64_t now_ns, double spool, const struct co_frame *rx,
                 int n_rx, struct co_frame *tx, int max_tx);

/* One tick of the master at time now_ns (the runner's clock) with set-point spool. */
int hal_can_tick(struct hal_can *c, uint64_t now_ns, double spool);

/* Binds the valve of h to this backend. The master's timers (heartbeats, bring-up steps) run on
 * h's clock, so bind the clock first: on the wall clock in a real run, on the synthetic clock in
 * a lock-step rig. Call before the first tick. */
void hal_can_bind(struct hal_can *c, struct hal *h);

/* Puts a sensor's master on this bus: its frames are drained and its step run on each tick,
 * the socket's filter passes its node's frames too, and the SYNC goes out every tick with the
 * sensor's counter overflow (every sensor on a bus shares it). 0, or -1 with err naming the
 * limit (bus full, node taken, a different SYNC counter, a socket that refuses the filter). */
int hal_can_add_sensor(struct hal_can *c, struct c404_master *m, char *err, size_t errlen);

#endif
