/* hal_can.c - see hal_can.h. */
#define _GNU_SOURCE
#include "hal_can.h"

#include "hal_clock.h"

#include <errno.h>
#include <math.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

void hal_can_attach(struct hal_can *c, int fd, const char *name, const struct c408_master_cfg *cfg)
{
    memset(c, 0, sizeof *c);
    snprintf(c->ifname, sizeof c->ifname, "%s", name);
    c->fd = fd;
    /* The bus sends the SYNC, not the valve's master, so that the sensors' samples and the
     * valve's set-points meet on the same one. */
    struct c408_master_cfg mc = *cfg;
    c->sync_valve = mc.sync;
    mc.sync = false;
    c408_master_init(&c->m, &mc, hal_mono_ns());
    char err[128];
    (void)co_sync_producer_init(&c->sync, 0, err, sizeof err);
}

/* The valve's node's frames and every sensor's: EMCY, TPDO1, SDO answers, heartbeat. */
static int apply_filters(struct hal_can *c)
{
    struct can_filter flt[4 * (1 + HAL_CAN_MAX_SENSORS)];
    int n = 0;
    for (int k = -1; k < c->n_sensors; k++) {
        uint8_t node = k < 0 ? c->m.cfg.node : c->sensor[k]->cfg.node;
        const uint32_t base[4] = {CO_EMCY, CO_TPDO1, CO_SDO_TX, CO_HB};
        for (int i = 0; i < 4; i++)
            flt[n++] = (struct can_filter){base[i] + node, CAN_SFF_MASK};
    }
    return setsockopt(c->fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, (socklen_t)(sizeof flt[0] * n));
}

int hal_can_open(struct hal_can *c, const char *ifname, const struct c408_master_cfg *cfg,
                 char *err, size_t errlen)
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    snprintf(c->ifname, sizeof c->ifname, "%s", ifname);
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        snprintf(err, errlen,
                 "can: no CAN socket (%s): this kernel has no CAN support; test it "
                 "in the qemu harness",
                 strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(err, errlen, "can: no interface %s: %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    hal_can_attach(c, fd, ifname, cfg);
    c->can_socket = true;
    can_err_mask_t em = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED | CAN_ERR_TX_TIMEOUT;
    if (apply_filters(c) < 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof em) < 0) {
        snprintf(err, errlen, "can: filters on %s: %s", ifname, strerror(errno));
        close(fd);
        c->fd = -1;
        return -1;
    }
    struct sockaddr_can addr = {.can_family = AF_CAN, .can_ifindex = ifr.ifr_ifindex};
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(err, errlen, "can: bind to %s: %s", ifname, strerror(errno));
        close(fd);
        c->fd = -1;
        return -1;
    }
    return 0;
}

void hal_can_close(struct hal_can *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
}

int hal_can_take(struct hal_can *c, const struct can_frame *f, struct co_frame *out)
{
    if (f->can_id & CAN_ERR_FLAG) {
        if (f->can_id & CAN_ERR_BUSOFF) {
            c->bus_off++;
            c->bus_fault = true;
        }
        if ((f->can_id & CAN_ERR_CRTL) &&
            (f->data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))) {
            c->error_passive++;
            c->bus_fault = true;
        }
        if (f->can_id & CAN_ERR_RESTARTED)
            c->restarted++;
        return 0;
    }
    if (f->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG))
        return 0;
    out->id = f->can_id & CAN_SFF_MASK;
    out->len = f->can_dlc > 8 ? 8 : f->can_dlc;
    memcpy(out->data, f->data, 8);
    return 1;
}

static void bus_failed(struct hal_can *c)
{
    if (c->m.phase != C408_FAULT) {
        c->m.phase = C408_FAULT;
        c->m.fault = C408_BUS;
    }
    for (int k = 0; k < c->n_sensors; k++)
        c404_master_bus_fault(c->sensor[k]);
}

int hal_can_step(struct hal_can *c, uint64_t now, double spool, const struct co_frame *rx, int n_rx,
                 struct co_frame *tx, int max_tx)
{
    c->rx_frames += (unsigned long)n_rx;
    c->m.setpoint = spool;
    if (c->bus_fault)
        bus_failed(c);
    /* tx[0] is kept for the SYNC */
    int n = max_tx > 0 ? 1 : 0;
    n += c408_master_step(&c->m, now, rx, n_rx, tx + n, max_tx - n);
    for (int k = 0; k < c->n_sensors; k++)
        n += c404_master_step(c->sensor[k], now, &c->sync.last, rx, n_rx, tx + n, max_tx - n);
    /* The SYNC goes first, as the valve's master has it: the RPDO after it takes effect at the
     * next one. */
    if (max_tx > 0 && (c->sync_always || (c->sync_valve && c->m.phase == C408_RUN))) {
        co_sync_produce(&c->sync, now, &tx[0]);
        return n;
    }
    if (n > 0)
        memmove(tx, tx + 1, sizeof tx[0] * (size_t)(n - 1));
    return n > 0 ? n - 1 : 0;
}

int hal_can_add_sensor(struct hal_can *c, struct c404_master *m, char *err, size_t errlen)
{
    if (c->n_sensors >= HAL_CAN_MAX_SENSORS) {
        snprintf(err, errlen, "can: node %u: the bus %s has its %d sensors already",
                 (unsigned)m->cfg.node, c->ifname, HAL_CAN_MAX_SENSORS);
        return -1;
    }
    if (m->cfg.node == c->m.cfg.node || m->cfg.node == c->m.cfg.own_node) {
        snprintf(err, errlen, "can: sensor node %u is the valve's node %u or ours %u",
                 (unsigned)m->cfg.node, (unsigned)c->m.cfg.node, (unsigned)c->m.cfg.own_node);
        return -1;
    }
    for (int k = 0; k < c->n_sensors; k++) {
        if (c->sensor[k]->cfg.node == m->cfg.node) {
            snprintf(err, errlen, "can: sensor node %u is on the bus twice", (unsigned)m->cfg.node);
            return -1;
        }
        if (c->sensor[k]->cfg.sync_overflow != m->cfg.sync_overflow) {
            snprintf(err, errlen,
                     "can: sensor node %u expects a SYNC counter overflow of %u, node %u one of "
                     "%u: a bus has one SYNC",
                     (unsigned)m->cfg.node, (unsigned)m->cfg.sync_overflow,
                     (unsigned)c->sensor[k]->cfg.node, (unsigned)c->sensor[k]->cfg.sync_overflow);
            return -1;
        }
    }
    if (c->n_sensors == 0 && co_sync_producer_init(&c->sync, m->cfg.sync_overflow, err, errlen))
        return -1;
    c->sensor[c->n_sensors++] = m;
    if (c->can_socket && apply_filters(c) < 0) {
        snprintf(err, errlen, "can: filters on %s for sensor node %u: %s", c->ifname,
                 (unsigned)m->cfg.node, strerror(errno));
        c->n_sensors--;
        return -1;
    }
    c->sync_always = true;
    return 0;
}

int hal_can_tick(struct hal_can *c, uint64_t now, double spool)
{
    struct co_frame rx[32], tx[32];
    int n_rx = 0;
    /* Drain what arrived, never waiting. */
    while (n_rx < 32) {
        struct can_frame f;
        ssize_t r = recv(c->fd, &f, sizeof f, MSG_DONTWAIT);
        if (r < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK)
                c->rx_errors++;
            break;
        }
        if (r != (ssize_t)sizeof f)
            continue;
        n_rx += hal_can_take(c, &f, &rx[n_rx]);
    }
    int n_tx = hal_can_step(c, now, spool, rx, n_rx, tx, 32);
    for (int i = 0; i < n_tx; i++) {
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = tx[i].id;
        f.can_dlc = tx[i].len;
        memcpy(f.data, tx[i].data, 8);
        if (send(c->fd, &f, sizeof f, MSG_DONTWAIT) < 0) {
            if (errno == ENOBUFS || errno == EAGAIN) {
                /* The queue is full (the bus is off or flooded): count it, never wait. */
                c->enobufs++;
                if (c->enobufs > 100)
                    bus_failed(c);
            }
            continue;
        }
        c->tx_frames++;
    }
    return 0;
}

static uint64_t can_now(const struct hal_can *c)
{
    return c->clock.ops ? c->clock.ops->now_ns(c->clock.be) : hal_mono_ns();
}

static int can_write(void *be, double spool)
{
    struct hal_can *c = be;
    return hal_can_tick(c, can_now(c), spool);
}

static int can_read(void *be, struct hal_sample *out)
{
    struct hal_can *c = be;
    out->value = d408_raw_to_spool(c->m.actual_raw);
    out->t_ns = c->m.actual_t_ns;
    out->status =
        c->m.phase == C408_FAULT ? HAL_FAULT : (c->m.phase == C408_RUN ? HAL_OK : HAL_NO_DATA);
    return 0;
}

/* p/Q: the pressure set-point goes with the flow limit in the next RPDO1. */
static int can_write_pq(void *be, double p_set_pa, double q_limit)
{
    struct hal_can *c = be;
    if (c->m.cfg.control_mode != D408_MODE_PQ || !isfinite(q_limit))
        return -1;
    if (!isfinite(p_set_pa)) {
        /* No set-point yet: the bring-up goes on, the spool closed. */
        return hal_can_tick(c, can_now(c), 0.0);
    }
    c->m.p_setpoint_pa = p_set_pa;
    return hal_can_tick(c, can_now(c), q_limit < 0.0 ? 0.0 : (q_limit > 1.0 ? 1.0 : q_limit));
}

static int can_read_pressure(void *be, struct hal_sample *out)
{
    struct hal_can *c = be;
    out->value = d408_raw_to_pressure(c->m.p_actual_raw, c->m.cfg.p_range_pa);
    out->t_ns = c->m.actual_t_ns;
    out->status =
        c->m.cfg.control_mode != D408_MODE_PQ
            ? HAL_ABSENT
            : (c->m.phase == C408_FAULT ? HAL_FAULT
                                        : (c->m.phase == C408_RUN ? HAL_OK : HAL_NO_DATA));
    return 0;
}

static const struct hal_valve_ops can_valve_ops = {.write = can_write,
                                                   .read_actual = can_read,
                                                   .write_pq = can_write_pq,
                                                   .read_pressure = can_read_pressure};

void hal_can_bind(struct hal_can *c, struct hal *h)
{
    h->valve = (struct hal_valve){&can_valve_ops, c};
    c->clock = h->clock;
    /* The bring-up's timers start on the clock the ticks will come from. */
    struct c408_master_cfg cfg = c->m.cfg;
    c408_master_init(&c->m, &cfg, can_now(c));
    for (int k = 0; k < c->n_sensors; k++) {
        struct c404_master_cfg sc = c->sensor[k]->cfg;
        c404_master_init(c->sensor[k], &sc, can_now(c));
    }
}
