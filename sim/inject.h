/* inject.h - fault injection between a device and the loop, for tests, commissioning and
 * training on the sim: from a start time to an end time a sensor's readings go stale (the last
 * reading stands, its time with it), NaN, out of range or frozen (the value stuck, fresh time
 * stamps), or the valve's HAL reports a fault (as the CAN HAL does on a lost heartbeat). */
#ifndef INJECT_H
#define INJECT_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

enum inj_kind {
    INJ_NONE,
    INJ_LOAD_CELL_STALE,
    INJ_LOAD_CELL_NAN,
    INJ_LOAD_CELL_RANGE,
    INJ_LOAD_CELL_FROZEN,
    INJ_PRESSURE_STALE,
    INJ_PRESSURE_NAN,
    INJ_PRESSURE_RANGE,
    INJ_PRESSURE_FROZEN,
    INJ_VALVE_FAULT,
    INJ_COUNT
};

struct inj {
    struct hal_sensor inner_sensor;
    struct hal_valve inner_valve;
    const struct hal *clock; /* for the time */
    int kind;
    uint64_t from_ns, to_ns;
    struct hal_sample held; /* the reading at from_ns */
    bool have_held;
};

/* Wraps the device of `kind` in h with the injector j (h's clock gives the time). */
void inj_bind(struct inj *j, struct hal *h, int kind, double from_s, double to_s);

/* NULL-terminated; defined with the parameter table (config/params.c), which names them too. */
extern const char *const inj_kind_names[];

#endif
