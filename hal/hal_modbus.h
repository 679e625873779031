/* hal_modbus.h - the Modbus backend bound to the HAL: the load cell, the pressure transmitter,
 * the carriage position and the line speeds (and the drives' references from the line PLC), each
 * a signal with its own bus and register map. Signals with the same bus share one connection
 * and one I/O thread. The valve and the clock are other backends'. */
#ifndef HAL_MODBUS_H
#define HAL_MODBUS_H

#include <stddef.h>
#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "modbus_bus.h"

enum mb_sig {
    MBS_LOAD_CELL,
    MBS_PRESSURE,
    MBS_POSITION,
    MBS_VP,
    MBS_VE,
    MBS_VP_REF,
    MBS_VE_REF,
    MBS_COUNT
};
enum mb_device { MBD_GENERIC, MBD_KELLER_30X, MBD_LAUMAS_TLU, MBD_FLINTEC_FT111, MBD_COUNT };

const char *hal_modbus_signal_name(int sig);

struct hal_modbus_signal_cfg {
    bool enabled;
    int device;   /* enum mb_device: the preset the map came from */
    int bus_type; /* enum mb_type */
    char host[64];
    int port;
    char serial[128];
    int baud;
    int parity; /* 0 none, 1 even, 2 odd */
    int stop_bits;
    bool rs485;
    double response_timeout_s, byte_timeout_s, reconnect_s;
    int unit_id;
    int reg_kind; /* enum reg_kind */
    int address;
    int dtype; /* enum reg_dtype */
    int order; /* enum reg_order */
    double scale, offset;
    char unit[24];      /* the device's unit, e.g. "bar", "kgf", "mm", "m/min" */
    double unit_si;     /* derived: SI per unit */
    int status_address; /* -1: none */
    int status_mask;
    int heartbeat_address;
    double heartbeat_timeout_s;
    double rate_hz;
    double min_si, max_si; /* the plausible range of the value; outside it, a fault */
};

struct hal_modbus_cfg {
    struct hal_modbus_signal_cfg sig[MBS_COUNT];
};

/* Fills a signal's map and bus defaults from a device preset. */
void hal_modbus_apply_device(struct hal_modbus_signal_cfg *s, int device);

struct hal_modbus {
    struct mb_bus bus[MBS_COUNT];
    int n_bus;
    struct mb_signal sig[MBS_COUNT];
    bool enabled[MBS_COUNT];
};

/* Builds the buses and starts their threads. Returns 0, or -1 with a message. */
int hal_modbus_start(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, char *err,
                     size_t errlen);
void hal_modbus_stop(struct hal_modbus *m);

/* The same backend in lock-step, for a rig on a synthetic clock: the buses connected now, no
 * I/O threads; hal_modbus_poll() makes the polls due at now_ns (see mb_bus_poll_due) and
 * returns the number of failed requests. Blocking: never in a real-time loop. */
int hal_modbus_start_lockstep(struct hal_modbus *m, const struct hal_modbus_cfg *cfg, char *err,
                              size_t errlen);
int hal_modbus_poll(struct hal_modbus *m, uint64_t now_ns);
/* Every signal's poll schedule starts again at now_ns. */
void hal_modbus_schedule_from(struct hal_modbus *m, uint64_t now_ns);

/* Binds the load cell, pressure, position and speeds of h to the backend. */
void hal_modbus_bind(struct hal_modbus *m, struct hal *h);

/* The regmap of a signal's configuration (for a device simulator presenting the same map). */
void hal_modbus_regmap(const struct hal_modbus_signal_cfg *s, struct regmap *out);

#endif
