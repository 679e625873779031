/* bench_modbus - Modbus TCP on loopback: the backend's poll rate against a bare libmodbus read
 * loop on the same machine and the same server, each for a few seconds; and what a loop tick
 * pays to read a published value. A benchmark: it prints figures (target: the backend at
 * 0.9x or more of the bare loop). */
#include <errno.h>
#include <math.h>
#include <modbus/modbus.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mb_slave.h"
#include "modbus_bus.h"

static double now_s(void)
{
    return (double)mb_now_ns() * 1e-9;
}

int main(void)
{
    char err[256];
    static struct mb_slave sl;
    memset(&sl, 0, sizeof sl);
    sl.tcp = 1;
    snprintf(sl.host, sizeof sl.host, "127.0.0.1");
    sl.port = 31502 + (int)(getpid() % 1000);
    if (mb_slave_start(&sl, err, sizeof err) != 0) {
        fprintf(stderr, "bench_modbus: %s\n", err);
        return 1;
    }
    const double dur = 3.0;
    /* The bare loop: one context, FC 3 for 2 registers, as fast as it goes. */
    modbus_t *ctx = modbus_new_tcp(sl.host, sl.port);
    modbus_set_response_timeout(ctx, 0, 20000);
    if (modbus_connect(ctx) != 0) {
        fprintf(stderr, "bench_modbus: connect: %s\n", modbus_strerror(errno));
        return 1;
    }
    uint16_t w[2];
    long n_bare = 0;
    double t0 = now_s();
    while (now_s() - t0 < dur)
        if (modbus_read_registers(ctx, 2, 2, w) == 2)
            n_bare++;
    double bare = n_bare / (now_s() - t0);
    modbus_close(ctx);
    modbus_free(ctx);
    /* The backend: one signal, unthrottled, through its I/O thread and seqlock. */
    static struct mb_bus bus;
    struct mb_bus_cfg cfg = {.type = MB_TCP,
                             .port = sl.port,
                             .response_timeout_s = 0.02,
                             .byte_timeout_s = 0.005,
                             .reconnect_s = 0.1};
    snprintf(cfg.host, sizeof cfg.host, "127.0.0.1");
    mb_bus_init(&bus, &cfg);
    static struct mb_signal s;
    struct regmap m = {.kind = REG_HOLDING,
                       .address = 2,
                       .dtype = DT_FLOAT32,
                       .order = ORD_ABCD,
                       .scale = 1,
                       .unit_si = 1,
                       .status_address = -1,
                       .heartbeat_address = -1};
    mb_signal_init(&s, "bench", &m, 1, 1e6, 1.0);
    if (mb_bus_add(&bus, &s, err, sizeof err) != 0 || mb_bus_start(&bus, err, sizeof err) != 0) {
        fprintf(stderr, "bench_modbus: %s\n", err);
        return 1;
    }
    struct timespec ts = {0, 200000000L};
    nanosleep(&ts, NULL);
    unsigned long r0 = atomic_load(&s.st.ok);
    t0 = now_s();
    /* Meanwhile the loop side reads the published value, and is timed. */
    long n_reads = 0;
    double read_s = 0.0;
    while (now_s() - t0 < dur) {
        struct hal_sample x;
        double a = now_s();
        for (int i = 0; i < 1000; i++)
            mb_signal_read(&s, &x);
        read_s += now_s() - a;
        n_reads += 1000;
        struct timespec pause = {0, 1000000L};
        nanosleep(&pause, NULL); /* a 1 kHz loop does other things between reads */
    }
    double backend = (double)(atomic_load(&s.st.ok) - r0) / (now_s() - t0);
    mb_bus_stop(&bus);
    mb_slave_stop(&sl);
    printf("bench_modbus: Modbus TCP on loopback, FC 3, 2 registers, %.0f s each\n", dur);
    printf("  bare libmodbus read loop     %8.0f reads/s\n", bare);
    printf(
        "  backend (I/O thread, seqlock) %7.0f reads/s   %.2fx the bare loop (target 0.9x): %s\n",
        backend, backend / bare, backend >= 0.9 * bare ? "met" : "MISSED");
    printf("  loop side: mb_signal_read    %8.1f ns per read (%ld reads)\n", read_s / n_reads * 1e9,
           n_reads);
    return 0; /* a measurement: the verdict is printed, not an exit status */
}
