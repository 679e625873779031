/* can_dev_io.h - what the simulated CANopen devices (can_valve_dev, can_sensor_dev) share on a
 * SocketCAN interface: the raw socket, and frames to and from CANopen's, never waiting. */
#ifndef CAN_DEV_IO_H
#define CAN_DEV_IO_H

#include <stddef.h>

#include "cia408.h"

/* A raw CAN socket bound to IFNAME. Returns the descriptor, or -1 with ERR. */
int can_dev_socket(const char *ifname, char *err, size_t errlen);

/* The next frame waiting on FD into *OUT: 1; 0 for a frame CANopen does not use here (extended,
 * remote, error: dropped); -1 when nothing is waiting. */
int can_dev_recv(int fd, struct co_frame *out);

/* X sent on FD without waiting: 0, or -1 (not sent). */
int can_dev_send(int fd, const struct co_frame *x);

#endif
