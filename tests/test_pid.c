/* PID: anti-windup, bumpless enable, derivative on measurement, output and rate limits. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "check.h"
#include "pid.h"

static struct pid_coef base(void)
{
    struct pid_coef c = {.kp = 1.0,
                         .ki = 10.0,
                         .kd = 0.0,
                         .d_filter_s = 0.0,
                         .out_min = -1.0,
                         .out_max = 1.0,
                         .rate_max = 0.0,
                         .t_track_s = 0.01};
    return c;
}

/* A first-order plant y' = (u - y)/tau driven by the PID. */
static double plant_step(double y, double u, double dt)
{
    return y + dt * (u - y) / 0.05;
}

static void test_output_limits_and_flag(void **st)
{
    (void)st;
    struct pid_coef c = base();
    struct pid_state s;
    pid_reset(&s);
    double u = pid_step(&c, &s, 0.001, 0.0, 0.0, 0.0, true, 0.0);
    assert_false(s.saturated);
    u = pid_step(&c, &s, 0.001, 100.0, 0.0, 0.0, true, 0.0);
    assert_true(u == 1.0);
    assert_true(s.saturated);
    u = pid_step(&c, &s, 0.001, -100.0, 0.0, 0.0, true, 0.0);
    assert_true(u == -1.0);
    assert_true(s.saturated);
}

static void test_rate_limit(void **st)
{
    (void)st;
    struct pid_coef c = base();
    c.rate_max = 2.0; /* per second */
    struct pid_state s;
    pid_reset(&s);
    pid_step(&c, &s, 0.001, 0.0, 0.0, 0.0, true, 0.0);
    double prev = 0.0;
    for (int i = 0; i < 100; i++) {
        double u = pid_step(&c, &s, 0.001, 0.8, 0.0, 0.0, true, 0.0);
        assert_near(u, prev, 2.0 * 0.001 + 1e-12);
        prev = u;
    }
    assert_true(s.saturated);
    assert_above(prev, 0.19);
    assert_at_most(prev, 0.2 + 1e-12);
}

/* After a long saturation the output must come off the limit as soon as the error reverses:
 * without anti-windup the integrator would hold it there for a long time. */
static void run_windup(const struct pid_coef *c, double *t_release)
{
    struct pid_state s;
    pid_reset(&s);
    double y = 0.0, dt = 0.001;
    /* 2 s asking for 5 (unreachable: u <= 1, so y -> 1), then ask for 0.5. */
    for (int i = 0; i < 2000; i++) {
        double u = pid_step(c, &s, dt, 5.0, y, 0.0, true, 0.0);
        y = plant_step(y, u, dt);
    }
    *t_release = -1.0;
    for (int i = 0; i < 5000; i++) {
        double u = pid_step(c, &s, dt, 0.5, y, 0.0, true, 0.0);
        y = plant_step(y, u, dt);
        if (u < 0.999 && *t_release < 0.0)
            *t_release = i * dt;
    }
}

static void test_anti_windup_back_calculation(void **st)
{
    (void)st;
    struct pid_coef c = base();
    double t_rel;
    run_windup(&c, &t_rel);
    assert_at_least(t_rel, 0.0);
    assert_below(t_rel, 0.01);
    /* A pid with no tracking and no conditional integration would wind up; emulate it with a
     * huge tracking time to show the test can tell the difference. */
    c.t_track_s = 1e9;
    run_windup(&c, &t_rel);
    assert_true(t_rel < 0.0 || t_rel > 0.1); /* still wound up, or released late */
}

static void test_anti_windup_conditional(void **st)
{
    (void)st;
    struct pid_coef c = base();
    c.t_track_s = 0.0; /* conditional integration */
    double t_rel;
    run_windup(&c, &t_rel);
    assert_at_least(t_rel, 0.0);
    assert_below(t_rel, 0.01);
}

static void test_bumpless_enable(void **st)
{
    (void)st;
    struct pid_coef c = base();
    struct pid_state s;
    pid_reset(&s);
    /* Disabled, following 0.37 while the error is large. */
    for (int i = 0; i < 100; i++) {
        double u = pid_step(&c, &s, 0.001, 0.9, 0.2, 0.0, false, 0.37);
        assert_true(u == 0.37);
    }
    /* Enabling makes no step: the first output is within one integration step of 0.37. */
    double u = pid_step(&c, &s, 0.001, 0.9, 0.2, 0.0, true, 0.0);
    assert_near_lt(u, 0.37, c.ki * 0.7 * 0.001 + 1e-9);
}

static void test_derivative_on_measurement(void **st)
{
    (void)st;
    struct pid_coef c = base();
    c.kp = 0.0;
    c.ki = 0.0;
    c.kd = 0.1;
    c.d_filter_s = 0.0;
    c.out_min = -1e9;
    c.out_max = 1e9;
    struct pid_state s;
    pid_reset(&s);
    pid_step(&c, &s, 0.001, 0.0, 0.0, 0.0, true, 0.0);
    /* A set-point step gives no derivative kick. */
    double u = pid_step(&c, &s, 0.001, 1.0, 0.0, 0.0, true, 0.0);
    assert_true(u == 0.0);
    /* A measurement ramp of 1/s gives -kd * 1. */
    double m = 0.0;
    for (int i = 0; i < 10; i++) {
        m += 0.001;
        u = pid_step(&c, &s, 0.001, 1.0, m, 0.0, true, 0.0);
    }
    assert_near_lt(u, -0.1, 1e-9);
    /* Filtered: the response to the same ramp builds up with the filter's time constant. */
    c.d_filter_s = 0.01;
    pid_reset(&s);
    pid_step(&c, &s, 0.001, 0.0, 0.0, 0.0, true, 0.0);
    m = 0.0;
    m += 0.001;
    u = pid_step(&c, &s, 0.001, 0.0, m, 0.0, true, 0.0);
    assert_within(u, -0.1 * 0.2, 0.0);
    for (int i = 0; i < 200; i++) {
        m += 0.001;
        u = pid_step(&c, &s, 0.001, 0.0, m, 0.0, true, 0.0);
    }
    assert_near_lt(u, -0.1, 1e-4);
}

static void test_tracks_setpoint(void **st)
{
    (void)st;
    struct pid_coef c = base();
    struct pid_state s;
    pid_reset(&s);
    double y = 0.0;
    for (int i = 0; i < 3000; i++) {
        double u = pid_step(&c, &s, 0.001, 0.6, y, 0.0, true, 0.0);
        y = plant_step(y, u, 0.001);
    }
    assert_near_lt(y, 0.6, 1e-4);
}

static void test_coef_check(void **st)
{
    (void)st;
    struct pid_coef c = base();
    assert_int_equal(pid_coef_check(&c), 0);
    c.kp = -1.0;
    assert_int_equal(pid_coef_check(&c), -1);
    c = base();
    c.out_min = 2.0;
    assert_int_equal(pid_coef_check(&c), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_output_limits_and_flag),
        cmocka_unit_test(test_rate_limit),
        cmocka_unit_test(test_anti_windup_back_calculation),
        cmocka_unit_test(test_anti_windup_conditional),
        cmocka_unit_test(test_bumpless_enable),
        cmocka_unit_test(test_derivative_on_measurement),
        cmocka_unit_test(test_tracks_setpoint),
        cmocka_unit_test(test_coef_check),
    };
    return accum_run_tests(tests, NULL, NULL);
}
