#define _GNU_SOURCE
#include "can_valve_dev.h"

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
    d->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (d->fd < 0) {
        snprintf(err, errlen, "no CAN socket (does the kernel have CAN?): %s", strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    struct sockaddr_can addr = {.can_family = AF_CAN};
    if (ioctl(d->fd, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(err, errlen, "no CAN interface '%s': %s", ifname, strerror(errno));
        goto fail;
    }
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(d->fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(err, errlen, "bind to '%s': %s", ifname, strerror(errno));
        goto fail;
    }
    can_valve_dev_attach(d, d->fd, node);
    return 0;
fail:
    close(d->fd);
    d->fd = -1;
    return -1;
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
        struct can_frame f;
        if (recv(d->fd, &f, sizeof f, MSG_DONTWAIT) != (ssize_t)sizeof f)
            break;
        if (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))
            continue;
        rx[n].id = f.can_id & CAN_SFF_MASK;
        rx[n].len = f.can_dlc > 8 ? 8 : f.can_dlc;
        memcpy(rx[n].data, f.data, 8);
        if (at_sync && rx[n].id == CO_SYNC && rx[n].len <= 1) { /* with or without its counter */
            d->syncs++;
            synced = 1;
        }
        n++;
    }
    d->rx_frames += (unsigned long)n;
    int nt = c408_valve_step(&d->v, now_ns, dt_s, rx, n, tx, 16);
    for (int i = 0; i < nt; i++) {
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = tx[i].id;
        f.can_dlc = tx[i].len;
        memcpy(f.data, tx[i].data, 8);
        if (send(d->fd, &f, sizeof f, MSG_DONTWAIT) == (ssize_t)sizeof f)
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
