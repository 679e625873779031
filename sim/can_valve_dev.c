#define _GNU_SOURCE
#include "can_valve_dev.h"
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

int can_valve_dev_open(struct can_valve_dev *d, const char *ifname, uint8_t node, char *err,
                       size_t errlen)
{
    memset(d, 0, sizeof *d);
    d->fd = can_dev_socket(ifname, err, errlen);
    if (d->fd < 0)
        return -1;
    can_valve_dev_attach(d, d->fd, node);
    return 0;
}

void can_valve_dev_attach(struct can_valve_dev *d, int fd, uint8_t node)
{
    memset(d, 0, sizeof *d);
    d->fd = fd;
    c408_valve_init(&d->v, node);
}

/* Drains up to 32 frames (to the first SYNC, inclusive, if at_sync) and steps the valve;
 * 1 if a SYNC ended the drain. */
static int drain_step(struct can_valve_dev *d, uint64_t now_ns, double dt_s, bool at_sync)
{
    struct co_frame rx[32], tx[16];
    int n = 0, synced = 0;
    while (n < 32 && !synced) {
        int got = can_dev_recv(d->fd, &rx[n]);
        if (got < 0)
            break;
        if (got == 0)
            continue;
        if (at_sync && rx[n].id == CO_SYNC && rx[n].len <= 1) { /* with or without its counter */
            d->syncs++;
            synced = 1;
        }
        n++;
    }
    d->rx_frames += (unsigned long)n;
    int nt = c408_valve_step(&d->v, now_ns, dt_s, rx, n, tx, 16);
    for (int i = 0; i < nt; i++) {
        if (can_dev_send(d->fd, &tx[i]) == 0)
            d->tx_frames++;
        else
            d->tx_errors++;
    }
    return synced;
}

void can_valve_dev_tick(struct can_valve_dev *d, uint64_t now_ns, double dt_s)
{
    (void)drain_step(d, now_ns, dt_s, false);
}

int can_valve_dev_tick_sync(struct can_valve_dev *d, uint64_t now_ns, double dt_s)
{
    return drain_step(d, now_ns, dt_s, true);
}

void can_valve_dev_close(struct can_valve_dev *d)
{
    if (d->fd >= 0)
        close(d->fd);
    d->fd = -1;
}

void can_valve_dev_drive(const struct can_valve_dev *d, const struct hal_valve *plant)
{
    double p_set, q;
    if (c408_valve_pq(&d->v, &p_set, &q))
        plant->ops->write_pq(plant->be, p_set, q);
    else
        plant->ops->write(plant->be, c408_valve_target(&d->v));
}

void can_valve_dev_sense(struct can_valve_dev *d, const struct hal_valve *plant)
{
    struct hal_sample x;
    plant->ops->read_actual(plant->be, &x);
    d->v.actual = x.value;
    plant->ops->read_pressure(plant->be, &x);
    d->v.p_actual_pa = x.value;
}
