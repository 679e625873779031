/* modbus_bus.h - a Modbus bus (TCP or RTU) polled by its own I/O thread, publishing each signal
 * with its timestamp and status to the control loop without locks on the loop side.
 *
 * The thread owns the libmodbus context (a context is not thread-safe). Per signal it reads the
 * value's registers (and the status and heartbeat registers, if mapped) at the signal's rate,
 * with response and byte timeouts far below libmodbus's 0.5 s default. It reads registers only
 * (function codes 3 and 4; see the CVE note on coils in the fieldbus notes). On a dropped
 * connection it closes and reconnects after reconnect_s. Every outcome is counted.
 * Publishing: a sequence lock over three atomic words (value bits, time, status); the reader
 * retries while the writer is mid-update and never waits on the thread. */
#ifndef MODBUS_BUS_H
#define MODBUS_BUS_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "regmap.h"

#define MB_MAX_SIGNALS 16

enum mb_type { MB_TCP, MB_RTU };

struct mb_bus_cfg {
    int type;      /* enum mb_type */
    char host[64]; /* TCP */
    int port;
    char device[128]; /* RTU: serial device */
    int baud;
    char parity; /* 'N', 'E', 'O' */
    int data_bits;
    int stop_bits;
    bool rs485; /* RTU: put the port in RS-485 mode */
    double response_timeout_s;
    double byte_timeout_s;
    double reconnect_s;
};

struct mb_stats {
    atomic_ulong reads, ok, timeouts, exceptions, crc_errors, io_errors, bad_values, reconnects,
        heartbeat_faults;
    atomic_int last_errno; /* of the last failed request */
};

struct mb_signal {
    char name[32];
    struct regmap map;
    int unit_id;
    double rate_hz;
    double heartbeat_timeout_s;
    /* published */
    atomic_uint seq;
    atomic_uint_least64_t value_bits, t_ns, status;
    struct mb_stats st;
    /* thread-private */
    uint64_t next_ns;
    uint16_t hb_last;
    uint64_t hb_changed_ns;
    bool hb_seen;
};

struct mb_bus {
    struct mb_bus_cfg cfg;
    struct mb_signal *sig[MB_MAX_SIGNALS];
    int n_sig;
    pthread_t thread;
    atomic_bool stop;
    atomic_bool connected;
    struct mb_stats st;
    uint64_t retry_ns; /* thread-private: no reconnect before this */
    bool running;
    bool lockstep; /* no thread: the caller polls (mb_bus_poll_due) */
    void *ctx;     /* modbus_t */
};

void mb_bus_init(struct mb_bus *b, const struct mb_bus_cfg *cfg);
void mb_signal_init(struct mb_signal *s, const char *name, const struct regmap *map, int unit_id,
                    double rate_hz, double heartbeat_timeout_s);
int mb_bus_add(struct mb_bus *b, struct mb_signal *s, char *err, unsigned errlen);

/* Creates the context and starts the thread (connecting is the thread's job, so a device that is
 * not there yet does not stop the start). Returns 0, or -1 with a message. */
int mb_bus_start(struct mb_bus *b, char *err, unsigned errlen);
void mb_bus_stop(struct mb_bus *b);

/* Lock-step, for a rig on a synthetic clock: the bus without its thread. The caller connects it
 * and polls it when its clock says, and each sample is stamped with the caller's time, so two
 * runs exchange the same requests at the same synthetic times and publish the same samples.
 * The requests block: never in a real-time loop, only where the clock is synthetic.
 * Returns 0, or -1 with a message (the context, the connection). */
int mb_bus_start_lockstep(struct mb_bus *b, char *err, unsigned errlen);
/* Polls every signal due at now_ns (each on its own grid, 1/rate apart), in the order they were
 * added, and publishes what it read stamped now_ns. Returns the number of failed requests
 * (counted as the thread counts them; a dropped connection is reconnected on the next call). */
int mb_bus_poll_due(struct mb_bus *b, uint64_t now_ns);
/* Starts every signal's schedule again at now_ns: each is due now, then 1/rate apart. */
void mb_bus_schedule_from(struct mb_bus *b, uint64_t now_ns);

/* Loop side: the latest value, lock-free; HAL_NO_DATA before the first. */
/* The I/O thread's decoding of one poll's registers (exposed for the fuzzer and tests): the
 * value's words, the status register (0 if unmapped) and the heartbeat register at now_ns.
 * Returns the status (HAL_OK; HAL_BAD for a non-number, a bad status bit or a value that is not
 * finite after scaling; HAL_FAULT for a heartbeat stuck longer than its timeout), *value in SI
 * (NaN unless HAL_OK or HAL_FAULT with a good value). Counts bad values and heartbeat faults. */
int mb_signal_decode(struct mb_signal *s, const uint16_t *words, uint16_t status_reg,
                     uint16_t heartbeat_reg, uint64_t now_ns, double *value);
void mb_signal_read(const struct mb_signal *s, struct hal_sample *out);

/* The monotonic clock the timestamps are on. */
uint64_t mb_now_ns(void);

#endif
