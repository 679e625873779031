/* can_sensor_dev - simulated CANopen measuring devices (cia404.h: a load cell amplifier, a
 * pressure transmitter) on a raw SocketCAN socket, for the device simulators. Every device on
 * the socket sees every frame, as on a bus; each tick drains what arrived, steps each device and
 * sends their answers, never waiting. The simulator sets each device's dev[k].pv (in the
 * device's unit) and its fault injection flags. */
#ifndef CAN_SENSOR_DEV_H
#define CAN_SENSOR_DEV_H

#include <stddef.h>
#include <stdint.h>

#include "cia404.h"

#define CAN_SENSOR_DEV_MAX 4

struct can_sensor_dev {
    int fd;
    struct c404_device dev[CAN_SENSOR_DEV_MAX];
    int n;
    unsigned long rx_frames, tx_frames, tx_errors;
};

/* One device per node (n of them, distinct, 1..127). 0, or -1 with err naming the interface
 * or the node and the reason. */
int can_sensor_dev_open(struct can_sensor_dev *d, const char *ifname, const uint8_t *nodes, int n,
                        char *err, size_t errlen);
/* The same on a socket already open that carries struct can_frame datagrams (a test's
 * socketpair standing in for the bus); it owns fd then. */
int can_sensor_dev_attach(struct can_sensor_dev *d, int fd, const uint8_t *nodes, int n, char *err,
                          size_t errlen);
void can_sensor_dev_tick(struct can_sensor_dev *d, uint64_t now_ns);
void can_sensor_dev_close(struct can_sensor_dev *d);

#endif
