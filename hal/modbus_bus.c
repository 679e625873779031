/* modbus_bus.c - see modbus_bus.h. */
#define _GNU_SOURCE
#include "modbus_bus.h"
#include "rt.h"

#include <errno.h>
#include <math.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>

uint64_t mb_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
}

static const char *const err_names[MBE_COUNT] = {
    "none",       "timeout",      "exception",      "bad unit id",        "bad protocol id",
    "bad length", "bad function", "bad byte count", "bad transaction id", "crc",
    "io",         "not a number", "out of range",   "status bad",         "heartbeat stopped"};
static const char *const counter_names[MBE_COUNT] = {
    "none",       "timeouts",     "exceptions",     "bad unit id",        "bad protocol id",
    "bad length", "bad function", "bad byte count", "bad transaction id", "crc",
    "io",         "not a number", "out of range",   "status bad",         "heartbeat stopped"};

const char *mb_err_name(int e)
{
    return e >= 0 && e < MBE_COUNT ? err_names[e] : "?";
}

const char *mb_err_counter_name(int e)
{
    return e >= 0 && e < MBE_COUNT ? counter_names[e] : "?";
}

const char *mb_exception_name(int code)
{
    static const char *const names[] = {"unknown",
                                        "illegal function",
                                        "illegal data address",
                                        "illegal data value",
                                        "slave or server failure",
                                        "acknowledge",
                                        "slave or server busy",
                                        "negative acknowledge",
                                        "memory parity",
                                        "unknown",
                                        "gateway path unavailable",
                                        "gateway target failed to respond"};
    return code > 0 && code < (int)(sizeof names / sizeof names[0]) ? names[code] : "unknown";
}

void mb_stats_format(const struct mb_stats *st, char *buf, size_t len)
{
    size_t n = 0;
#define PUT(...)                                                                                   \
    do {                                                                                           \
        int k_ = snprintf(buf + n, n < len ? len - n : 0, __VA_ARGS__);                            \
        n += k_ > 0 ? (size_t)k_ : 0;                                                              \
    } while (0)
    if (len)
        buf[0] = '\0';
    PUT("reads %lu, ok %lu", atomic_load(&st->reads), atomic_load(&st->ok));
    for (int e = MBE_NONE + 1; e < MBE_COUNT; e++) {
        PUT(", %s %lu", counter_names[e], atomic_load(&st->err[e]));
        if (e != MBE_EXCEPTION || atomic_load(&st->err[e]) == 0)
            continue;
        const char *sep = " (";
        for (int c = 1; c <= MB_EXC_CODES; c++) {
            unsigned long k = atomic_load(&st->exception_code[c % MB_EXC_CODES]);
            if (k == 0)
                continue;
            if (c < MB_EXC_CODES)
                PUT("%s%d %s %lu", sep, c, mb_exception_name(c), k);
            else
                PUT("%sother codes %lu", sep, k);
            sep = ", ";
        }
        PUT(")");
    }
    PUT(", reconnects %lu", atomic_load(&st->reconnects));
#undef PUT
}

static void sleep_until(uint64_t t_ns)
{
    struct timespec ts = {(time_t)(t_ns / 1000000000ULL), (long)(t_ns % 1000000000ULL)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}

void mb_bus_init(struct mb_bus *b, const struct mb_bus_cfg *cfg)
{
    memset(b, 0, sizeof *b);
    b->cfg = *cfg;
    atomic_init(&b->stop, false);
    atomic_init(&b->connected, false);
}

void mb_signal_init(struct mb_signal *s, const char *name, const struct regmap *map, int unit_id,
                    double rate_hz, double heartbeat_timeout_s)
{
    memset(s, 0, sizeof *s);
    snprintf(s->name, sizeof s->name, "%s", name);
    s->map = *map;
    s->unit_id = unit_id;
    s->rate_hz = rate_hz;
    s->heartbeat_timeout_s = heartbeat_timeout_s;
    atomic_init(&s->seq, 0);
    double nan = NAN; /* no value before the first answer */
    uint64_t bits;
    memcpy(&bits, &nan, sizeof bits);
    atomic_init(&s->value_bits, bits);
    atomic_init(&s->status, HAL_NO_DATA);
}

int mb_bus_add(struct mb_bus *b, struct mb_signal *s, char *err, size_t errlen)
{
    if (b->n_sig >= MB_MAX_SIGNALS) {
        snprintf(err, errlen, "modbus: more than %d signals on one bus", MB_MAX_SIGNALS);
        return -1;
    }
    if (regmap_check(&s->map, err, errlen) != 0)
        return -1;
    if (!(s->rate_hz > 0.0 && s->rate_hz <= 1e6)) {
        snprintf(err, errlen, "modbus: %s: rate %g Hz outside 0..1e6 Hz", s->name, s->rate_hz);
        return -1;
    }
    if (s->unit_id < 0 || s->unit_id > 247) {
        snprintf(err, errlen, "modbus: %s: unit id %d outside 0..247", s->name, s->unit_id);
        return -1;
    }
    b->sig[b->n_sig++] = s;
    return 0;
}

/* The status word carries the enum mb_err and an exception's code above the hal_status, so
 * that the reason travels with its sample through the one sequence lock. */
static void publish(struct mb_signal *s, double v, uint64_t t_ns, int status, int err, int code)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    unsigned q = atomic_load_explicit(&s->seq, memory_order_relaxed);
    atomic_store_explicit(&s->seq, q + 1, memory_order_relaxed);
    atomic_thread_fence(memory_order_release);
    atomic_store_explicit(&s->value_bits, bits, memory_order_relaxed);
    atomic_store_explicit(&s->t_ns, t_ns, memory_order_relaxed);
    atomic_store_explicit(&s->status,
                          (uint64_t)status | (uint64_t)err << 8 | (uint64_t)(code & 0xff) << 16,
                          memory_order_relaxed);
    atomic_store_explicit(&s->seq, q + 2, memory_order_release);
}

void mb_signal_read_err(const struct mb_signal *s, struct hal_sample *out, int *err, int *exc_code)
{
    for (int tries = 0; tries < 64; tries++) {
        unsigned q1 = atomic_load_explicit(&s->seq, memory_order_acquire);
        if (q1 & 1u)
            continue;
        uint64_t bits = atomic_load_explicit(&s->value_bits, memory_order_relaxed);
        uint64_t t = atomic_load_explicit(&s->t_ns, memory_order_relaxed);
        uint64_t st = atomic_load_explicit(&s->status, memory_order_relaxed);
        atomic_thread_fence(memory_order_acquire);
        if (atomic_load_explicit(&s->seq, memory_order_relaxed) != q1)
            continue;
        memcpy(&out->value, &bits, sizeof out->value);
        out->t_ns = t;
        out->status = (int)(st & 0xff);
        *err = (int)(st >> 8 & 0xff);
        *exc_code = (int)(st >> 16 & 0xff);
        return;
    }
    /* The writer held it through 64 tries (it never should): report no fresh data. */
    out->value = NAN;
    out->t_ns = 0;
    out->status = HAL_NO_DATA;
    *err = MBE_NONE;
    *exc_code = 0;
}

void mb_signal_read(const struct mb_signal *s, struct hal_sample *out)
{
    int err, code;
    mb_signal_read_err(s, out, &err, &code);
}

static void tick_stat(atomic_ulong *c)
{
    atomic_fetch_add_explicit(c, 1, memory_order_relaxed);
}

/* Counts a fault of a request or of its value, on the signal and on its bus (b may be NULL). */
static void count_err(struct mb_bus *b, struct mb_signal *s, int e)
{
    tick_stat(&s->st.err[e]);
    atomic_store_explicit(&s->st.last_err, e, memory_order_relaxed);
    if (b) {
        tick_stat(&b->st.err[e]);
        atomic_store_explicit(&b->st.last_err, e, memory_order_relaxed);
    }
}

static int decode(struct mb_bus *b, struct mb_signal *s, const uint16_t *words, uint16_t status_reg,
                  uint16_t heartbeat_reg, uint64_t now_ns, double *value, int *err)
{
    double raw;
    int status = HAL_OK, e = MBE_NONE;
    *value = NAN;
    if (regmap_decode_raw(&s->map, words, &raw) != 0) {
        e = MBE_NOT_A_NUMBER;
    } else if (status_reg & s->map.status_bad) {
        e = MBE_BAD_STATUS;
    } else {
        double v = regmap_to_si(&s->map, raw);
        if (!isfinite(v)) /* a float too large for its scale */
            e = MBE_NOT_A_NUMBER;
        else if (s->map.range && !(v >= s->map.min_si && v <= s->map.max_si))
            e = MBE_OUT_OF_RANGE; /* 3e38 bar from a transmitter is no pressure */
        else
            *value = v;
    }
    if (e != MBE_NONE) {
        status = HAL_BAD;
        count_err(b, s, e);
    }
    if (s->map.heartbeat_address >= 0) {
        if (!s->hb_seen || heartbeat_reg != s->hb_last) {
            s->hb_last = heartbeat_reg;
            s->hb_changed_ns = now_ns;
            s->hb_seen = true;
        } else if ((double)(now_ns - s->hb_changed_ns) * 1e-9 > s->heartbeat_timeout_s) {
            status = HAL_FAULT; /* the device answers but its firmware has stopped */
            e = MBE_HEARTBEAT;
            count_err(b, s, e);
        }
    }
    if (err)
        *err = e;
    return status;
}

int mb_signal_decode(struct mb_signal *s, const uint16_t *words, uint16_t status_reg,
                     uint16_t heartbeat_reg, uint64_t now_ns, double *value, int *err)
{
    return decode(NULL, s, words, status_reg, heartbeat_reg, now_ns, value, err);
}

int mb_reply_check(const struct mb_read_req *q, const uint8_t *rsp, int len, uint16_t *words,
                   int *exc_code)
{
    /* Where the PDU starts, and its length as received. */
    int h = q->type == MB_TCP ? 7 : 1;
    int pdu_len = q->type == MB_TCP ? len - 7 : len - 3; /* RTU: less the address and CRC */
    if (pdu_len < 2) /* libmodbus returns at least the function and one byte */
        return MBE_BAD_LENGTH;
    if (q->type == MB_TCP) {
        if ((rsp[0] << 8 | rsp[1]) != q->tid)
            return MBE_BAD_TID;
        if (rsp[2] != 0 || rsp[3] != 0)
            return MBE_BAD_PROTOCOL;
    }
    if (rsp[h - 1] != q->unit)
        return MBE_BAD_UNIT;
    const uint8_t *pdu = rsp + h;
    bool exception = pdu[0] == (q->function | 0x80);
    if (!exception && pdu[0] != q->function)
        return MBE_BAD_FUNCTION;
    /* The MBAP length counts the unit id and the PDU. libmodbus frames a reply by its function
     * code and byte count, never by this field, so a length that disagrees is seen here. */
    if (q->type == MB_TCP && (rsp[4] << 8 | rsp[5]) != pdu_len + 1)
        return MBE_BAD_LENGTH;
    if (exception) {
        *exc_code = pdu[1];
        return MBE_EXCEPTION;
    }
    if (pdu[1] != 2 * q->count || pdu_len != 2 + 2 * q->count)
        return MBE_BAD_BYTE_COUNT;
    for (int i = 0; i < q->count; i++)
        words[i] = (uint16_t)(pdu[2 + 2 * i] << 8 | pdu[3 + 2 * i]);
    return MBE_NONE;
}

/* Late answers dropped at most in one request, and how far back their transaction ids may be. */
#define MB_STALE_MAX 16

/* One read of count registers at addr: the request, the reply, the reply's check. Returns
 * MBE_NONE with the words, or the fault (*exc_code for an exception). libmodbus 3.1.6's own
 * read functions take a reply from another unit id, a protocol id of 0x0100 and any MBAP length
 * as good over TCP, and report a wrong function or byte count as EMBBADDATA, which reads as an
 * exception; so the request goes out raw and the reply comes back raw, to be checked here. */
static int read_regs(struct mb_bus *b, struct mb_signal *s, int addr, int n, uint16_t *dst,
                     int *exc_code, bool *resync)
{
    modbus_t *ctx = b->ctx;
    struct mb_read_req q = {.type = b->cfg.type,
                            .unit = s->unit_id,
                            .function = s->map.kind == REG_INPUT ? 4 : 3,
                            .count = n};
    if (b->flush) {
        /* After a failed exchange, a late reply (or the rest of a bad frame) may be waiting:
         * it must not be taken as the answer to this request. */
        modbus_flush(ctx);
        b->flush = false;
    }
    uint8_t pdu[6] = {(uint8_t)s->unit_id, (uint8_t)q.function, (uint8_t)(addr >> 8),
                      (uint8_t)addr,       (uint8_t)(n >> 8),   (uint8_t)n};
    if (b->cfg.type == MB_TCP) {
        /* Sent here, not by modbus_send_raw_request: that always sends transaction id 0, and
         * then a late reply to an earlier request would pass for this one's. */
        q.tid = ++b->tid;
        uint8_t adu[12] = {(uint8_t)(q.tid >> 8), (uint8_t)q.tid, 0, 0, 0, 6};
        memcpy(adu + 6, pdu, sizeof pdu);
        int fd = modbus_get_socket(ctx);
        ssize_t w = fd >= 0 ? send(fd, adu, sizeof adu, MSG_NOSIGNAL) : -1;
        if (w != (ssize_t)sizeof adu) {
            if (w >= 0)
                errno = EIO;
            else if (fd < 0)
                errno = ENOTCONN;
            return MBE_IO;
        }
    } else if (modbus_send_raw_request(ctx, pdu, sizeof pdu) != (int)sizeof pdu + 2) {
        return MBE_IO;
    }
    uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
    int len, e;
    for (int stale = 0;; stale++) {
        errno = 0;
        len = modbus_receive_confirmation(ctx, rsp);
        if (len < 0) {
            if (errno == ETIMEDOUT)
                e = MBE_TIMEOUT;
            else if (errno == EMBBADCRC)
                e = MBE_CRC;
            else if (errno == EMBBADDATA) /* "too many data": a byte count past the frame */
                e = MBE_BAD_BYTE_COUNT;
            else
                e = MBE_IO;
        } else if (len == 0) {
            e = MBE_BAD_UNIT; /* RTU: libmodbus drops a frame from another address this way */
        } else {
            e = mb_reply_check(&q, rsp, len, dst, exc_code);
        }
        /* A whole frame with the id of one of the last requests is a late answer to one that
         * timed out: dropped (counted), and the wait for this request's answer goes on. Taken
         * as a failure instead, every request after it would read its predecessor's answer. */
        if (e == MBE_BAD_TID && stale < MB_STALE_MAX && rsp[2] == 0 && rsp[3] == 0 &&
            (rsp[4] << 8 | rsp[5]) == len - 6 &&
            (uint16_t)(q.tid - (rsp[0] << 8 | rsp[1])) <= MB_STALE_MAX) {
            count_err(b, s, MBE_BAD_TID);
            /* Acknowledged at once: a server with Nagle's algorithm on holds its next answer
             * until the last is acknowledged, and a delayed ACK (40 ms on Linux) outlasts the
             * response timeout, so each answer would come one request late for good. */
            int one = 1;
            setsockopt(modbus_get_socket(ctx), IPPROTO_TCP, TCP_QUICKACK, &one, sizeof one);
            continue;
        }
        break;
    }
    /* A TCP stream whose framing is in doubt (an MBAP length that disagrees with the frame
     * libmodbus read, or libmodbus stopped in the middle of a frame) cannot be resynchronised
     * from inside: only a new connection starts at a frame boundary. */
    if (b->cfg.type == MB_TCP &&
        ((len >= 7 && (rsp[4] << 8 | rsp[5]) != len - 6) || (len < 0 && errno == EMBBADDATA)))
        *resync = true;
    if (e != MBE_NONE)
        b->flush = true;
    return e;
}

/* One poll of a signal; false if the request failed. The sample's time: the middle of the
 * exchange on the monotonic clock, or the caller's time in lock-step. */
static bool poll_signal(struct mb_bus *b, struct mb_signal *s, uint64_t now)
{
    modbus_set_slave(b->ctx, s->unit_id);
    tick_stat(&s->st.reads);
    tick_stat(&b->st.reads);
    uint16_t w[2], stat = 0, hb = 0;
    int n = regmap_words(&s->map), exc = 0, e;
    bool resync = false;
    uint64_t t0 = b->lockstep ? now : mb_now_ns();
    e = read_regs(b, s, s->map.address, n, w, &exc, &resync);
    if (e == MBE_NONE && s->map.status_address >= 0)
        e = read_regs(b, s, s->map.status_address, 1, &stat, &exc, &resync);
    if (e == MBE_NONE && s->map.heartbeat_address >= 0)
        e = read_regs(b, s, s->map.heartbeat_address, 1, &hb, &exc, &resync);
    if (e != MBE_NONE)
        goto fail;
    tick_stat(&s->st.ok);
    tick_stat(&b->st.ok);
    double v;
    int status = decode(b, s, w, stat, hb, now, &v, &e);
    publish(s, v, b->lockstep ? now : t0 + (mb_now_ns() - t0) / 2, status, e, 0);
    return true;
fail:
    if (e == MBE_IO || e == MBE_TIMEOUT || e == MBE_CRC) {
        atomic_store_explicit(&b->st.last_errno, errno, memory_order_relaxed);
        atomic_store_explicit(&s->st.last_errno, errno, memory_order_relaxed);
    }
    count_err(b, s, e);
    if (e == MBE_EXCEPTION) {
        int c = exc > 0 && exc < MB_EXC_CODES ? exc : 0;
        tick_stat(&s->st.exception_code[c]);
        tick_stat(&b->st.exception_code[c]);
    }
    /* A reply that came but is not a good answer is published as a fault: the device said no,
     * or something else answered in its place. No reply (a timeout, a CRC error, a late reply
     * to an earlier request, a dropped link) publishes nothing: the value goes stale. */
    if (e != MBE_TIMEOUT && e != MBE_CRC && e != MBE_BAD_TID && e != MBE_IO)
        publish(s, NAN, t0, HAL_FAULT, e, e == MBE_EXCEPTION ? exc : 0);
    if (e == MBE_IO || resync) {
        /* Back off before reconnecting: a device that accepts and then drops the connection
         * must not be answered with a storm of reconnects. */
        modbus_close(b->ctx);
        atomic_store(&b->connected, false);
        b->flush = false;
        b->retry_ns = mb_now_ns() + (uint64_t)(b->cfg.reconnect_s * 1e9);
    }
    return false;
}

/* A signal's next poll, 1/rate after the last on its grid; behind (late, or the schedule's
 * start), one period from now: skipped forward, no burst. */
static void next_poll(struct mb_signal *s, uint64_t now_ns)
{
    uint64_t per = (uint64_t)(1e9 / s->rate_hz);
    s->next_ns += per;
    if (s->next_ns < now_ns)
        s->next_ns = now_ns + per;
}

static void *bus_thread(void *arg)
{
    struct mb_bus *b = arg;
    prctl(PR_SET_TIMERSLACK, 1000UL, 0, 0, 0);
    modbus_t *ctx = b->ctx;
    uint64_t period_floor = 1000000ULL; /* 1 ms */
    while (!atomic_load(&b->stop)) {
        if (!atomic_load(&b->connected)) {
            while (!atomic_load(&b->stop) && mb_now_ns() < b->retry_ns)
                sleep_until(mb_now_ns() + 5000000ULL);
            if (atomic_load(&b->stop))
                break;
            if (modbus_connect(ctx) == 0) {
                atomic_store(&b->connected, true);
                uint64_t now = mb_now_ns();
                for (int i = 0; i < b->n_sig; i++)
                    b->sig[i]->next_ns = now;
            } else {
                tick_stat(&b->st.reconnects);
                uint64_t until = mb_now_ns() + (uint64_t)(b->cfg.reconnect_s * 1e9);
                while (!atomic_load(&b->stop) && mb_now_ns() < until)
                    sleep_until(mb_now_ns() + 10000000ULL);
                continue;
            }
        }
        uint64_t now = mb_now_ns(), earliest = UINT64_MAX;
        for (int i = 0; i < b->n_sig && atomic_load(&b->connected); i++) {
            struct mb_signal *s = b->sig[i];
            if (now >= s->next_ns) {
                poll_signal(b, s, now);
                now = mb_now_ns();
                next_poll(s, now);
            }
            if (s->next_ns < earliest)
                earliest = s->next_ns;
        }
        if (!atomic_load(&b->connected)) {
            tick_stat(&b->st.reconnects);
            continue;
        }
        b->retry_ns = 0;
        if (earliest == UINT64_MAX)
            earliest = now + period_floor;
        /* Waits shorter than the timer's granularity are not slept (a sleep costs more than
         * they are worth); the thread's timer slack is 1 us, so longer ones end on time. */
        uint64_t t = mb_now_ns();
        if (earliest > t + 20000ULL) {
            uint64_t cap = t + 10000000ULL; /* wake at least every 10 ms to see stop */
            sleep_until(earliest < cap ? earliest : cap);
        }
    }
    return NULL;
}

static int make_context(struct mb_bus *b, char *err, size_t errlen)
{
    modbus_t *ctx;
    if (b->cfg.type == MB_TCP) {
        ctx = modbus_new_tcp(b->cfg.host, b->cfg.port);
    } else {
        ctx = modbus_new_rtu(b->cfg.device, b->cfg.baud, b->cfg.parity, b->cfg.data_bits,
                             b->cfg.stop_bits);
    }
    if (!ctx) {
        snprintf(err, errlen, "modbus: cannot create the %s context: %s",
                 b->cfg.type == MB_TCP ? "TCP" : "RTU", modbus_strerror(errno));
        return -1;
    }
    double rt = b->cfg.response_timeout_s, bt = b->cfg.byte_timeout_s;
    modbus_set_response_timeout(ctx, (uint32_t)rt, (uint32_t)((rt - floor(rt)) * 1e6));
    modbus_set_byte_timeout(ctx, (uint32_t)bt, (uint32_t)((bt - floor(bt)) * 1e6));
    modbus_set_error_recovery(ctx, MODBUS_ERROR_RECOVERY_PROTOCOL); /* never LINK: it retries
                                                                       connect forever */
    b->ctx = ctx;
    return 0;
}

int mb_bus_start(struct mb_bus *b, char *err, size_t errlen)
{
    if (make_context(b, err, errlen) != 0)
        return -1;
    modbus_t *ctx = b->ctx;
    if (b->cfg.type == MB_RTU && b->cfg.rs485) {
        if (modbus_connect(ctx) == 0) {
            modbus_rtu_set_serial_mode(ctx, MODBUS_RTU_RS485);
            atomic_store(&b->connected, true);
        }
    }
    atomic_store(&b->stop, false);
    if (rt_thread_create(&b->thread, "accum-modbus", bus_thread, b) != 0) {
        snprintf(err, errlen, "modbus: cannot start the I/O thread");
        modbus_free(ctx);
        b->ctx = NULL;
        return -1;
    }
    b->running = true;
    return 0;
}

static const char *bus_name(const struct mb_bus *b, char *buf, size_t len)
{
    if (b->cfg.type == MB_TCP)
        snprintf(buf, len, "TCP %s:%d", b->cfg.host, b->cfg.port);
    else
        snprintf(buf, len, "RTU %s", b->cfg.device);
    return buf;
}

int mb_bus_start_lockstep(struct mb_bus *b, char *err, size_t errlen)
{
    if (make_context(b, err, errlen) != 0)
        return -1;
    if (modbus_connect(b->ctx) != 0) {
        char name[200];
        snprintf(err, errlen, "modbus: cannot connect to %s: %s", bus_name(b, name, sizeof name),
                 modbus_strerror(errno));
        modbus_free(b->ctx);
        b->ctx = NULL;
        return -1;
    }
    if (b->cfg.type == MB_RTU && b->cfg.rs485)
        modbus_rtu_set_serial_mode(b->ctx, MODBUS_RTU_RS485);
    atomic_store(&b->connected, true);
    b->lockstep = true;
    b->running = true;
    for (int i = 0; i < b->n_sig; i++)
        b->sig[i]->next_ns = 0;
    return 0;
}

int mb_bus_poll_due(struct mb_bus *b, uint64_t now_ns)
{
    int failed = 0;
    if (!atomic_load(&b->connected)) {
        if (modbus_connect(b->ctx) != 0) {
            tick_stat(&b->st.reconnects);
            return 1;
        }
        atomic_store(&b->connected, true);
    }
    for (int i = 0; i < b->n_sig && atomic_load(&b->connected); i++) {
        struct mb_signal *s = b->sig[i];
        if (now_ns < s->next_ns)
            continue;
        failed += !poll_signal(b, s, now_ns);
        next_poll(s, now_ns);
    }
    return failed;
}

void mb_bus_schedule_from(struct mb_bus *b, uint64_t now_ns)
{
    for (int i = 0; i < b->n_sig; i++)
        b->sig[i]->next_ns = now_ns;
}

void mb_bus_stop(struct mb_bus *b)
{
    if (!b->running)
        return;
    if (!b->lockstep) {
        atomic_store(&b->stop, true);
        pthread_join(b->thread, NULL);
    }
    modbus_close((modbus_t *)b->ctx);
    modbus_free((modbus_t *)b->ctx);
    b->ctx = NULL;
    b->running = false;
}
