/* hal_modbus.c - see hal_modbus.h. */
#include "hal_modbus.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const sig_names[MBS_COUNT] = {"load_cell", "pressure", "position", "v_p",
                                                 "v_e",       "v_p_ref",  "v_e_ref"};

const char *hal_modbus_signal_name(int sig)
{
    return sig >= 0 && sig < MBS_COUNT ? sig_names[sig] : "?";
}

/* A weighing amplifier: a 32-bit weight, high word first, in kgf, with a status register. */
static void weight_map(struct hal_modbus_signal_cfg *s, int address, int status_mask)
{
    s->reg_kind = REG_HOLDING;
    s->address = address;
    s->dtype = DT_INT32;
    s->order = ORD_ABCD;
    s->scale = 1.0;
    s->offset = 0.0;
    snprintf(s->unit, sizeof s->unit, "kgf");
    s->status_address = 6;
    s->status_mask = status_mask;
    s->heartbeat_address = -1;
}

void hal_modbus_apply_device(struct hal_modbus_signal_cfg *s, int device)
{
    s->device = device;
    switch (device) {
    case MBD_KELLER_30X:
        /* Keller Series 30/X: RTU 9600 8N1; P1 as an IEEE float, high word first, at 0x0002, in
         * bar; NaN on a channel error. */
        s->bus_type = MB_RTU;
        s->baud = 9600;
        s->parity = 0;
        s->stop_bits = 1;
        s->reg_kind = REG_HOLDING;
        s->address = 0x0002;
        s->dtype = DT_FLOAT32;
        s->order = ORD_ABCD;
        s->scale = 1.0;
        s->offset = 0.0;
        snprintf(s->unit, sizeof s->unit, "bar");
        s->status_address = -1;
        s->status_mask = 0;
        s->heartbeat_address = -1;
        break;
    case MBD_LAUMAS_TLU:
        /* Laumas TLU: gross weight at 40008/9 (high, low), status at 40007. */
        weight_map(s, 7, 0x0003); /* over- and under-load */
        break;
    case MBD_FLINTEC_FT111:
        /* Flintec FT-111: weight at 40001 (a 32-bit value), status 40007, bit 2 unstable. */
        weight_map(s, 0, 0x0004);
        break;
    default:
        break;
    }
}

void hal_modbus_regmap(const struct hal_modbus_signal_cfg *s, struct regmap *m)
{
    m->kind = s->reg_kind;
    m->address = s->address;
    m->dtype = s->dtype;
    m->order = s->order;
    m->scale = s->scale;
    m->offset = s->offset;
    m->unit_si = s->unit_si;
    m->status_address = s->status_address;
    m->status_bad = (uint16_t)s->status_mask;
    m->heartbeat_address = s->heartbeat_address;
    m->range = true;
    m->min_si = s->min_si;
    m->max_si = s->max_si;
}

static void bus_cfg(const struct hal_modbus_signal_cfg *s, struct mb_bus_cfg *b)
{
    memset(b, 0, sizeof *b);
    b->type = s->bus_type;
    snprintf(b->host, sizeof b->host, "%s", s->host);
    b->port = s->port;
    snprintf(b->device, sizeof b->device, "%s", s->serial);
    b->baud = s->baud;
    b->parity = s->parity == 1 ? 'E' : (s->parity == 2 ? 'O' : 'N');
    b->data_bits = 8;
    b->stop_bits = s->stop_bits;
    b->rs485 = s->rs485;
    b->response_timeout_s = s->response_timeout_s;
    b->byte_timeout_s = s->byte_timeout_s;
    b->reconnect_s = s->reconnect_s;
}

static bool same_bus(const struct mb_bus_cfg *a, const struct mb_bus_cfg *b)
{
    if (a->type != b->type)
        return false;
    if (a->type == MB_TCP)
        return strcmp(a->host, b->host) == 0 && a->port == b->port;
    return strcmp(a->device, b->device) == 0;
}

/* The buses and their signals from the configuration (signals with the same bus share it). */
static int build(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, char *err, size_t errlen)
{
    memset(m, 0, sizeof *m);
    for (int i = 0; i < MBS_COUNT; i++) {
        const struct hal_modbus_signal_cfg *s = &cfg->sig[i];
        mb_signal_init(&m->sig[i], sig_names[i], &(struct regmap){0}, s->unit_id, s->rate_hz,
                       s->heartbeat_timeout_s);
        if (!s->enabled)
            continue;
        struct regmap map;
        hal_modbus_regmap(s, &map);
        mb_signal_init(&m->sig[i], sig_names[i], &map, s->unit_id, s->rate_hz,
                       s->heartbeat_timeout_s);
        struct mb_bus_cfg bc;
        bus_cfg(s, &bc);
        int k = 0;
        while (k < m->n_bus && !same_bus(&m->bus[k].cfg, &bc))
            k++;
        if (k == m->n_bus) {
            mb_bus_init(&m->bus[k], &bc);
            m->n_bus++;
        }
        char msg[200];
        if (mb_bus_add(&m->bus[k], &m->sig[i], msg, sizeof msg) != 0) {
            snprintf(err, errlen, "modbus.%s: %s", sig_names[i], msg);
            return -1;
        }
        m->enabled[i] = true;
    }
    return 0;
}

static int start(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, bool lockstep, char *err,
                 size_t errlen)
{
    if (build(m, cfg, err, errlen) != 0)
        return -1;
    for (int k = 0; k < m->n_bus; k++) {
        int rc = lockstep ? mb_bus_start_lockstep(&m->bus[k], err, errlen)
                          : mb_bus_start(&m->bus[k], err, errlen);
        if (rc != 0) {
            for (int j = 0; j < k; j++)
                mb_bus_stop(&m->bus[j]);
            return -1;
        }
    }
    return 0;
}

int hal_modbus_start(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, char *err,
                     size_t errlen)
{
    return start(m, cfg, false, err, errlen);
}

int hal_modbus_start_lockstep(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, char *err,
                              size_t errlen)
{
    return start(m, cfg, true, err, errlen);
}

int hal_modbus_poll(struct hal_modbus *m, uint64_t now_ns)
{
    int failed = 0;
    for (int k = 0; k < m->n_bus; k++)
        failed += mb_bus_poll_due(&m->bus[k], now_ns);
    return failed;
}

void hal_modbus_schedule_from(struct hal_modbus *m, uint64_t now_ns)
{
    for (int k = 0; k < m->n_bus; k++)
        mb_bus_schedule_from(&m->bus[k], now_ns);
}

void hal_modbus_stop(struct hal_modbus *m)
{
    for (int k = 0; k < m->n_bus; k++)
        mb_bus_stop(&m->bus[k]);
    m->n_bus = 0;
}

static void read_sig(struct hal_modbus *m, int i, struct hal_sample *out)
{
    if (!m->enabled[i]) {
        out->value = NAN;
        out->t_ns = 0;
        out->status = HAL_ABSENT;
        return;
    }
    mb_signal_read(&m->sig[i], out);
}

static int rd_load(void *be, struct hal_sample *o)
{
    read_sig(be, MBS_LOAD_CELL, o);
    return 0;
}
static int rd_pressure(void *be, struct hal_sample *o)
{
    read_sig(be, MBS_PRESSURE, o);
    return 0;
}
static int rd_position(void *be, struct hal_sample *o)
{
    read_sig(be, MBS_POSITION, o);
    return 0;
}
static int rd_speeds(void *be, struct hal_line_speeds *o)
{
    read_sig(be, MBS_VP, &o->v_p);
    read_sig(be, MBS_VE, &o->v_e);
    read_sig(be, MBS_VP_REF, &o->v_p_ref);
    read_sig(be, MBS_VE_REF, &o->v_e_ref);
    return 0;
}

static const struct hal_sensor_ops load_ops = {.read = rd_load};
static const struct hal_sensor_ops pressure_ops = {.read = rd_pressure};
static const struct hal_sensor_ops position_ops = {.read = rd_position};
static const struct hal_speeds_ops speeds_ops = {.read = rd_speeds};

void hal_modbus_bind(struct hal_modbus *m, struct hal *h)
{
    h->load_cell = (struct hal_sensor){&load_ops, m};
    h->pressure = (struct hal_sensor){&pressure_ops, m};
    h->position = (struct hal_sensor){&position_ops, m};
    h->speeds = (struct hal_speeds){&speeds_ops, m};
}
