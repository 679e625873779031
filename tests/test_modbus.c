/* The Modbus backend against a real libmodbus server on loopback (TCP) and over a linked
 * pseudo-terminal pair from socat (RTU): values of each type and order arrive with their
 * timestamps; each injected fault is detected, counted, and recovered from without a restart;
 * and the loop's read never waits on the bus, even while a slave stops answering.
 *
 * Timing: every wait is for a condition (a value published after a moment with a status, a
 * counter past a mark), capped at WAIT_CAP_MS, which only a hung thread reaches; no step is
 * judged after a fixed sleep. Two wall-clock margins remain, each with its measured worst case
 * where it is asserted: the loop's 10,000 reads while the slave is silent, and the lower bound
 * of the poll rate. The slaves listen on ports the kernel chooses (port 0), so runs beside
 * other suites on the same machine never share one.
 *
 * Replies libmodbus would never build (another unit id, protocol id 0x0100, an MBAP length 50
 * too long, another transaction id, the wrong function code or byte count, an exception, a
 * float of 3e38 bar) come from tests/mb_hostile.py, raw bytes on a socket: each is refused,
 * published as what it is and counted under its own name, never taken as the device's value. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <modbus/modbus.h>

#include "check.h"
#include "hal.h"
#include "hal_modbus.h"
#include "mb_slave.h"
#include "modbus_bus.h"
#include "params.h"
#include "units.h"

#define WAIT_CAP_MS 30000

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* Waits until *c > mark, at most WAIT_CAP_MS. 0, or -1 at the cap. */
static int wait_count(const atomic_ulong *c, unsigned long mark)
{
    uint64_t end = mb_now_ns() + (uint64_t)WAIT_CAP_MS * 1000000ULL;
    while (atomic_load(c) <= mark) {
        if (mb_now_ns() > end)
            return -1;
        sleep_ms(1);
    }
    return 0;
}

static struct regmap map(int addr, int dtype, int order, double unit_si)
{
    struct regmap m = {.kind = REG_HOLDING,
                       .address = addr,
                       .dtype = dtype,
                       .order = order,
                       .scale = 1.0,
                       .offset = 0.0,
                       .unit_si = unit_si,
                       .status_address = -1,
                       .heartbeat_address = -1};
    return m;
}

/* Waits until the signal has a value published after t_ns with the given status, at most
 * WAIT_CAP_MS. 0, or -1 at the cap. */
static int wait_for(const struct mb_signal *s, uint64_t after_ns, int status)
{
    uint64_t end = mb_now_ns() + (uint64_t)WAIT_CAP_MS * 1000000ULL;
    for (;;) {
        struct hal_sample x;
        mb_signal_read(s, &x);
        if (x.status == status && x.t_ns > after_ns)
            return 0;
        if (mb_now_ns() > end)
            return -1;
        sleep_ms(1);
    }
}

/* A free TCP port on loopback, for a peer that cannot be told to take port 0. */
static int free_port(void)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = 0};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    int port = -1;
    if (fd >= 0 && bind(fd, (struct sockaddr *)&a, sizeof a) == 0 &&
        getsockname(fd, (struct sockaddr *)&a, &len) == 0)
        port = ntohs(a.sin_port);
    if (fd >= 0)
        close(fd);
    return port;
}

static struct mb_bus_cfg tcp_cfg(int port)
{
    struct mb_bus_cfg c = {.type = MB_TCP,
                           .port = port,
                           .response_timeout_s = 0.02,
                           .byte_timeout_s = 0.005,
                           .reconnect_s = 0.05};
    snprintf(c.host, sizeof c.host, "127.0.0.1");
    return c;
}

static void test_tcp_values_and_faults(void **st)
{
    (void)st;
    char err[256];
    static struct mb_slave sl;
    memset(&sl, 0, sizeof sl);
    sl.tcp = 1;
    snprintf(sl.host, sizeof sl.host, "127.0.0.1");
    sl.port = 0;
    assert_int_equal(mb_slave_start(&sl, err, sizeof err), 0);
    /* A Keller-style float32 in bar, high word first, and a Laumas-style int32 with status. */
    struct regmap mp = map(2, DT_FLOAT32, ORD_ABCD, 1e5);
    struct regmap ml = map(7, DT_INT32, ORD_ABCD, 9.80665);
    ml.scale = 0.1;
    ml.status_address = 6;
    ml.status_bad = 0x0004;
    uint16_t w[2];
    regmap_encode(&mp, 53.78e5, w);
    mb_slave_set(&sl, 2, w, 2);
    regmap_encode(&ml, 528.8 * 9.80665, w);
    mb_slave_set(&sl, 7, w, 2);
    static struct mb_bus bus;
    struct mb_bus_cfg cfg = tcp_cfg(sl.port);
    mb_bus_init(&bus, &cfg);
    static struct mb_signal sp, sc;
    mb_signal_init(&sp, "pressure", &mp, 1, 200.0, 0.5);
    mb_signal_init(&sc, "load_cell", &ml, 1, 100.0, 0.5);
    assert_int_equal(mb_bus_add(&bus, &sp, err, sizeof err), 0);
    assert_int_equal(mb_bus_add(&bus, &sc, err, sizeof err), 0);
    assert_int_equal(mb_bus_start(&bus, err, sizeof err), 0);
    assert_int_equal(wait_for(&sp, 0, HAL_OK), 0);
    assert_int_equal(wait_for(&sc, 0, HAL_OK), 0);
    struct hal_sample x;
    mb_signal_read(&sp, &x);
    assert_near_lt(x.value, 53.78e5, 1.0); /* float32: ~7 digits */
    mb_signal_read(&sc, &x);
    assert_near_lt(x.value, 528.8 * 9.80665, 1e-6);

    /* The device flags its value bad. */
    uint16_t bad = 0x0004;
    mb_slave_set(&sl, 6, &bad, 1);
    uint64_t t = mb_now_ns();
    assert_int_equal(wait_for(&sc, t, HAL_BAD), 0);
    uint16_t good = 0;
    mb_slave_set(&sl, 6, &good, 1);
    assert_int_equal(wait_for(&sc, mb_now_ns(), HAL_OK), 0);

    /* Silent: timeouts counted, no new value (it goes stale), and the loop's read stays
     * immediate while the I/O thread waits out its timeouts. */
    unsigned long to0 = atomic_load(&bus.st.err[MBE_TIMEOUT]);
    mb_slave_fault(&sl, MBF_SILENT, 0);
    assert_int_equal(wait_count(&bus.st.err[MBE_TIMEOUT], to0 + 3), 0);
    /* The bus is silent now: a read that waited on it would take a response timeout (20 ms),
     * 200 s for the 10,000. Their bound, 1 s, is a margin for a loaded machine: the worst of 10
     * runs each with two cores kept busy was 20 us (normal build), 14.8 ms (ASan, -O0) and
     * 1.3 ms (TSan); of 40 more in the normal build, quiet and with one core busy, 21 us; of 5
     * more under TSan with one core busy, 5.0 ms. */
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int i = 0; i < 10000; i++)
        mb_signal_read(&sp, &x);
    clock_gettime(CLOCK_MONOTONIC, &b);
    double us = (double)(b.tv_sec - a.tv_sec) * 1e6 + (double)(b.tv_nsec - a.tv_nsec) * 1e-3;
    printf("# 10000 reads while the slave is silent: %.0f us in all\n", us);
    assert_below(us, 1e6);
    /* No value while it is silent (the I/O thread polls one request at a time, so none is in
     * flight once it has counted timeouts): the value only ages, and the loop judges it stale
     * past its max age. */
    struct hal_sample y;
    sleep_ms(100);
    mb_signal_read(&sp, &y);
    assert_true(y.t_ns == x.t_ns);
    assert_true(mb_now_ns() - y.t_ns >= 100000000ULL);
    mb_slave_fault(&sl, MBF_NONE, 0);
    assert_int_equal(wait_for(&sp, mb_now_ns(), HAL_OK), 0);

    /* An exception: published as a fault, counted, then recovered. */
    unsigned long ex0 = atomic_load(&bus.st.err[MBE_EXCEPTION]);
    mb_slave_fault(&sl, MBF_EXCEPTION, 0);
    assert_int_equal(wait_for(&sp, mb_now_ns(), HAL_FAULT), 0);
    assert_true(atomic_load(&bus.st.err[MBE_EXCEPTION]) > ex0);
    mb_slave_fault(&sl, MBF_NONE, 0);
    assert_int_equal(wait_for(&sp, mb_now_ns(), HAL_OK), 0);

    /* Late answers (60 ms, past the 20 ms response timeout): timeouts, then fine again. */
    to0 = atomic_load(&bus.st.err[MBE_TIMEOUT]);
    mb_slave_fault(&sl, MBF_LATE, 60);
    assert_int_equal(wait_count(&bus.st.err[MBE_TIMEOUT], to0), 0);
    mb_slave_fault(&sl, MBF_NONE, 0);
    assert_int_equal(wait_for(&sp, mb_now_ns(), HAL_OK), 0);

    /* The connection dropped: an I/O error, a reconnect, values again without a restart. */
    unsigned long io0 = atomic_load(&bus.st.err[MBE_IO]);
    mb_slave_fault(&sl, MBF_DROP, 0);
    assert_int_equal(wait_count(&bus.st.err[MBE_IO], io0), 0);
    mb_slave_fault(&sl, MBF_NONE, 0);
    assert_int_equal(wait_for(&sp, mb_now_ns(), HAL_OK), 0);
    printf("# last error: %s\n", modbus_strerror(atomic_load(&bus.st.last_errno)));
    printf("# reads %lu, ok %lu, timeouts %lu, exceptions %lu, io errors %lu, reconnects %lu\n",
           atomic_load(&bus.st.reads), atomic_load(&bus.st.ok),
           atomic_load(&bus.st.err[MBE_TIMEOUT]), atomic_load(&bus.st.err[MBE_EXCEPTION]),
           atomic_load(&bus.st.err[MBE_IO]), atomic_load(&bus.st.reconnects));
    mb_bus_stop(&bus);
    mb_slave_stop(&sl);
}

static void test_tcp_all_types_and_orders(void **st)
{
    (void)st;
    char err[256];
    static struct mb_slave sl;
    memset(&sl, 0, sizeof sl);
    sl.tcp = 1;
    snprintf(sl.host, sizeof sl.host, "127.0.0.1");
    sl.port = 0;
    assert_int_equal(mb_slave_start(&sl, err, sizeof err), 0);
    static struct mb_bus bus;
    struct mb_bus_cfg cfg = tcp_cfg(sl.port);
    mb_bus_init(&bus, &cfg);
    static struct mb_signal sig[DT_COUNT * ORD_COUNT];
    const double val[DT_COUNT] = {-1234, 54321, -123456789, 3000000000.0, 2.5};
    int k = 0;
    for (int dt = 0; dt < DT_COUNT; dt++) {
        for (int o = 0; o < ORD_COUNT; o++, k++) {
            struct regmap m = map(10 + 2 * k, dt, o, 1.0);
            uint16_t w[2];
            regmap_encode(&m, val[dt], w);
            mb_slave_set(&sl, m.address, w, regmap_words(&m));
            char name[32];
            snprintf(name, sizeof name, "%s-%s", regmap_dtype_name(dt), regmap_order_name(o));
            mb_signal_init(&sig[k], name, &m, 1, 50.0, 0.5);
            assert_int_equal(mb_bus_add(&bus, &sig[k], err, sizeof err),
                             k < MB_MAX_SIGNALS ? 0 : -1);
            if (k >= MB_MAX_SIGNALS)
                break;
        }
    }
    assert_int_equal(mb_bus_start(&bus, err, sizeof err), 0);
    /* A healthy bus polls at the configured rates: 16 signals at 50 Hz. Never faster, whatever
     * the machine: a signal's polls are a period apart on its schedule, and one behind skips
     * forward, so those that start within T number at most 50 T + 2 (deterministic). Not much
     * slower on a healthy bus: at least 30 % of the rate, a margin for a loaded machine (each
     * poll is a loopback round trip, and a stalled I/O thread skips forward). The worst of 10
     * runs each, with two cores kept busy: 95 % of the rate (normal build), 87 % (ASan), 78 %
     * (TSan); 99 % with one busy, 100 % quiet. The bound allows three times the worst shortfall. */
    assert_int_equal(wait_for(bus.sig[bus.n_sig - 1], 0, HAL_OK), 0);
    uint64_t t0 = mb_now_ns();
    unsigned long r0 = atomic_load(&bus.st.reads);
    sleep_ms(1000);
    unsigned long r1 = atomic_load(&bus.st.reads);
    double t_s = (double)(mb_now_ns() - t0) * 1e-9;
    double want_reads = bus.n_sig * 50.0 * t_s;
    printf("# %d signals at 50 Hz: %lu reads in %.3f s (%.0f at the rate, %.0f %%)\n", bus.n_sig,
           r1 - r0, t_s, want_reads, 100.0 * (double)(r1 - r0) / want_reads);
    assert_at_most((double)(r1 - r0), want_reads + 2.0 * bus.n_sig);
    assert_at_least((double)(r1 - r0), 0.3 * want_reads);
    for (int i = 0; i < bus.n_sig; i++) {
        assert_int_equal(wait_for(bus.sig[i], 0, HAL_OK), 0);
        struct hal_sample x;
        mb_signal_read(bus.sig[i], &x);
        double want = val[bus.sig[i]->map.dtype];
        if (fabs(x.value - want) > 1e-6 * fabs(want))
            fail_msg("%s: %g, want %g", bus.sig[i]->name, x.value, want);
    }
    mb_bus_stop(&bus);
    mb_slave_stop(&sl);
}

/* The reply checks on their own, byte patterns worked out by hand: a read of 2 holding
 * registers (FC 3) from unit 1, transaction 0x1234. */
static void test_reply_check(void **st)
{
    (void)st;
    struct mb_read_req q = {.type = MB_TCP, .tid = 0x1234, .unit = 1, .function = 3, .count = 2};
    const uint8_t good[13] = {0x12, 0x34, 0, 0, 0, 7, 1, 3, 4, 0x42, 0x57, 0x1E, 0xB8};
    uint8_t r[16];
    uint16_t w[2];
    int exc = 0;
    assert_int_equal(mb_reply_check(&q, good, 13, w, &exc), MBE_NONE);
    assert_int_equal(w[0], 0x4257);
    assert_int_equal(w[1], 0x1EB8);
    static const struct {
        int at;
        uint8_t byte;
        int want;
    } one[] = {
        {1, 0x35, MBE_BAD_TID},      {2, 0x01, MBE_BAD_PROTOCOL}, /* 0x0100: libmodbus takes it */
        {3, 0x01, MBE_BAD_PROTOCOL}, {5, 57, MBE_BAD_LENGTH},     /* the length 50 too long */
        {5, 6, MBE_BAD_LENGTH},      {6, 2, MBE_BAD_UNIT},        /* a gateway's other device */
        {6, 0, MBE_BAD_UNIT},        {7, 4, MBE_BAD_FUNCTION},    /* FC 4 for FC 3 */
        {7, 0x84, MBE_BAD_FUNCTION}, {8, 2, MBE_BAD_BYTE_COUNT},
    };
    for (size_t i = 0; i < sizeof one / sizeof one[0]; i++) {
        memcpy(r, good, sizeof good);
        r[one[i].at] = one[i].byte;
        int e = mb_reply_check(&q, r, 13, w, &exc);
        if (e != one[i].want)
            fail_msg("byte %d = 0x%02x: %s, want %s", one[i].at, one[i].byte, mb_err_name(e),
                     mb_err_name(one[i].want));
    }
    /* A byte count of 6 with 6 data bytes, the MBAP length agreeing: not what was asked. */
    const uint8_t longer[15] = {0x12, 0x34, 0, 0, 0, 9, 1, 3, 6, 0x42, 0x57, 0x1E, 0xB8, 0, 0};
    assert_int_equal(mb_reply_check(&q, longer, 15, w, &exc), MBE_BAD_BYTE_COUNT);
    /* An exception, its code kept; one for another function code is a bad function. */
    const uint8_t ex[9] = {0x12, 0x34, 0, 0, 0, 3, 1, 0x83, 2};
    assert_int_equal(mb_reply_check(&q, ex, 9, w, &exc), MBE_EXCEPTION);
    assert_int_equal(exc, 2);
    q.function = 4;
    assert_int_equal(mb_reply_check(&q, ex, 9, w, &exc), MBE_BAD_FUNCTION);
    /* RTU: the address, the PDU and the CRC (checked by libmodbus before this). */
    struct mb_read_req qr = {.type = MB_RTU, .unit = 5, .function = 3, .count = 1};
    const uint8_t rtu[7] = {5, 3, 2, 0x00, 0x2A, 0xAA, 0xBB};
    assert_int_equal(mb_reply_check(&qr, rtu, 7, w, &exc), MBE_NONE);
    assert_int_equal(w[0], 42);
    memcpy(r, rtu, sizeof rtu);
    r[0] = 6;
    assert_int_equal(mb_reply_check(&qr, r, 7, w, &exc), MBE_BAD_UNIT);
    r[0] = 5;
    r[2] = 4;
    assert_int_equal(mb_reply_check(&qr, r, 7, w, &exc), MBE_BAD_BYTE_COUNT);
}

/* tests/mb_hostile.py with one defect, on a port it names; its output is read until it does. */
static pid_t hostile_start(const char *defect, int *port)
{
    int fd[2];
    if (pipe(fd) != 0)
        return -1;
    pid_t pid = fork();
    if (pid == 0) {
        dup2(fd[1], 1);
        close(fd[0]);
        close(fd[1]);
        /* bounded by itself too: 2000 requests or 20 s, if this process is killed first */
        execl("/usr/bin/python3", "python3", MB_HOSTILE, defect, "--requests", "2000", "--seconds",
              "20", (char *)NULL);
        _exit(127);
    }
    close(fd[1]);
    char line[64] = "";
    size_t n = 0;
    struct pollfd p = {.fd = fd[0], .events = POLLIN};
    uint64_t end = mb_now_ns() + 10000000000ULL;
    while (n < sizeof line - 1 && !memchr(line, '\n', n) && mb_now_ns() < end) {
        if (poll(&p, 1, 100) <= 0)
            continue;
        ssize_t r = read(fd[0], line + n, sizeof line - 1 - n);
        if (r <= 0)
            break;
        n += (size_t)r;
        line[n] = '\0';
    }
    close(fd[0]);
    if (sscanf(line, "port %d", port) != 1) {
        kill(pid, SIGTERM);
        waitpid(pid, NULL, 0);
        return -1;
    }
    return pid;
}

/* Each defect against the backend's bus: refused, published as what it is (a fault, or for a
 * reply to another transaction nothing, so the value goes stale), counted under its own name
 * and under no other, and never a good value. The Keller map of a pressure in bar, with the
 * default plausible range of the pressure (-100 .. 20000 psi). */
static void test_hostile_replies(void **st)
{
    (void)st;
    static const struct {
        const char *defect;
        int err;    /* enum mb_err counted */
        int status; /* published */
        int code;   /* exception code counted */
    } cases[] = {
        {"none", MBE_NONE, HAL_OK, 0},
        {"unit", MBE_BAD_UNIT, HAL_FAULT, 0},
        {"protocol", MBE_BAD_PROTOCOL, HAL_FAULT, 0},
        {"length", MBE_BAD_LENGTH, HAL_FAULT, 0},
        {"tid", MBE_BAD_TID, HAL_NO_DATA, 0},
        {"function", MBE_BAD_FUNCTION, HAL_FAULT, 0},
        {"bytecount", MBE_BAD_BYTE_COUNT, HAL_FAULT, 0},
        {"exception:4", MBE_EXCEPTION, HAL_FAULT, 4},
        {"exception:200", MBE_EXCEPTION, HAL_FAULT, 0},
        {"float3e38", MBE_OUT_OF_RANGE, HAL_BAD, 0},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        char err[256];
        int port = 0;
        pid_t pid = hostile_start(cases[c].defect, &port);
        if (pid < 0)
            fail_msg("%s: mb_hostile.py named no port", cases[c].defect);
        static struct mb_bus bus;
        struct mb_bus_cfg cfg = tcp_cfg(port);
        cfg.response_timeout_s = 0.2; /* python answers slower than C */
        mb_bus_init(&bus, &cfg);
        static struct mb_signal s;
        struct regmap m = map(2, DT_FLOAT32, ORD_ABCD, 1e5);
        m.range = true;
        m.min_si = -100 * PSI;
        m.max_si = 20000 * PSI;
        mb_signal_init(&s, "pressure", &m, 1, 200.0, 0.5);
        assert_int_equal(mb_bus_add(&bus, &s, err, sizeof err), 0);
        assert_int_equal(mb_bus_start(&bus, err, sizeof err), 0);
        /* Three of them counted, or for the healthy server three good replies. */
        const atomic_ulong *mark = cases[c].err ? &bus.st.err[cases[c].err] : &bus.st.ok;
        int waited = wait_count(mark, 2);
        mb_bus_stop(&bus);
        kill(pid, SIGTERM);
        waitpid(pid, NULL, 0);
        if (waited != 0)
            fail_msg("%s: no %s counted", cases[c].defect,
                     cases[c].err ? mb_err_counter_name(cases[c].err) : "good reply");
        struct hal_sample x;
        int e, code;
        mb_signal_read_err(&s, &x, &e, &code);
        char counts[1024];
        mb_stats_format(&bus.st, counts, sizeof counts);
        printf("# %-13s -> %s, %s: %s\n", cases[c].defect, hal_status_name(x.status),
               mb_err_name(e), counts);
        if (x.status != cases[c].status)
            fail_msg("%s: published %s, want %s", cases[c].defect, hal_status_name(x.status),
                     hal_status_name(cases[c].status));
        if (cases[c].status == HAL_OK) {
            assert_near_lt(x.value, 53.78e5, 1.0);
        } else {
            assert_true(isnan(x.value));
            if (cases[c].status != HAL_NO_DATA)
                assert_int_equal(e, cases[c].err);
        }
        /* Counted under its own name, and under no other. */
        for (int k = MBE_NONE + 1; k < MBE_COUNT; k++) {
            unsigned long n = atomic_load(&bus.st.err[k]);
            if (k != cases[c].err && n != 0)
                fail_msg("%s: also counted as %s (%lu)", cases[c].defect, mb_err_counter_name(k),
                         n);
        }
        if (cases[c].err == MBE_EXCEPTION) {
            assert_int_equal(code, cases[c].code ? cases[c].code : 200);
            assert_true(atomic_load(&bus.st.exception_code[cases[c].code]) >= 3);
        }
        /* A reply that is not the device's never counts as a good one; a value out of its
         * plausible range comes in a good reply, and is refused after. */
        if (cases[c].err != MBE_NONE && cases[c].err != MBE_OUT_OF_RANGE)
            assert_int_equal(atomic_load(&bus.st.ok), 0);
    }
}

/* The plausible range of a signal, from its configuration: refused out of order, naming both
 * keys; and in the map the backend decodes with, 3e38 bar out of it (counted as such), the
 * bounds themselves in it. */
static void test_plausible_range(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512] = "";
    config_defaults(&c);
    assert_int_equal(param_set_assignment(&c, "modbus.pressure.enabled=on", err, sizeof err), 0);
    assert_int_equal(param_set_assignment(&c, "modbus.pressure.min=2000 psi", err, sizeof err), 0);
    assert_int_equal(param_set_assignment(&c, "modbus.pressure.max=100 psi", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), -1);
    printf("# %s\n", err);
    assert_non_null(strstr(err, "modbus.pressure.min 2000 psi must be below modbus.pressure.max "
                                "100 psi"));
    config_defaults(&c);
    assert_int_equal(param_set_assignment(&c, "modbus.pressure.enabled=on", err, sizeof err), 0);
    assert_int_equal(param_set_assignment(&c, "modbus.pressure.device=keller-30x", err, sizeof err),
                     0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    struct regmap m;
    hal_modbus_regmap(&c.mb.sig[MBS_PRESSURE], &m);
    assert_true(m.range);
    static struct mb_signal s;
    mb_signal_init(&s, "pressure", &m, 1, 100.0, 1.0);
    uint16_t w[2];
    double v;
    int e;
    const uint16_t big[2] = {0x7EE1, 0xBBF1}; /* 1.5e38 (bar), 2.2e39 psi */
    assert_int_equal(mb_signal_decode(&s, big, 0, 0, 0, &v, &e), HAL_BAD);
    assert_int_equal(e, MBE_OUT_OF_RANGE);
    assert_true(isnan(v));
    assert_int_equal(atomic_load(&s.st.err[MBE_OUT_OF_RANGE]), 1);
    assert_int_equal(atomic_load(&s.st.err[MBE_NOT_A_NUMBER]), 0);
    /* 20000 psi and -100 psi, as the device sends them in bar: in range. */
    regmap_encode(&m, 20000 * PSI * (1 - 1e-7), w);
    assert_int_equal(mb_signal_decode(&s, w, 0, 0, 0, &v, &e), HAL_OK);
    regmap_encode(&m, -100 * PSI * (1 - 1e-7), w);
    assert_int_equal(mb_signal_decode(&s, w, 0, 0, 0, &v, &e), HAL_OK);
    regmap_encode(&m, 20001 * PSI, w);
    assert_int_equal(mb_signal_decode(&s, w, 0, 0, 0, &v, &e), HAL_BAD);
    assert_int_equal(e, MBE_OUT_OF_RANGE);
}

/* RTU over a pseudo-terminal pair that socat links. */
static pid_t socat_pid;

static int start_socat(const char *a, const char *b)
{
    unlink(a);
    unlink(b);
    socat_pid = fork();
    if (socat_pid == 0) {
        char l1[160], l2[160];
        snprintf(l1, sizeof l1, "pty,raw,echo=0,link=%s", a);
        snprintf(l2, sizeof l2, "pty,raw,echo=0,link=%s", b);
        execlp("socat", "socat", l1, l2, (char *)NULL);
        _exit(127);
    }
    struct stat s1, s2;
    for (int i = 0; i < 300; i++) {
        if (stat(a, &s1) == 0 && stat(b, &s2) == 0)
            return 0;
        sleep_ms(10);
    }
    return -1;
}

static void test_rtu_over_socat(void **st)
{
    (void)st;
    char a[64], b[64], err[256];
    snprintf(a, sizeof a, "/tmp/accum-rtu-a-%d", (int)getpid());
    snprintf(b, sizeof b, "/tmp/accum-rtu-b-%d", (int)getpid());
    if (start_socat(a, b) != 0)
        fail_msg("socat did not make the pseudo-terminal pair (is socat installed?)");
    static struct mb_slave sl;
    memset(&sl, 0, sizeof sl);
    sl.tcp = 0;
    snprintf(sl.device, sizeof sl.device, "%s", a);
    sl.baud = 115200;
    sl.unit_id = 5;
    assert_int_equal(mb_slave_start(&sl, err, sizeof err), 0);
    struct regmap m = map(4, DT_FLOAT32, ORD_CDAB, 1.0);
    uint16_t w[2];
    regmap_encode(&m, 42.75, w);
    mb_slave_set(&sl, 4, w, 2);
    static struct mb_bus bus;
    struct mb_bus_cfg cfg = {.type = MB_RTU,
                             .baud = 115200,
                             .parity = 'N',
                             .data_bits = 8,
                             .stop_bits = 1,
                             .response_timeout_s = 0.05,
                             .byte_timeout_s = 0.01,
                             .reconnect_s = 0.05};
    snprintf(cfg.device, sizeof cfg.device, "%s", b);
    mb_bus_init(&bus, &cfg);
    static struct mb_signal s;
    mb_signal_init(&s, "rtu", &m, 5, 50.0, 0.5);
    assert_int_equal(mb_bus_add(&bus, &s, err, sizeof err), 0);
    assert_int_equal(mb_bus_start(&bus, err, sizeof err), 0);
    assert_int_equal(wait_for(&s, 0, HAL_OK), 0);
    struct hal_sample x;
    mb_signal_read(&s, &x);
    assert_near_lt(x.value, 42.75, 1e-6);
    /* A corrupt frame: counted as a CRC error, under that name (the frame is whole: its byte
     * count says 2 and 2 came), then recovered. */
    unsigned long e0 = atomic_load(&bus.st.err[MBE_CRC]);
    mb_slave_fault(&sl, MBF_BAD_CRC, 0);
    int waited = wait_count(&bus.st.err[MBE_CRC], e0);
    char counts[1024];
    mb_stats_format(&bus.st, counts, sizeof counts);
    printf("# RTU, corrupt replies: %s\n", counts);
    assert_int_equal(waited, 0);
    assert_int_equal(atomic_load(&bus.st.err[MBE_EXCEPTION]), 0);
    mb_slave_fault(&sl, MBF_NONE, 0);
    assert_int_equal(wait_for(&s, mb_now_ns(), HAL_OK), 0);
    mb_bus_stop(&bus);
    mb_slave_stop(&sl);
    kill(socat_pid, SIGTERM);
    waitpid(socat_pid, NULL, 0);
    unlink(a);
    unlink(b);
}

/* A peer not written here: python3-pymodbus as the slave. */
static void test_against_pymodbus(void **st)
{
    (void)st;
    char err[256], port_s[16];
    int port = free_port();
    assert_true(port > 0);
    snprintf(port_s, sizeof port_s, "%d", port);
    pid_t pid = fork();
    if (pid == 0) {
        execl("/usr/bin/python3", "python3", PYMODBUS_SLAVE, port_s, (char *)NULL);
        _exit(127);
    }
    static struct mb_bus bus;
    struct mb_bus_cfg cfg = tcp_cfg(port);
    cfg.response_timeout_s = 0.2; /* python answers slower than C */
    mb_bus_init(&bus, &cfg);
    static struct mb_signal f, i32, i16;
    struct regmap mf = map(2, DT_FLOAT32, ORD_ABCD, 1.0);
    struct regmap mi = map(10, DT_INT32, ORD_CDAB, 1.0);
    struct regmap ms = map(20, DT_INT16, ORD_ABCD, 1.0);
    ms.kind = REG_INPUT;
    mb_signal_init(&f, "py-float", &mf, 1, 20.0, 1.0);
    mb_signal_init(&i32, "py-int32", &mi, 1, 20.0, 1.0);
    mb_signal_init(&i16, "py-int16-input", &ms, 1, 20.0, 1.0);
    assert_int_equal(mb_bus_add(&bus, &f, err, sizeof err), 0);
    assert_int_equal(mb_bus_add(&bus, &i32, err, sizeof err), 0);
    assert_int_equal(mb_bus_add(&bus, &i16, err, sizeof err), 0);
    assert_int_equal(mb_bus_start(&bus, err, sizeof err), 0);
    /* pymodbus takes a moment to start listening: the bus keeps reconnecting meanwhile. */
    int ok = wait_for(&f, 0, HAL_OK) == 0 && wait_for(&i32, 0, HAL_OK) == 0 &&
             wait_for(&i16, 0, HAL_OK) == 0;
    struct hal_sample a, b, c;
    mb_signal_read(&f, &a);
    mb_signal_read(&i32, &b);
    mb_signal_read(&i16, &c);
    mb_bus_stop(&bus);
    kill(pid, SIGTERM);
    waitpid(pid, NULL, 0);
    if (!ok)
        fail_msg("no values from the pymodbus slave (is python3-pymodbus installed for "
                 "/usr/bin/python3?)");
    printf("# from pymodbus: float32 %g, int32 %g, int16 (input) %g\n", a.value, b.value, c.value);
    assert_true(a.value == 1.5);
    assert_true(b.value == -123456.0);
    assert_true(c.value == -42.0);
}

int main(void)
{
    signal(SIGPIPE, SIG_IGN);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tcp_values_and_faults),
        cmocka_unit_test(test_tcp_all_types_and_orders),
        cmocka_unit_test(test_reply_check),
        cmocka_unit_test(test_hostile_replies),
        cmocka_unit_test(test_plausible_range),
        cmocka_unit_test(test_rtu_over_socat),
        cmocka_unit_test(test_against_pymodbus),
    };
    return accum_run_tests(tests, NULL, NULL);
}
