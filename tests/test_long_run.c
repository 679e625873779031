/* What the simulated soak (tools/accum_soak) needs and what it found: a NaN reading must not
 * poison a PID's state (it did: the filtered derivative fed on the NaN for good, and the cascade
 * put out NaN once the load cell was back and acknowledged); the sim's profile replaced during a
 * run, on absolute times; the plant's friction scaled during a run. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "check.h"
#include "ctl.h"
#include "hal_sim.h"
#include "params.h"
#include "pid.h"
#include "sim_fixture.h"
#include "units.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    return config_finalize(&cfg, err, sizeof err);
}

/* A PID with every term on, the measurement NaN for a while, disabled (as the cascade's tension
 * loop is when the load cell is lost), then back: the state stays finite, and once enabled the
 * output is finite and continues bumplessly from the tracking value. */
static void test_pid_nan_measurement(void **st)
{
    (void)st;
    struct pid_coef c = {.kp = 1.0,
                         .ki = 10.0,
                         .kd = 0.01,
                         .d_filter_s = 0.005,
                         .out_min = -100.0,
                         .out_max = 100.0,
                         .rate_max = 0.0,
                         .t_track_s = 0.01};
    struct pid_state s;
    pid_reset(&s);
    const double dt = 0.001;
    for (int i = 0; i < 100; i++)
        pid_step(&c, &s, dt, 1.0, 0.9, 0.0, true, 0.0);
    double held = s.prev_out;
    for (int i = 0; i < 50; i++) {
        double u = pid_step(&c, &s, dt, 1.0, NAN, 0.0, false, held);
        assert_true(u == held);
    }
    assert_true(isfinite(s.integ) && isfinite(s.d_filt) && isfinite(s.prev_meas));
    /* Enabled on a NaN: the last output, the state untouched. */
    struct pid_state before = s;
    double u = pid_step(&c, &s, dt, 1.0, NAN, 0.0, true, 0.0);
    assert_true(u == held);
    assert_true(s.integ == before.integ && s.d_filt == before.d_filt);
    /* The reading back: a disabled tick takes it up, then enabled continues from there. */
    pid_step(&c, &s, dt, 1.0, 0.95, 0.0, false, held);
    u = pid_step(&c, &s, dt, 1.0, 0.95, 0.0, true, 0.0);
    assert_true(isfinite(u));
    assert_near_lt(u, held, 0.05);
    for (int i = 0; i < 1000; i++)
        u = pid_step(&c, &s, dt, 1.0, 0.95, 0.0, true, 0.0);
    assert_true(isfinite(u) && isfinite(s.integ) && isfinite(s.d_filt));
}

/* A NaN tracking value (a caller's bug, or a track taken from a failed device) never enters the
 * state either: disabled, the output holds the last one; unprimed, it starts from 0. */
static void test_pid_nan_track(void **st)
{
    (void)st;
    struct pid_coef c = {.kp = 1.0,
                         .ki = 10.0,
                         .kd = 0.0,
                         .d_filter_s = 0.0,
                         .out_min = -100.0,
                         .out_max = 100.0,
                         .rate_max = 0.0,
                         .t_track_s = 0.01};
    struct pid_state s;
    pid_reset(&s);
    double u = pid_step(&c, &s, 0.001, 1.0, 0.9, 0.0, false, NAN);
    assert_true(u == 0.0);
    for (int i = 0; i < 100; i++)
        pid_step(&c, &s, 0.001, 1.0, 0.9, 0.0, true, 0.0);
    double held = s.prev_out;
    for (int i = 0; i < 10; i++)
        assert_true(pid_step(&c, &s, 0.001, 1.0, 0.9, 0.0, false, NAN) == held);
    assert_true(isfinite(s.integ) && isfinite(s.prev_out));
    u = pid_step(&c, &s, 0.001, 1.0, 0.9, 0.0, true, 0.0);
    assert_true(isfinite(u));
    assert_near_lt(u, held, 0.01);
}

/* The cascade (strategy full): the load cell NaN for 0.2 s (the supervisor takes t_ok away),
 * then good again: the pressure reference and the spool stay finite and the tension loop comes
 * back where it was. */
static void test_cascade_recovers_from_nan_load_cell(void **st)
{
    (void)st;
    /* At rest: without the breakaway probe, which walks the reference at rest by design. */
    struct ctl_coef quiet = cfg.ctl;
    quiet.probe = false;
    const struct ctl_coef *c = &quiet;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_in in = {.t_meas_n = c->t_ref_n,
                        .t_ok = true,
                        .p_meas_pa = 780 * PSI,
                        .p_ok = true,
                        .x_c_m = cfg.sim.x_start_m,
                        .x_ok = true,
                        .v_p_mps = cfg.rc.v_process_mps,
                        .v_e_mps = cfg.rc.v_process_mps,
                        .v_p_ref_mps = cfg.rc.v_process_mps,
                        .v_e_ref_mps = cfg.rc.v_process_mps,
                        .v_ref_ok = true,
                        .enable = true,
                        .spool_track = 0.0};
    struct ctl_out out;
    for (int i = 0; i < 500; i++)
        ctl_step(c, &s, &in, &out);
    double p_ref0 = out.p_ref_pa;
    in.t_meas_n = NAN;
    in.t_ok = false;
    for (int i = 0; i < 200; i++) {
        ctl_step(c, &s, &in, &out);
        assert_int_equal(out.mode, CTL_MODE_PRESSURE_ONLY);
        assert_true(isfinite(out.p_ref_pa) && isfinite(out.spool_cmd));
    }
    in.t_meas_n = c->t_ref_n + 5.0;
    for (int i = 0; i < 10; i++) /* acknowledged a little later */
        ctl_step(c, &s, &in, &out);
    in.t_ok = true;
    for (int i = 0; i < 2000; i++) {
        ctl_step(c, &s, &in, &out);
        assert_int_equal(out.mode, CTL_MODE_CASCADE);
        assert_true(isfinite(out.p_ref_pa) && isfinite(out.spool_cmd));
    }
    assert_true(isfinite(s.tension.integ) && isfinite(s.tension.d_filt));
    assert_near_lt(out.p_ref_pa, p_ref0, 20.0 * PSI);
}

static struct hal_sim *make_sim(struct profile *pr, struct hal *h)
{
    profile_hold(cfg.rc.v_process_mps, 1e6, pr);
    return fx_hal_sim(&cfg, pr, cfg.sim.x_start_m, fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n), h);
}

/* A roll change handed over at 2 s with its point A at 3 s (absolute): the exit reference is the
 * new profile's at the sim's time, the process speed follows the new one. */
static void test_set_profile_absolute_times(void **st)
{
    (void)st;
    struct profile pr;
    struct hal h;
    struct hal_sim *hs = make_sim(&pr, &h);
    h.clock.ops->wait_until(h.clock.be, 2000000000ull);
    struct roll_change_params rc = cfg.rc;
    rc.v_process_mps = cfg.rc.v_process_mps * 1.02;
    rc.t_start_s = 3.0;
    rc.count = 1;
    struct profile pr2;
    char err[256];
    assert_int_equal(profile_roll_change(&rc, cfg.plant.n_spans, &pr2, err, sizeof err), 0);
    hal_sim_set_profile(hs, &pr2);
    struct hal_line_speeds sp;
    h.speeds.ops->read(h.speeds.be, &sp);
    assert_near_lt(sp.v_p_ref.value, rc.v_process_mps, 1e-12);
    assert_near_lt(sp.v_e_ref.value, rc.v_process_mps, 1e-12);
    /* 1.5 s into the stop ramp AB (5 s long): the exit reference 30 % down. */
    h.clock.ops->wait_until(h.clock.be, 4500000000ull);
    struct hal_sim_truth tr;
    hal_sim_truth(hs, &tr);
    assert_near_lt(tr.v_e_ref_mps, profile_exit_ref(&pr2, 4.5), 1e-9);
    assert_near_lt(tr.v_e_ref_mps, 0.7 * rc.v_process_mps, 1e-9);
    /* The process drive has followed its new reference (several drive lags later). */
    assert_near_lt(tr.v_p_mps, rc.v_process_mps, 0.01 * FTMIN);
    hal_sim_destroy(hs);
}

static void test_friction_scale(void **st)
{
    (void)st;
    struct profile pr;
    struct hal h;
    struct hal_sim *hs = make_sim(&pr, &h);
    const struct plant_friction f0 = hal_sim_params(hs)->fr;
    assert_int_equal(hal_sim_set_friction_scale(hs, 1.2), 0);
    const struct plant_friction *f = &hal_sim_params(hs)->fr;
    assert_near_lt(f->coulomb_up_n, 1.2 * f0.coulomb_up_n, 1e-9);
    assert_near_lt(f->static_up_n, 1.2 * f0.static_up_n, 1e-9);
    assert_near_lt(f->viscous_up_nspm, 1.2 * f0.viscous_up_nspm, 1e-9);
    assert_near_lt(f->coulomb_down_n, 1.2 * f0.coulomb_down_n, 1e-9);
    assert_near_lt(f->static_down_n, 1.2 * f0.static_down_n, 1e-9);
    assert_near_lt(f->viscous_down_nspm, 1.2 * f0.viscous_down_nspm, 1e-9);
    /* Refused out of range, nothing changed; and relative to the start, not compounding. */
    assert_int_equal(hal_sim_set_friction_scale(hs, 0.0), -1);
    assert_int_equal(hal_sim_set_friction_scale(hs, NAN), -1);
    assert_int_equal(hal_sim_set_friction_scale(hs, 11.0), -1);
    assert_near_lt(f->coulomb_up_n, 1.2 * f0.coulomb_up_n, 1e-9);
    assert_int_equal(hal_sim_set_friction_scale(hs, 1.0), 0);
    assert_true(f->coulomb_up_n == f0.coulomb_up_n && f->static_down_n == f0.static_down_n);
    hal_sim_destroy(hs);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pid_nan_measurement),
        cmocka_unit_test(test_pid_nan_track),
        cmocka_unit_test(test_cascade_recovers_from_nan_load_cell),
        cmocka_unit_test(test_set_profile_absolute_times),
        cmocka_unit_test(test_friction_scale),
    };
    return accum_run_tests(tests, setup, NULL);
}
