/* can_sensor_dev.c - see can_sensor_dev.h. */
#define _GNU_SOURCE
#include "can_sensor_dev.h"
#include "can_dev_io.h"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

int can_sensor_dev_attach(struct can_sensor_dev *d, int fd, const uint8_t *nodes, int n, char *err,
                          size_t errlen)
{
    memset(d, 0, sizeof *d);
    d->fd = fd;
    if (n < 1 || n > CAN_SENSOR_DEV_MAX) {
        snprintf(err, errlen, "%d sensor devices: 1..%d on one socket", n, CAN_SENSOR_DEV_MAX);
        return -1;
    }
    for (int k = 0; k < n; k++) {
        if (nodes[k] < 1 || nodes[k] > 127) {
            snprintf(err, errlen, "sensor device node %u: a CANopen node id is 1..127",
                     (unsigned)nodes[k]);
            return -1;
        }
        for (int j = 0; j < k; j++)
            if (nodes[j] == nodes[k]) {
                snprintf(err, errlen, "sensor device node %u given twice", (unsigned)nodes[k]);
                return -1;
            }
        c404_device_init(&d->dev[k], nodes[k]);
    }
    d->n = n;
    return 0;
}

int can_sensor_dev_open(struct can_sensor_dev *d, const char *ifname, const uint8_t *nodes, int n,
                        char *err, size_t errlen)
{
    int fd = can_dev_socket(ifname, err, errlen);
    if (fd < 0)
        return -1;
    if (can_sensor_dev_attach(d, fd, nodes, n, err, errlen) != 0) {
        can_sensor_dev_close(d);
        return -1;
    }
    return 0;
}

void can_sensor_dev_tick(struct can_sensor_dev *d, uint64_t now_ns)
{
    struct co_frame rx[32], tx[8];
    int n = 0;
    while (n < 32) {
        int got = can_dev_recv(d->fd, &rx[n]);
        if (got < 0)
            break;
        n += got;
    }
    d->rx_frames += (unsigned long)n;
    for (int k = 0; k < d->n; k++) {
        int nt = c404_device_step(&d->dev[k], now_ns, rx, n, tx, 8);
        for (int i = 0; i < nt; i++) {
            if (can_dev_send(d->fd, &tx[i]) == 0)
                d->tx_frames++;
            else
                d->tx_errors++;
        }
    }
}

void can_sensor_dev_close(struct can_sensor_dev *d)
{
    if (d->fd >= 0)
        close(d->fd);
    d->fd = -1;
}
