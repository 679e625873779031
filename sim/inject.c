/* inject.c - see inject.h. */
#include "inject.h"

#include <math.h>
#include <string.h>

static bool inj_on(struct inj *j)
{
    uint64_t now = j->clock->clock.ops->now_ns(j->clock->clock.be);
    return j->kind != INJ_NONE && now >= j->from_ns && now < j->to_ns;
}

static int inj_read(void *be, struct hal_sample *out)
{
    struct inj *j = be;
    j->inner_sensor.ops->read(j->inner_sensor.be, out);
    if (!inj_on(j)) {
        j->have_held = false;
        return 0;
    }
    if (!j->have_held) {
        j->held = *out;
        j->have_held = true;
    }
    switch (j->kind) {
    case INJ_LOAD_CELL_STALE:
    case INJ_PRESSURE_STALE:
        *out = j->held; /* no new reading: its time stands still */
        break;
    case INJ_LOAD_CELL_NAN:
    case INJ_PRESSURE_NAN:
        out->value = NAN;
        break;
    case INJ_LOAD_CELL_RANGE:
        out->value = 1e5; /* N: over 20,000 lbf */
        break;
    case INJ_PRESSURE_RANGE:
        out->value = 1e8; /* Pa: over 14,000 psi */
        break;
    case INJ_LOAD_CELL_FROZEN:
    case INJ_PRESSURE_FROZEN:
        out->value = j->held.value; /* fresh time stamps, the value stuck */
        break;
    }
    return 0;
}

static int inj_valve_write(void *be, double cmd)
{
    struct inj *j = be;
    return j->inner_valve.ops->write(j->inner_valve.be, cmd);
}

static int inj_valve_read(void *be, struct hal_sample *out)
{
    struct inj *j = be;
    j->inner_valve.ops->read_actual(j->inner_valve.be, out);
    if (inj_on(j))
        out->status = HAL_FAULT;
    return 0;
}

static int inj_valve_write_pq(void *be, double p_set_pa, double q_limit)
{
    struct inj *j = be;
    if (!j->inner_valve.ops->write_pq)
        return -1;
    return j->inner_valve.ops->write_pq(j->inner_valve.be, p_set_pa, q_limit);
}

static int inj_valve_read_pressure(void *be, struct hal_sample *out)
{
    struct inj *j = be;
    if (!j->inner_valve.ops->read_pressure) {
        *out = (struct hal_sample){.value = 0.0, .t_ns = 0, .status = HAL_ABSENT};
        return 0;
    }
    j->inner_valve.ops->read_pressure(j->inner_valve.be, out);
    if (inj_on(j))
        out->status = HAL_FAULT;
    return 0;
}

static const struct hal_sensor_ops inj_sensor_ops = {.read = inj_read};
static const struct hal_valve_ops inj_valve_ops = {.write = inj_valve_write,
                                                   .read_actual = inj_valve_read,
                                                   .write_pq = inj_valve_write_pq,
                                                   .read_pressure = inj_valve_read_pressure};

void inj_bind(struct inj *j, struct hal *h, int kind, double from_s, double to_s)
{
    memset(j, 0, sizeof *j);
    j->clock = h;
    j->kind = kind;
    j->from_ns = from_s > 0.0 ? (uint64_t)(from_s * 1e9) : 0;
    j->to_ns = to_s > 0.0 ? (uint64_t)(to_s * 1e9) : 0;
    if (kind >= INJ_LOAD_CELL_STALE && kind <= INJ_LOAD_CELL_FROZEN) {
        j->inner_sensor = h->load_cell;
        h->load_cell = (struct hal_sensor){&inj_sensor_ops, j};
    } else if (kind >= INJ_PRESSURE_STALE && kind <= INJ_PRESSURE_FROZEN) {
        j->inner_sensor = h->pressure;
        h->pressure = (struct hal_sensor){&inj_sensor_ops, j};
    } else if (kind == INJ_VALVE_FAULT) {
        j->inner_valve = h->valve;
        h->valve = (struct hal_valve){&inj_valve_ops, j};
    }
}
