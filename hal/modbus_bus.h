/* modbus_bus.h - a Modbus bus (TCP or RTU) polled by its own I/O thread, publishing each signal
 * with its timestamp and status to the control loop without locks on the loop side.
 *
 * The thread owns the libmodbus context (a context is not thread-safe). Per signal it reads the
 * value's registers (and the status and heartbeat registers, if mapped) at the signal's rate,
 * with response and byte timeouts far below libmodbus's 0.5 s default. It reads registers only
 * (function codes 3 and 4; see the CVE note on coils in the fieldbus notes). Every reply is
 * checked whole by mb_reply_check, since libmodbus 3.1.6 does not check a TCP reply's unit id,
 * nor its MBAP length, and lets a protocol id such as 0x0100 through. On a dropped connection,
 * or a TCP stream whose framing is lost, it closes and reconnects after reconnect_s. Every
 * outcome is counted under its own kind (enum mb_err).
 * Publishing: a sequence lock over three atomic words (value bits, time, status); the reader
 * retries while the writer is mid-update and never waits on the thread. */
#ifndef MODBUS_BUS_H
#define MODBUS_BUS_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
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

/* What went wrong with a request or its value, each kind counted under its own name: the
 * counters are what a commissioning engineer reads first, so a reply for another device must
 * not look like the device's own refusal. */
enum mb_err {
    MBE_NONE,
    MBE_TIMEOUT,        /* no (whole) reply within the response or byte timeout */
    MBE_EXCEPTION,      /* the device answered with an exception (by code in exception_code) */
    MBE_BAD_UNIT,       /* a reply from another unit id: a gateway's answer for another device */
    MBE_BAD_PROTOCOL,   /* TCP: an MBAP protocol id other than 0 */
    MBE_BAD_LENGTH,     /* TCP: an MBAP length that disagrees with the PDU */
    MBE_BAD_FUNCTION,   /* a function code that is neither the request's nor its exception */
    MBE_BAD_BYTE_COUNT, /* a byte count other than twice the registers asked for */
    MBE_BAD_TID,        /* TCP: the transaction id of another request (a late reply) */
    MBE_CRC,            /* RTU: a frame with a bad CRC */
    MBE_IO,             /* the connection failed (reset, refused, broken pipe) */
    MBE_NOT_A_NUMBER,   /* the value's words are a NaN or an infinity, or not finite scaled */
    MBE_OUT_OF_RANGE,   /* the value, in SI, outside the signal's plausible range */
    MBE_BAD_STATUS,     /* the device's status register flags the value bad */
    MBE_HEARTBEAT,      /* the heartbeat register stopped changing */
    MBE_COUNT
};

/* The name of an enum mb_err ("bad unit id"), and of its counter ("bad unit id", "timeouts"). */
const char *mb_err_name(int e);
const char *mb_err_counter_name(int e);
/* A Modbus exception code's name ("illegal data address"), "unknown" for codes outside 1..11. */
const char *mb_exception_name(int code);

#define MB_EXC_CODES 16 /* exception_code[c] counts code c; [0] counts codes 0 and 16..255 */

struct mb_stats {
    atomic_ulong reads, ok, reconnects;
    atomic_ulong err[MBE_COUNT]; /* by enum mb_err; [MBE_NONE] stays 0 */
    atomic_ulong exception_code[MB_EXC_CODES];
    atomic_int last_errno; /* of the last failed request, when the system or libmodbus set it */
    atomic_int last_err;   /* enum mb_err of the last fault */
};

/* The counters as one line: "reads N, ok N, timeouts N, exceptions N (2 illegal data address N),
 * bad unit id N, ..., reconnects N". Every kind is named, counted or not, so a script can pick
 * its counter by name. */
void mb_stats_format(const struct mb_stats *st, char *buf, size_t len);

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
    uint16_t tid;      /* thread-private: the last TCP transaction id sent */
    bool flush;        /* thread-private: drop what the link holds before the next request */
    bool running;
    bool lockstep; /* no thread: the caller polls (mb_bus_poll_due) */
    void *ctx;     /* modbus_t */
};

void mb_bus_init(struct mb_bus *b, const struct mb_bus_cfg *cfg);
void mb_signal_init(struct mb_signal *s, const char *name, const struct regmap *map, int unit_id,
                    double rate_hz, double heartbeat_timeout_s);
int mb_bus_add(struct mb_bus *b, struct mb_signal *s, char *err, size_t errlen);

/* Creates the context and starts the thread (connecting is the thread's job, so a device that is
 * not there yet does not stop the start). Returns 0, or -1 with a message. */
int mb_bus_start(struct mb_bus *b, char *err, size_t errlen);
void mb_bus_stop(struct mb_bus *b);

/* Lock-step, for a rig on a synthetic clock: the bus without its thread. The caller connects it
 * and polls it when its clock says, and each sample is stamped with the caller's time, so two
 * runs exchange the same requests at the same synthetic times and publish the same samples.
 * The requests block: never in a real-time loop, only where the clock is synthetic.
 * Returns 0, or -1 with a message (the context, the connection). */
int mb_bus_start_lockstep(struct mb_bus *b, char *err, size_t errlen);
/* Polls every signal due at now_ns (each on its own grid, 1/rate apart), in the order they were
 * added, and publishes what it read stamped now_ns. Returns the number of failed requests
 * (counted as the thread counts them; a dropped connection is reconnected on the next call). */
int mb_bus_poll_due(struct mb_bus *b, uint64_t now_ns);
/* Starts every signal's schedule again at now_ns: each is due now, then 1/rate apart. */
void mb_bus_schedule_from(struct mb_bus *b, uint64_t now_ns);

/* One register read, and the check of its reply (exposed for the tests and the fuzzer). */
struct mb_read_req {
    int type; /* enum mb_type */
    uint16_t tid;
    int unit, function, count; /* function 3 or 4; count 1..125 */
};
/* Checks a reply as modbus_receive_confirmation returns it (TCP: the MBAP header and the PDU;
 * RTU: the address, the PDU and the CRC, which libmodbus has checked) field by field against
 * the request: transaction id, protocol id 0, the MBAP length against the PDU's, the unit id,
 * the function code and the byte count. Returns MBE_NONE with the registers in words,
 * MBE_EXCEPTION with the code in *exc_code, or the fault. */
int mb_reply_check(const struct mb_read_req *q, const uint8_t *rsp, int len, uint16_t *words,
                   int *exc_code);

/* The I/O thread's decoding of one poll's registers (exposed for the fuzzer and tests): the
 * value's words, the status register (0 if unmapped) and the heartbeat register at now_ns.
 * Returns the status: HAL_OK; HAL_BAD for a non-number, a value that is not finite after
 * scaling, one outside the map's plausible range or a bad status bit; HAL_FAULT for a heartbeat
 * stuck longer than its timeout. *value in SI (NaN unless HAL_OK or HAL_FAULT with a good
 * value), *err the enum mb_err of a fault (MBE_NONE if HAL_OK). Counts each kind of fault. */
int mb_signal_decode(struct mb_signal *s, const uint16_t *words, uint16_t status_reg,
                     uint16_t heartbeat_reg, uint64_t now_ns, double *value, int *err);
/* Loop side: the latest value, lock-free; HAL_NO_DATA before the first. */
void mb_signal_read(const struct mb_signal *s, struct hal_sample *out);
/* The same, and the enum mb_err published with it (why it is not HAL_OK; MBE_NONE if it is),
 * with the exception code for MBE_EXCEPTION (else 0). */
void mb_signal_read_err(const struct mb_signal *s, struct hal_sample *out, int *err, int *exc_code);

/* The monotonic clock the timestamps are on. */
uint64_t mb_now_ns(void);

#endif
