/* The loop's overrun policy, on an injected clock: a late cycle skips the deadlines already past
 * (no catch-up burst) and is counted; n overruns in a row, or one cycle k periods late, fault
 * the loop (latched, the loops disabled); 0 turns either rule off. And what the loop passes on of
 * a reading the device has not given (no data yet): NaN, never the backend's placeholder. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "check.h"
#include "hal_sim.h"
#include "params.h"
#include "runner.h"
#include "sim_fixture.h"
#include "units.h"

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
static double t_meas[MAX_TICKS], p_meas[MAX_TICKS], p_trim[MAX_TICKS];
static bool enabled[MAX_TICKS];

static void hook(void *user, const struct runner_record *rec)
{
    (void)user;
    modes[rec->tick] = rec->out.mode;
    t_meas[rec->tick] = rec->in.t_meas_n;
    p_meas[rec->tick] = rec->in.p_meas_pa;
    p_trim[rec->tick] = rec->out.p_trim_pa;
    enabled[rec->tick] = rec->in.enable;
}

/* The default line held at its speed, on the fake clock (the sensors stay as sampled at t = 0);
 * the caller destroys the sim. */
static struct hal_sim *make_sim(struct hal *h)
{
    fx_config(&cfg, NULL);
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 100.0, &pr);
    struct hal_sim *hs =
        fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n), h);
    h->clock = (struct hal_clock){&fc_ops, &clk};
    clk.now = 5 * PERIOD_NS;
    clk.k = 0;
    return hs;
}

/* Runs n ticks with the given work per tick; returns the runner's timing. */
static struct runner_timing run(int n, int fault_count, double fault_periods)
{
    struct hal h;
    struct hal_sim *hs = make_sim(&h);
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

/* A sensor that has given nothing for its first ticks, as a Modbus backend's signal before its
 * first answer: HAL_NO_DATA with a placeholder value of 0 (which a backend may well leave). */
struct late_sensor {
    struct hal_sensor inner;
    int reads, silent_reads;
};

static int late_read(void *be, struct hal_sample *out)
{
    struct late_sensor *l = be;
    l->inner.ops->read(l->inner.be, out);
    if (l->reads++ < l->silent_reads)
        *out = (struct hal_sample){.value = 0.0, .t_ns = 0, .status = HAL_NO_DATA};
    return 0;
}

static const struct hal_sensor_ops late_ops = {.read = late_read};

/* The loop waits for the load cell and the pressure (20 ticks), then starts: while it waited it
 * saw NaN, not 0, and it starts as from a fresh start, the tension trim at 0 (primed on the
 * 0 placeholder, its derivative kicked the trim by -23 psi on the first enabled tick). */
static void test_no_data_is_nan(void **st)
{
    (void)st;
    set_work(PERIOD_NS / 2);
    struct hal h;
    struct hal_sim *hs = make_sim(&h);
    static struct late_sensor lc, pc;
    lc = (struct late_sensor){.inner = h.load_cell, .silent_reads = 20};
    pc = (struct late_sensor){.inner = h.pressure, .silent_reads = 20};
    h.load_cell = (struct hal_sensor){&late_ops, &lc};
    h.pressure = (struct hal_sensor){&late_ops, &pc};
    struct runner r;
    struct runner_limits lim = {
        .max_age_load_cell_s = 100, .max_age_pressure_s = 100, .max_age_speed_s = 100};
    runner_init(&r, &h, &cfg.ctl, &lim, hook, NULL);
    for (int i = 0; i < 40; i++)
        assert_int_equal(runner_tick(&r), 0);
    for (int i = 0; i < 20; i++) {
        assert_true(isnan(t_meas[i]) && isnan(p_meas[i]));
        assert_false(enabled[i]);
    }
    assert_true(enabled[20]);
    assert_true(isfinite(t_meas[20]) && isfinite(p_meas[20]));
    print_message("first enabled tick: tension trim %.4f psi\n", p_trim[20] / PSI);
    assert_near_lt(p_trim[20], 0, 0.01 * PSI);
    hal_sim_destroy(hs);
}

/* The sim's delay stage, which models a CAN sensor's two ticks (its TPDO answers the SYNC of
 * one tick and is drained on the next, after the loop's read): the reading reaches the loop
 * that many ticks later with the value and the time the sensor gave, so the loop's age is the
 * stage's exactly. Out of range, or beside a poll, it is refused by name. */
static double age_t[8], age_p[8];
static void age_hook(void *user, const struct runner_record *rec)
{
    (void)user;
    if (rec->tick < 8) {
        age_t[rec->tick] = rec->in.t_age_s;
        age_p[rec->tick] = rec->in.p_age_s;
    }
}

static void test_delay_stage(void **st)
{
    (void)st;
    char err[256];
    fx_config(&cfg, NULL);
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 100.0, &pr);
    double p0 = fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n);
    struct hal_sim_config hc = cfg.hal;
    hc.delay_ticks[HAL_SIM_POLL_LOAD_CELL] = 2;
    hc.delay_ticks[HAL_SIM_POLL_PRESSURE] = 2;
    struct hal ha, hb;
    struct hal_sim *a = fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, p0, &ha);
    struct hal_sim *b =
        hal_sim_create(&cfg.plant, &pr, &hc, cfg.sim.x_start_m, p0, err, sizeof err);
    assert_non_null(b);
    hal_sim_bind(b, &hb);
    struct hal_sample ta[40], pa[40];
    int changes = 0;
    for (int k = 0; k < 40; k++) {
        struct hal_sample tb, pb;
        ha.load_cell.ops->read(ha.load_cell.be, &ta[k]);
        ha.pressure.ops->read(ha.pressure.be, &pa[k]);
        hb.load_cell.ops->read(hb.load_cell.be, &tb);
        hb.pressure.ops->read(hb.pressure.be, &pb);
        int j = k >= 2 ? k - 2 : 0;
        assert_true(tb.value == ta[j].value && tb.t_ns == ta[j].t_ns);
        assert_true(pb.value == pa[j].value && pb.t_ns == pa[j].t_ns);
        assert_int_equal(tb.status, HAL_OK);
        changes += k > 0 && (ta[k].value != ta[k - 1].value || pa[k].value != pa[k - 1].value);
        /* both plants under the same command */
        ha.valve.ops->write(ha.valve.be, 0.0);
        hb.valve.ops->write(hb.valve.be, 0.0);
        assert_int_equal(ha.clock.ops->wait_until(ha.clock.be, (uint64_t)(k + 1) * PERIOD_NS), 0);
        assert_int_equal(hb.clock.ops->wait_until(hb.clock.be, (uint64_t)(k + 1) * PERIOD_NS), 0);
    }
    assert_true(changes >= 20); /* the noise makes the readings differ tick to tick */
    hal_sim_destroy(a);
    hal_sim_destroy(b);
    /* the loop's age of a delayed reading: the two ticks, from the third tick on */
    b = hal_sim_create(&cfg.plant, &pr, &hc, cfg.sim.x_start_m, p0, err, sizeof err);
    assert_non_null(b);
    hal_sim_bind(b, &hb);
    struct runner r;
    struct runner_limits lim = {
        .max_age_load_cell_s = 0.1, .max_age_pressure_s = 0.05, .max_age_speed_s = 0.1};
    runner_init(&r, &hb, &cfg.ctl, &lim, age_hook, NULL);
    for (int k = 0; k < 8; k++)
        assert_int_equal(runner_tick(&r), 0);
    for (int k = 2; k < 8; k++) {
        assert_near_lt(age_t[k], 2e-3, 1e-12);
        assert_near_lt(age_p[k], 2e-3, 1e-12);
    }
    hal_sim_destroy(b);
    hc.delay_ticks[HAL_SIM_POLL_PRESSURE] = HAL_SIM_DELAY_MAX + 1;
    assert_null(hal_sim_create(&cfg.plant, &pr, &hc, cfg.sim.x_start_m, p0, err, sizeof err));
    assert_non_null(strstr(err, "delay of 9 ticks on signal 1 must be 0 .. 8"));
    hc.delay_ticks[HAL_SIM_POLL_PRESSURE] = 2;
    hc.poll_hz[HAL_SIM_POLL_PRESSURE] = 200.0;
    assert_null(hal_sim_create(&cfg.plant, &pr, &hc, cfg.sim.x_start_m, p0, err, sizeof err));
    assert_non_null(strstr(err, "and 0 with a poll"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_on_time),
        cmocka_unit_test(test_burst_skips_and_counts),
        cmocka_unit_test(test_consecutive_overruns_fault),
        cmocka_unit_test(test_one_cycle_too_late_faults),
        cmocka_unit_test(test_zero_turns_the_rules_off),
        cmocka_unit_test(test_no_data_is_nan),
        cmocka_unit_test(test_delay_stage),
    };
    return accum_run_tests(tests, NULL, NULL);
}
