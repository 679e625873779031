/* bench_can - the CAN valve backend's per-tick cost without a bus: the CiA 408 master against
 * the valve simulator, frames handed across in memory, 1 kHz of synthetic time, SYNC on. It
 * times the master's step (receive TPDO and heartbeats, judge timeouts, build SYNC + RPDO +
 * heartbeat) once the valve is up; the socket calls are timed on a real kernel stack by the
 * qemu_can test (can_vm_test prints them). A benchmark: it prints figures. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "cia408.h"
#include "hal_clock.h"

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

int main(void)
{
    enum { TICKS = 200000 };
    const uint64_t dt_ns = 1000000ULL;
    struct c408_master_cfg cfg = {.node = 5,
                                  .own_node = 1,
                                  .producer_hb_ms = 20,
                                  .own_hb_ms = 20,
                                  .consumer_hb_ms = 100,
                                  .valve_hb_timeout_ms = 60,
                                  .control_mode = 1,
                                  .step_timeout_s = 0.1,
                                  .sync = true};
    static struct c408_master m;
    static struct c408_valve v;
    static uint64_t cost[TICKS];
    c408_master_init(&m, &cfg, 0);
    c408_valve_init(&v, cfg.node);
    struct co_frame to_valve[16], to_master[16];
    int n_to_valve = 0, n_to_master = 0;
    uint64_t t = 0;
    long up_tick = -1, n = 0, frames_out = 0;
    for (long k = 0; n < TICKS && k < 10L * TICKS; k++, t += dt_ns) {
        n_to_master = c408_valve_step(&v, t, 1e-3, to_valve, n_to_valve, to_master, 16);
        m.setpoint = 0.3 * ((k / 500) % 2 ? 1.0 : -1.0);
        uint64_t a = hal_mono_ns();
        n_to_valve = c408_master_step(&m, t, to_master, n_to_master, to_valve, 16);
        uint64_t b = hal_mono_ns();
        if (m.phase == C408_FAULT) {
            fprintf(stderr, "bench_can: the master faulted: %s\n", c408_fault_name(m.fault));
            return 1;
        }
        if (m.phase == C408_RUN) {
            if (up_tick < 0)
                up_tick = k;
            cost[n++] = b - a;
            frames_out += n_to_valve;
        }
    }
    if (n < TICKS) {
        fprintf(stderr, "bench_can: the valve never came up\n");
        return 1;
    }
    double sum = 0.0;
    for (long i = 0; i < n; i++)
        sum += (double)cost[i];
    qsort(cost, (size_t)n, sizeof cost[0], cmp_u64);
    printf("CAN valve master, in memory (no socket), SYNC + RPDO every 1 ms tick:\n");
    printf("  bring-up to RUN         %ld ticks (%.0f ms synthetic)\n", up_tick, up_tick * 1.0);
    printf("  ticks timed             %ld (in RUN), %.2f frames out per tick\n", n,
           (double)frames_out / (double)n);
    printf("  master step per tick    mean %.0f ns, median %llu ns, p99 %llu ns, max %llu ns\n",
           sum / (double)n, (unsigned long long)cost[n / 2],
           (unsigned long long)cost[(long)(0.99 * (double)n)], (unsigned long long)cost[n - 1]);
    printf("  (clock_gettime's own cost is inside each figure)\n");
    return 0;
}
