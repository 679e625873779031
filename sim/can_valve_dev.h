/* can_valve_dev - a simulated CiA 408 valve amplifier on a raw SocketCAN socket: the device
 * side, for the device simulators (can_valvesim, accum_devsim --can). Each tick drains what
 * arrived, steps the valve's state machine and sends its answers, never waiting. */
#ifndef CAN_VALVE_DEV_H
#define CAN_VALVE_DEV_H

#include <stddef.h>
#include <stdint.h>

#include "cia408.h"
#include "hal.h"

struct can_valve_dev {
    int fd;
    struct c408_valve v; /* its state, spool (v.actual) and fault injection flags */
    unsigned long rx_frames, tx_frames, tx_errors;
    unsigned long syncs; /* SYNC frames that ended a can_valve_dev_tick_sync */
};

/* 0, or -1 with err naming the interface and the reason (no CAN in the kernel, no such
 * interface). */
int can_valve_dev_open(struct can_valve_dev *d, const char *ifname, uint8_t node, char *err,
                       size_t errlen);
/* The same device on a socket already open that carries struct can_frame datagrams (a test's
 * socketpair standing in for the bus); it owns fd then. */
void can_valve_dev_attach(struct can_valve_dev *d, int fd, uint8_t node);
void can_valve_dev_tick(struct can_valve_dev *d, uint64_t now_ns, double dt_s);
/* The same, for a lock-step rig whose plant steps once per SYNC: drains only up to the first
 * SYNC (inclusive), so a backlog of SYNCs is taken one per call, each with the set-point the
 * RPDO before it carried (a synchronous RPDO's data takes effect at the next SYNC). 1 if a SYNC
 * ended the drain, 0 if the queue emptied first. */
int can_valve_dev_tick_sync(struct can_valve_dev *d, uint64_t now_ns, double dt_s);
void can_valve_dev_close(struct can_valve_dev *d);

/* A simulated plant's valve under the amplifier: drive sends it where the amplifier sends it
 * (in spool control the spool set-point, centre out of ACTIVE; in p/Q the pressure set-point and
 * flow limit its own loop closes on); sense takes back what the next TPDO1 reports (the spool,
 * and what its transducer reads). */
void can_valve_dev_drive(const struct can_valve_dev *d, const struct hal_valve *plant);
void can_valve_dev_sense(struct can_valve_dev *d, const struct hal_valve *plant);

#endif
