/* modbus_bus.c - see modbus_bus.h. */
#define _GNU_SOURCE
#include "modbus_bus.h"

#include <errno.h>
#include <math.h>
#include <modbus/modbus.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>

uint64_t mb_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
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

int mb_bus_add(struct mb_bus *b, struct mb_signal *s, char *err, unsigned errlen)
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

static void publish(struct mb_signal *s, double v, uint64_t t_ns, int status)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    unsigned q = atomic_load_explicit(&s->seq, memory_order_relaxed);
    atomic_store_explicit(&s->seq, q + 1, memory_order_relaxed);
    atomic_thread_fence(memory_order_release);
    atomic_store_explicit(&s->value_bits, bits, memory_order_relaxed);
    atomic_store_explicit(&s->t_ns, t_ns, memory_order_relaxed);
    atomic_store_explicit(&s->status, (uint64_t)status, memory_order_relaxed);
    atomic_store_explicit(&s->seq, q + 2, memory_order_release);
}

void mb_signal_read(const struct mb_signal *s, struct hal_sample *out)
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
        out->status = (int)st;
        return;
    }
    /* The writer held it through 64 tries (it never should): report no fresh data. */
    out->value = NAN;
    out->t_ns = 0;
    out->status = HAL_NO_DATA;
}

static void tick_stat(atomic_ulong *c)
{
    atomic_fetch_add_explicit(c, 1, memory_order_relaxed);
}

/* Classifies a failed request; true if the connection must be rebuilt. */
static bool count_error(struct mb_bus *b, struct mb_signal *s, int e)
{
    atomic_store_explicit(&b->st.last_errno, e, memory_order_relaxed);
    atomic_store_explicit(&s->st.last_errno, e, memory_order_relaxed);
    if (e == ETIMEDOUT) {
        tick_stat(&s->st.timeouts);
        tick_stat(&b->st.timeouts);
        return false; /* a slave that does not answer keeps its connection */
    }
    if (e == EMBBADCRC) {
        tick_stat(&s->st.crc_errors);
        tick_stat(&b->st.crc_errors);
        return false;
    }
    if (e > MODBUS_ENOBASE && e < MODBUS_ENOBASE + 0x20) {
        tick_stat(&s->st.exceptions);
        tick_stat(&b->st.exceptions);
        return false;
    }
    tick_stat(&s->st.io_errors);
    tick_stat(&b->st.io_errors);
    return true; /* a reset connection, a broken pipe, a bad frame */
}

int mb_signal_decode(struct mb_signal *s, const uint16_t *words, uint16_t status_reg,
                     uint16_t heartbeat_reg, uint64_t now_ns, double *value)
{
    double raw;
    int status = HAL_OK;
    *value = NAN;
    if (regmap_decode_raw(&s->map, words, &raw) != 0 || (status_reg & s->map.status_bad)) {
        status = HAL_BAD;
        tick_stat(&s->st.bad_values);
    } else {
        *value = regmap_to_si(&s->map, raw);
        if (!isfinite(*value)) { /* a float too large for its scale */
            *value = NAN;
            status = HAL_BAD;
            tick_stat(&s->st.bad_values);
        }
    }
    if (s->map.heartbeat_address >= 0) {
        if (!s->hb_seen || heartbeat_reg != s->hb_last) {
            s->hb_last = heartbeat_reg;
            s->hb_changed_ns = now_ns;
            s->hb_seen = true;
        } else if ((double)(now_ns - s->hb_changed_ns) * 1e-9 > s->heartbeat_timeout_s) {
            status = HAL_FAULT; /* the device answers but its firmware has stopped */
            tick_stat(&s->st.heartbeat_faults);
        }
    }
    return status;
}

static int read_regs(modbus_t *ctx, int kind, int addr, int n, uint16_t *dst)
{
    return kind == REG_INPUT ? modbus_read_input_registers(ctx, addr, n, dst)
                             : modbus_read_registers(ctx, addr, n, dst);
}

/* One poll of a signal; false if the request failed. The sample's time: the middle of the
 * exchange on the monotonic clock, or the caller's time in lock-step. */
static bool poll_signal(struct mb_bus *b, struct mb_signal *s, uint64_t now)
{
    modbus_t *ctx = b->ctx;
    modbus_set_slave(ctx, s->unit_id);
    tick_stat(&s->st.reads);
    tick_stat(&b->st.reads);
    uint16_t w[2], stat = 0, hb = 0;
    int n = regmap_words(&s->map);
    uint64_t t0 = b->lockstep ? now : mb_now_ns();
    if (read_regs(ctx, s->map.kind, s->map.address, n, w) != n)
        goto fail;
    if (s->map.status_address >= 0 &&
        read_regs(ctx, s->map.kind, s->map.status_address, 1, &stat) != 1)
        goto fail;
    if (s->map.heartbeat_address >= 0 &&
        read_regs(ctx, s->map.kind, s->map.heartbeat_address, 1, &hb) != 1)
        goto fail;
    tick_stat(&s->st.ok);
    tick_stat(&b->st.ok);
    double v;
    int status = mb_signal_decode(s, w, stat, hb, now, &v);
    publish(s, v, b->lockstep ? now : t0 + (mb_now_ns() - t0) / 2, status);
    return true;
fail : {
    int e = errno;
    bool reconnect = count_error(b, s, e);
    if (e > MODBUS_ENOBASE && e < MODBUS_ENOBASE + 0x20)
        publish(s, NAN, t0, HAL_FAULT); /* the device said no: not stale, failed */
    if (reconnect) {
        /* Back off before reconnecting: a device that accepts and then drops the connection
         * must not be answered with a storm of reconnects. */
        modbus_close(ctx);
        atomic_store(&b->connected, false);
        b->retry_ns = mb_now_ns() + (uint64_t)(b->cfg.reconnect_s * 1e9);
    }
    return false;
}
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

static int make_context(struct mb_bus *b, char *err, unsigned errlen)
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

int mb_bus_start(struct mb_bus *b, char *err, unsigned errlen)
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
    if (pthread_create(&b->thread, NULL, bus_thread, b) != 0) {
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

int mb_bus_start_lockstep(struct mb_bus *b, char *err, unsigned errlen)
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
