/* The loop's overrun policy, on an injected clock: a late cycle skips the deadlines already past
 * (no catch-up burst) and is counted; n overruns in a row, or one cycle k periods late, fault
 * the loop (latched, the loops disabled); 0 turns either rule off. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <string.h>

#include "hal_sim.h"
#include "params.h"
#include "runner.h"

#define PERIOD_NS 1000000ULL /* sim.tick, 1 ms */
#define MAX_TICKS 4000

/* A clock whose cycles take what the test says: wait_until() returns at the deadline (or at
 * once if it has passed), then the cycle's work takes work_ns[k]. */
struct fake_clock {
    uint64_t now;
    uint64_t work_ns[MAX_TICKS];
    uint64_t deadline[MAX_TICKS];
    int k;
};

static uint64_t fc_now(void *be)
{
    return ((struct fake_clock *)be)->now;
}

static int fc_wait(void *be, uint64_t d)
{
    struct fake_clock *c = be;
    if (c->now < d)
        c->now = d;
    c->deadline[c->k] = d;
    c->now += c->work_ns[c->k];
    c->k++;
    return 0;
}

static const struct hal_clock_ops fc_ops = {.now_ns = fc_now, .wait_until = fc_wait};

static struct accum_config cfg;
static struct fake_clock clk;
static int modes[MAX_TICKS];

static void hook(void *user, const struct runner_record *rec)
{
    (void)user;
    modes[rec->tick] = rec->out.mode;
}

/* Runs n ticks with the given work per tick; returns the runner's timing. */
static struct runner_timing run(int n, int fault_count, double fault_periods)
{
    char err[256];
    config_defaults(&cfg);
    assert_int_equal(config_finalize(&cfg, err, sizeof err), 0);
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 100.0, &pr);
    double p0 = (cfg.plant.m_c_kg * cfg.plant.g_mps2 + cfg.plant.n_spans * cfg.ctl.t_ref_n) /
                cfg.plant.a_cyl_m2;
    struct hal_sim *hs =
        hal_sim_create(&cfg.plant, &pr, &cfg.hal, cfg.sim.x_start_m, p0, err, sizeof err);
    assert_non_null(hs);
    struct hal h;
    hal_sim_bind(hs, &h);
    h.clock = (struct hal_clock){&fc_ops, &clk}; /* the sensors stay as sampled at t = 0 */
    clk.now = 5 * PERIOD_NS;
    clk.k = 0;
    struct runner r;
    struct runner_limits lim = {.max_age_load_cell_s = 100,
                                .max_age_pressure_s = 100,
                                .max_age_speed_s = 100,
                                .overrun_fault_count = fault_count,
                                .overrun_fault_periods = fault_periods};
    runner_init(&r, &h, &cfg.ctl, &lim, hook, NULL);
    for (int i = 0; i < n; i++)
        assert_int_equal(runner_tick(&r), 0);
    hal_sim_destroy(hs);
    return r.timing;
}

static void set_work(uint64_t normal_ns)
{
    for (int i = 0; i < MAX_TICKS; i++)
        clk.work_ns[i] = normal_ns;
}

static void test_on_time(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    struct runner_timing t = run(1000, 5, 10);
    assert_int_equal(t.overruns, 0);
    assert_false(t.fault);
    for (int i = 1; i < 1000; i++)
        assert_true(clk.deadline[i] - clk.deadline[i - 1] == PERIOD_NS);
}

static void test_burst_skips_and_counts(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    /* Three cycles in a row take 2.5 periods each. */
    for (int i = 100; i < 103; i++)
        clk.work_ns[i] = 5 * PERIOD_NS / 2;
    struct runner_timing t = run(300, 5, 10);
    assert_int_equal(t.overruns, 3);
    /* Late by 1.5, 2 and 1.5 periods: 1 + 2 + 1 deadlines skipped. */
    assert_int_equal(t.skipped, 4);
    assert_false(t.fault);
    assert_int_equal(t.consecutive, 0);
    assert_true(t.max_late_ns == 2 * PERIOD_NS);
    /* No catch-up burst: after the late cycles the deadlines are one period apart again, on
     * the grid the loop started on, and none lies far in the past when it is waited for. */
    for (int i = 104; i < 300; i++)
        assert_true(clk.deadline[i] - clk.deadline[i - 1] == PERIOD_NS);
    for (int i = 1; i < 300; i++)
        assert_true((clk.deadline[i] - clk.deadline[0]) % PERIOD_NS == 0);
    /* And the loops ran on: no fault, so no tick disabled after the start. */
    assert_int_not_equal(modes[299], CTL_MODE_OFF);
}

static void test_consecutive_overruns_fault(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    for (int i = 100; i < 110; i++)
        clk.work_ns[i] = 3 * PERIOD_NS / 2;
    struct runner_timing t = run(200, 5, 10);
    assert_true(t.fault);
    assert_string_equal(t.fault_reason, "consecutive overruns");
    assert_int_equal(t.overruns, 10);
    /* Latched: the loops stay disabled after the burst is over. */
    assert_int_equal(modes[199], CTL_MODE_OFF);
    assert_int_not_equal(modes[99], CTL_MODE_OFF);
}

static void test_one_cycle_too_late_faults(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    clk.work_ns[100] = 12 * PERIOD_NS;
    struct runner_timing t = run(200, 5, 10);
    assert_true(t.fault);
    assert_string_equal(t.fault_reason, "cycle too late");
    assert_int_equal(t.overruns, 1);
    assert_int_equal(modes[199], CTL_MODE_OFF);
}

static void test_zero_turns_the_rules_off(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    for (int i = 100; i < 130; i++)
        clk.work_ns[i] = 20 * PERIOD_NS;
    struct runner_timing t = run(200, 0, 0);
    assert_false(t.fault);
    assert_int_equal(t.overruns, 30);
    assert_int_not_equal(modes[199], CTL_MODE_OFF);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_on_time),
        cmocka_unit_test(test_burst_skips_and_counts),
        cmocka_unit_test(test_consecutive_overruns_fault),
        cmocka_unit_test(test_one_cycle_too_late_faults),
        cmocka_unit_test(test_zero_turns_the_rules_off),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
