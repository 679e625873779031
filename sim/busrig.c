/* busrig.c - see busrig.h. */
#define _GNU_SOURCE
#include "busrig.h"

#include <errno.h>
#include <linux/can.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

/* A poll on the rig always has its answer: the slave is in this process and only answers. The
 * timeouts are long so that a loaded machine never turns a slow answer into a lost one (which
 * would make the run differ); a slave that really stops ends the run instead. */
#define RIG_RESPONSE_TIMEOUT_S 5.0
#define RIG_BYTE_TIMEOUT_S     1.0
#define RIG_UNIT_ID            1

const char *busrig_transport_name(int transport)
{
    switch (transport) {
    case BUSRIG_TCP:
        return "tcp";
    case BUSRIG_RTU:
        return "rtu";
    default:
        return "none";
    }
}

void sensor_bank_init(struct sensor_bank *b, struct mb_slave *slave,
                      const struct hal_modbus_cfg *cfg)
{
    memset(b, 0, sizeof *b);
    b->slave = slave;
    for (int i = 0; i < MBS_COUNT; i++) {
        hal_modbus_regmap(&cfg->sig[i], &b->map[i]);
        b->on[i] = cfg->sig[i].enabled;
    }
}

void sensor_bank_update(struct sensor_bank *b, struct hal *plant)
{
    struct hal_sample s[MBS_COUNT];
    struct hal_line_speeds ls;
    plant->load_cell.ops->read(plant->load_cell.be, &s[MBS_LOAD_CELL]);
    plant->pressure.ops->read(plant->pressure.be, &s[MBS_PRESSURE]);
    plant->position.ops->read(plant->position.be, &s[MBS_POSITION]);
    plant->speeds.ops->read(plant->speeds.be, &ls);
    s[MBS_VP] = ls.v_p;
    s[MBS_VE] = ls.v_e;
    s[MBS_VP_REF] = ls.v_p_ref;
    s[MBS_VE_REF] = ls.v_e_ref;
    for (int i = 0; i < MBS_COUNT; i++) {
        if (!b->on[i])
            continue;
        const struct regmap *m = &b->map[i];
        uint16_t w[2];
        regmap_encode(m, s[i].value, w);
        mb_slave_set(b->slave, m->address, w, regmap_words(m));
        if (m->status_address >= 0) {
            uint16_t ok = 0;
            mb_slave_set(b->slave, m->status_address, &ok, 1);
        }
        if (m->heartbeat_address >= 0)
            mb_slave_set(b->slave, m->heartbeat_address, &b->heartbeat, 1);
    }
    b->heartbeat++;
}

/* --- the CANopen sensors: the rig is their bus --- */

static void frame_to_can(const struct co_frame *f, struct can_frame *out)
{
    memset(out, 0, sizeof *out);
    out->can_id = f->id;
    out->can_dlc = f->len;
    memcpy(out->data, f->data, 8);
}

static void hub_send(struct busrig *r, int fd, const struct co_frame *f)
{
    struct can_frame cf;
    frame_to_can(f, &cf);
    if (send(fd, &cf, sizeof cf, MSG_DONTWAIT) != (ssize_t)sizeof cf)
        r->hub_overflow++;
}

/* The frames waiting on fd, each to the sensors' list for this tick and to fd_out (-1: none). */
static void hub_drain(struct busrig *r, int fd, int fd_out)
{
    struct can_frame cf;
    while (recv(fd, &cf, sizeof cf, MSG_DONTWAIT) == (ssize_t)sizeof cf) {
        struct co_frame f = {.id = cf.can_id & CAN_SFF_MASK,
                             .len = cf.can_dlc > 8 ? 8 : cf.can_dlc};
        memcpy(f.data, cf.data, 8);
        if (fd_out >= 0)
            hub_send(r, fd_out, &f);
        if (r->hub_n_rx < (int)(sizeof r->hub_rx / sizeof r->hub_rx[0]))
            r->hub_rx[r->hub_n_rx++] = f;
        else
            r->hub_overflow++;
    }
}

/* What the master sent on the last tick, to the amplifier and (kept) to the sensors. */
static void rig_bus_to_devices(struct busrig *r)
{
    if (r->n_can_sensors == 0)
        return;
    r->hub_n_rx = 0;
    hub_drain(r, r->hub_bus_fd, r->hub_valve_fd[0]);
}

static bool can_fault_on(const struct busrig *r, int kind)
{
    return r->can_fault == kind && r->running && r->plant_ticks >= r->can_fault_from &&
           r->plant_ticks < r->can_fault_to;
}

/* The amplifier's answers to the master; then each sensor takes the tick's frames with what the
 * plant's sensor reads now, the SYNC's time, and its answers go to the master too. */
static void rig_bus_to_master(struct busrig *r, uint64_t now)
{
    if (r->n_can_sensors == 0)
        return;
    hub_drain(r, r->hub_valve_fd[0], r->hub_bus_fd);
    const struct hal_sensor *src[CAN_SENSOR_COUNT] = {&r->plant.load_cell, &r->plant.pressure};
    const int hb[CAN_SENSOR_COUNT] = {SIM_CAN_LOAD_CELL_HEARTBEAT, SIM_CAN_PRESSURE_HEARTBEAT};
    const int tp[CAN_SENSOR_COUNT] = {SIM_CAN_LOAD_CELL_TPDO, SIM_CAN_PRESSURE_TPDO};
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        if (!r->can_sensor_on[i])
            continue;
        struct c404_device *d = &r->can_sensor_dev[i];
        struct hal_sample x;
        src[i]->ops->read(src[i]->be, &x);
        /* the PV in the device's unit, as the master's scale turns it back into SI */
        d->pv = (x.value - r->can_sensor[i].m.cfg.offset) / r->can_sensor[i].m.cfg.scale;
        d->ai_status = x.status == HAL_OK ? 0 : 0x01;
        d->stop_heartbeat = can_fault_on(r, hb[i]);
        d->stop_tpdo = can_fault_on(r, tp[i]);
        struct co_frame tx[8];
        int n = c404_device_step(d, now, r->hub_rx, r->hub_n_rx, tx, 8);
        for (int k = 0; k < n; k++)
            hub_send(r, r->hub_bus_fd, &tx[k]);
    }
}

/* Every CAN sensor has sent its first sample (the plant waits for it, as for the valve). */
static bool rig_can_sensors_ready(const struct busrig *r)
{
    for (int i = 0; i < CAN_SENSOR_COUNT; i++)
        if (r->can_sensor_on[i] &&
            (r->can_sensor[i].m.phase != C404_RUN || !r->can_sensor[i].m.have))
            return false;
    return true;
}

/* The sensors' masters on the bus and their devices behind it. Without a CAN sensor the
 * amplifier takes the rig's end of the master's socketpair (*valve_fd), as before; with one the
 * rig keeps that end as the bus and gives the amplifier a socketpair of its own. */
static int rig_can_sensors_open(struct busrig *r, const struct accum_config *cfg, int *valve_fd,
                                char *err, size_t errlen)
{
    r->can_fault = cfg->sim.can_fault;
    double f0 = cfg->sim.fault_at_s / r->tick_s, f1 = f0 + cfg->sim.fault_for_s / r->tick_s;
    r->can_fault_from = (uint64_t)llround(f0);
    r->can_fault_to = f1 < 1e18 ? (uint64_t)llround(f1) : UINT64_MAX;
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        struct c404_master_cfg sc;
        if (!config_can_sensor(cfg, i, &sc))
            continue;
        char msg[200];
        if (hal_cansensor_open(&r->can_sensor[i], &r->can, &sc, msg, sizeof msg) != 0) {
            snprintf(err, errlen, "rig: CAN %s: %s", can_sensor_names[i], msg);
            return -1;
        }
        c404_device_init(&r->can_sensor_dev[i], sc.node);
        r->can_sensor_on[i] = true;
        r->n_can_sensors++;
    }
    if (r->n_can_sensors == 0) {
        *valve_fd = r->can_fd[1];
        r->can_fd[1] = -1;
        return 0;
    }
    if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, r->hub_valve_fd) != 0) {
        snprintf(err, errlen, "rig: no socketpair for the amplifier's frames: %s", strerror(errno));
        return -1;
    }
    r->hub_bus_fd = r->can_fd[1];
    r->can_fd[1] = -1;
    *valve_fd = r->hub_valve_fd[1];
    r->hub_valve_fd[1] = -1;
    return 0;
}

/* The HAL's load cell and pressure from the CAN sensors that are configured. */
static void rig_can_sensors_bind(struct busrig *r, struct hal *h)
{
    if (r->can_sensor_on[CAN_SENSOR_LOAD_CELL])
        hal_cansensor_bind(&r->can_sensor[CAN_SENSOR_LOAD_CELL], &h->load_cell);
    if (r->can_sensor_on[CAN_SENSOR_PRESSURE])
        hal_cansensor_bind(&r->can_sensor[CAN_SENSOR_PRESSURE], &h->pressure);
}

/* Each CAN sensor's state and counts, appended to buf. */
static void rig_can_sensors_describe(const struct busrig *r, char *buf, size_t len)
{
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        if (!r->can_sensor_on[i])
            continue;
        const struct hal_cansensor *c = &r->can_sensor[i];
        struct hal_sample x;
        char why[160];
        hal_cansensor_sample(c, &x);
        hal_cansensor_reason(c, why, sizeof why);
        size_t n = strlen(buf);
        snprintf(buf + n, len - n, "; CiA 404 %s node %u: %s, %lu TPDOs, %s", can_sensor_names[i],
                 (unsigned)c->m.cfg.node, hal_status_name(x.status), c->m.tpdo_rx, why);
    }
}

static void rig_can_sensors_close(struct busrig *r)
{
    if (r->hub_bus_fd >= 0)
        close(r->hub_bus_fd);
    for (int i = 0; i < 2; i++)
        if (r->hub_valve_fd[i] >= 0)
            close(r->hub_valve_fd[i]);
    r->hub_bus_fd = r->hub_valve_fd[0] = r->hub_valve_fd[1] = -1;
}

/* --- the rig's clock: one tick is the devices', the plant's and the polls' --- */

static uint64_t rig_now(void *be)
{
    return ((struct busrig *)be)->now_ns;
}

static int rig_tick(struct busrig *r)
{
    r->now_ns += r->tick_ns;
    uint64_t now = r->now_ns;
    /* The frames the master sent on the last tick. The amplifier's own spool model does not
     * move (dt 0): the plant's spool is the valve's. */
    rig_bus_to_devices(r);
    can_valve_dev_tick(&r->dev, now, 0.0);
    rig_bus_to_master(r, now);
    /* The plant starts once the amplifier is ACTIVE and the master knows it (it sends the
     * loop's set-point from then on, the centre before). This tick is the plant's tick 0, as
     * the first tick in process is: no step before it, the polls' grid starting on it; the
     * set-point the loop writes now drives the plant's first step. */
    if (!r->running) {
        if (r->dev.v.state == D408_ACTIVE && r->can.m.phase == C408_RUN &&
            rig_can_sensors_ready(r)) {
            r->running = true;
            r->t_run_ns = now;
            hal_modbus_schedule_from(&r->mb, now);
            hal_sim_repace(r->hs);
        }
    } else {
        struct hal *p = &r->plant;
        can_valve_dev_drive(&r->dev, &r->plant.valve);
        uint64_t t = p->clock.ops->now_ns(p->clock.be);
        if (p->clock.ops->wait_until(p->clock.be, t + r->tick_ns) != 0) {
            snprintf(r->err, sizeof r->err, "the plant's clock failed");
            return -1;
        }
        r->plant_ticks++;
    }
    /* (held in its equilibrium before it runs, the plant's spool and pressure are still what
     * the amplifier reports) */
    can_valve_dev_sense(&r->dev, &r->plant.valve);
    sensor_bank_update(&r->bank, &r->plant);
    if (!r->running)
        return 0;
    int failed = hal_modbus_poll(&r->mb, now);
    if (failed) {
        r->poll_failures += (unsigned long)failed;
        const struct mb_bus *b = &r->mb.bus[0];
        int e = atomic_load(&b->st.last_errno);
        snprintf(r->err, sizeof r->err,
                 "a Modbus request over %s failed at %.3f s (%s): the lock-step run would "
                 "differ from run to run, so it stops",
                 busrig_transport_name(r->transport), (double)now * 1e-9, strerror(e));
        return -1;
    }
    return 0;
}

static int rig_wait_until(void *be, uint64_t deadline_ns)
{
    struct busrig *r = be;
    while (r->now_ns + r->tick_ns <= deadline_ns)
        if (rig_tick(r) != 0)
            return -1;
    return 0;
}

static const struct hal_clock_ops rig_clock_ops = {.now_ns = rig_now, .wait_until = rig_wait_until};

/* A pseudo-terminal for RTU: the slave serves its master side; the client opens its slave side
 * by name. The rig holds the slave side open too, raw, so the line never hangs up between the
 * client's open and close. */
static int open_pty(struct busrig *r, char *err, size_t errlen)
{
    r->pty_master = posix_openpt(O_RDWR | O_NOCTTY);
    if (r->pty_master < 0 || grantpt(r->pty_master) != 0 || unlockpt(r->pty_master) != 0 ||
        ptsname_r(r->pty_master, r->pty_name, sizeof r->pty_name) != 0) {
        snprintf(err, errlen, "rig: no pseudo-terminal for RTU: %s", strerror(errno));
        return -1;
    }
    r->pty_slave = open(r->pty_name, O_RDWR | O_NOCTTY);
    struct termios t;
    if (r->pty_slave < 0 || tcgetattr(r->pty_slave, &t) != 0) {
        snprintf(err, errlen, "rig: cannot open %s: %s", r->pty_name, strerror(errno));
        return -1;
    }
    cfmakeraw(&t);
    tcsetattr(r->pty_slave, TCSANOW, &t);
    return 0;
}

int busrig_open(struct busrig *r, const struct accum_config *cfg, int transport, struct hal_sim *hs,
                char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    r->pty_master = r->pty_slave = -1;
    r->can_fd[0] = r->can_fd[1] = -1;
    r->can.fd = r->dev.fd = -1;
    r->hub_bus_fd = r->hub_valve_fd[0] = r->hub_valve_fd[1] = -1;
    if (transport != BUSRIG_TCP && transport != BUSRIG_RTU) {
        snprintf(err, errlen, "rig: transport %d unknown (tcp or rtu)", transport);
        return -1;
    }
    r->transport = transport;
    r->hs = hs;
    r->tick_s = cfg->loop_period_s;
    r->tick_ns = (uint64_t)llround(cfg->loop_period_s * 1e9);
    hal_sim_bind(hs, &r->plant);
    r->mbcfg = cfg->mb;
    int n_on = 0;
    for (int i = 0; i < MBS_COUNT; i++)
        n_on += r->mbcfg.sig[i].enabled;

    /* The device side: one slave for every signal, as one multi-channel device would be. */
    r->slave.tcp = transport == BUSRIG_TCP;
    r->slave.unit_id = RIG_UNIT_ID;
    if (transport == BUSRIG_TCP) {
        snprintf(r->slave.host, sizeof r->slave.host, "127.0.0.1");
        r->slave.port = 0; /* a free port: runs side by side do not collide */
    } else {
        if (open_pty(r, err, errlen) != 0) {
            busrig_close(r);
            return -1;
        }
        r->slave.on_fd = true;
        r->slave.fd = r->pty_master;
    }
    char msg[256];
    if (n_on > 0 && mb_slave_start(&r->slave, msg, sizeof msg) != 0) {
        snprintf(err, errlen, "rig: %s", msg);
        busrig_close(r);
        return -1;
    }
    sensor_bank_init(&r->bank, &r->slave, &r->mbcfg);
    sensor_bank_update(&r->bank, &r->plant);

    /* The client side: each signal's map and rate as configured, its bus the rig's. */
    for (int i = 0; i < MBS_COUNT; i++) {
        struct hal_modbus_signal_cfg *s = &r->mbcfg.sig[i];
        if (!s->enabled)
            continue;
        s->bus_type = transport == BUSRIG_TCP ? MB_TCP : MB_RTU;
        snprintf(s->host, sizeof s->host, "127.0.0.1");
        s->port = r->slave.port;
        snprintf(s->serial, sizeof s->serial, "%s", r->pty_name);
        s->rs485 = false;
        s->unit_id = RIG_UNIT_ID;
        s->response_timeout_s = RIG_RESPONSE_TIMEOUT_S;
        s->byte_timeout_s = RIG_BYTE_TIMEOUT_S;
    }
    if (hal_modbus_start_lockstep(&r->mb, &r->mbcfg, msg, sizeof msg) != 0) {
        snprintf(err, errlen, "rig: %s", msg);
        busrig_close(r);
        return -1;
    }

    /* The valve: the master and the amplifier on the two ends of a socketpair. */
    if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, r->can_fd) != 0) {
        snprintf(err, errlen, "rig: no socketpair for the CAN frames: %s", strerror(errno));
        busrig_close(r);
        return -1;
    }
    struct c408_master_cfg cc = config_can_master(cfg);
    hal_can_attach(&r->can, r->can_fd[0], "socketpair", &cc);
    r->can_fd[0] = -1; /* the master's now */
    int valve_fd = -1;
    if (rig_can_sensors_open(r, cfg, &valve_fd, err, errlen) != 0) {
        busrig_close(r);
        return -1;
    }
    can_valve_dev_attach(&r->dev, valve_fd, cc.node); /* the amplifier's now */
    r->dev.v.p_range_pa = cfg->hal.pq.range_pa;       /* the simulated valve's transducer */
    can_valve_dev_sense(&r->dev, &r->plant.valve);
    return 0;
}

void busrig_bind(struct busrig *r, struct hal *h)
{
    h->clock = (struct hal_clock){&rig_clock_ops, r};
    hal_can_bind(&r->can, h); /* after the clock: the master's timers run on it */
    /* The sensors as accumctl run binds them (a line speed not on Modbus is absent), but a
     * device with no signal on Modbus reads the plant directly. */
    hal_modbus_bind(&r->mb, h);
    const bool *on = r->mb.enabled;
    if (!on[MBS_LOAD_CELL])
        h->load_cell = r->plant.load_cell;
    if (!on[MBS_PRESSURE])
        h->pressure = r->plant.pressure;
    if (!on[MBS_POSITION])
        h->position = r->plant.position;
    if (!on[MBS_VP] && !on[MBS_VE] && !on[MBS_VP_REF] && !on[MBS_VE_REF])
        h->speeds = r->plant.speeds;
    rig_can_sensors_bind(r, h);
}

void busrig_describe(const struct busrig *r, char *buf, size_t len)
{
    unsigned long reads = 0, ok = 0;
    int n_on = 0;
    for (int k = 0; k < r->mb.n_bus; k++) {
        reads += atomic_load(&r->mb.bus[k].st.reads);
        ok += atomic_load(&r->mb.bus[k].st.ok);
    }
    for (int i = 0; i < MBS_COUNT; i++)
        n_on += r->mbcfg.sig[i].enabled;
    char where[160];
    if (r->transport == BUSRIG_TCP)
        snprintf(where, sizeof where, "Modbus TCP 127.0.0.1:%d", r->slave.port);
    else
        snprintf(where, sizeof where, "Modbus RTU on %s", r->pty_name);
    snprintf(buf, len,
             "%s, %d signals, %lu polls (%lu ok); CiA 408 over a socketpair: valve %s, master "
             "rx %lu tx %lu frames; the plant ran from %.3f s of loop time",
             where, n_on, reads, ok, d408_state_name(r->dev.v.state), r->can.rx_frames,
             r->can.tx_frames, (double)r->t_run_ns * 1e-9);
    rig_can_sensors_describe(r, buf, len);
}

void busrig_close(struct busrig *r)
{
    mb_slave_stop(&r->slave);
    hal_modbus_stop(&r->mb);
    hal_can_close(&r->can);
    can_valve_dev_close(&r->dev);
    rig_can_sensors_close(r);
    for (int i = 0; i < 2; i++)
        if (r->can_fd[i] >= 0)
            close(r->can_fd[i]);
    if (r->pty_slave >= 0)
        close(r->pty_slave);
    if (r->pty_master >= 0)
        close(r->pty_master);
    r->pty_master = r->pty_slave = -1;
    r->can_fd[0] = r->can_fd[1] = -1;
}
