/* The valve's square-root law and its inverse (ctl_valve_*), and the pressure hold's law
 * (hold.h): the leakage and motion flows, the fail-safe spool, the tension loop's trim and its
 * anti-windup. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "check.h"
#include "ctl.h"
#include "hold.h"
#include "params.h"
#include "units.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    return config_finalize(&cfg, err, sizeof err);
}

static struct hold_coef coef(void)
{
    struct hold_coef c = {.dt_s = cfg.sup.dt_s,
                          .model = cfg.ctl.model,
                          .trim_hz = 0.5,
                          .t_ref_n = cfg.sup.t_ref_n,
                          .rest_v_mps = cfg.sup.rest_v_mps,
                          .failsafe_spool = -0.25};
    return c;
}

/* At rest, the tension at its set-point, no rate asked. */
static struct hold_in at_rest(const struct hold_coef *c)
{
    struct hold_in in = {.p_pa = 780 * PSI,
                         .t_meas_n = c->t_ref_n,
                         .t_ok = true,
                         .x_c_m = 0.5,
                         .x_ok = true,
                         .v_p_ref_mps = 1.0,
                         .v_e_ref_mps = 1.0,
                         .v_ref_ok = true,
                         .dp_base_pas = 0.0};
    return in;
}

static void test_valve_law_inverted(void **st)
{
    (void)st;
    const struct ctl_model *m = &cfg.ctl.model;
    double p = 780 * PSI;
    assert_true(ctl_valve_drop(m, p, true) == m->p_s_pa - p);
    assert_true(ctl_valve_drop(m, p, false) == p - m->p_r_pa);
    /* In m^3/s (k_q, dp_ref 1): the spool passes the flow asked, each way. */
    const double q[] = {2e-4, -2e-4, 1e-6, -1e-6};
    for (unsigned i = 0; i < sizeof q / sizeof q[0]; i++) {
        double u = ctl_valve_spool(m, q[i], p, m->k_q, 0.0, 1.0);
        double back = m->k_q * u * sqrt(ctl_valve_drop(m, p, q[i] >= 0.0));
        assert_above(u * q[i], 0.0);
        assert_near(back, q[i], 1e-12 * fabs(q[i]));
    }
    /* As a fraction of the flow at dp_ref: 1 at a drop of dp_ref, g times it with a gain g. */
    double dp_ref = cfg.ctl.dp_ref_pa;
    assert_near_lt(ctl_valve_gain(m, m->p_s_pa - dp_ref, true, 1.0, 0.0, dp_ref), 1.0, 1e-12);
    assert_near_lt(ctl_valve_gain(m, m->p_s_pa - dp_ref, true, 1.5, 0.0, dp_ref), 1.5, 1e-12);
    /* The floor: at the supply's pressure the drop up counts as the floor's. */
    double floor = 20 * PSI;
    assert_true(ctl_valve_gain(m, m->p_s_pa, true, m->k_q, floor, 1.0) == m->k_q * sqrt(floor));
    assert_true(isfinite(ctl_valve_spool(m, 1e-4, m->p_s_pa, m->k_q, floor, 1.0)));
}

static void test_hold_at_rest_feeds_the_leakage(void **st)
{
    (void)st;
    struct hold_coef c = coef();
    const struct ctl_model *m = &c.model;
    struct hold_state s;
    hold_reset(&s);
    struct hold_in in = at_rest(&c);
    struct hold_out out;
    hold_step(&c, &s, &in, &out);
    double leak = m->c_m * (in.p_pa - m->p_r_pa);
    double expect = leak / (m->k_q * sqrt(m->p_s_pa - in.p_pa));
    assert_near(out.spool_cmd, expect, 1e-12 * fabs(expect));
    assert_true(out.v_c_mps == 0.0 && out.rate_pas == 0.0 && s.int_ns == 0.0);
    assert_true(s.u_last == out.spool_cmd);
    /* At rest the strip does not see the pressure: a tension error trims nothing. */
    in.t_meas_n = c.t_ref_n - 100 * LBF;
    hold_step(&c, &s, &in, &out);
    assert_true(out.rate_pas == 0.0 && s.int_ns == 0.0);
    /* The hold's spool without a step is the step's. */
    assert_true(hold_spool(&c, &s, &in) == out.spool_cmd);
}

static void test_hold_follows_motion(void **st)
{
    (void)st;
    struct hold_coef c = coef();
    c.trim_hz = 0.0;
    struct hold_state s;
    hold_reset(&s);
    struct hold_in in = at_rest(&c);
    struct hold_out rest, up, down;
    hold_step(&c, &s, &in, &rest);
    in.v_p_ref_mps = 1.0 + 0.5; /* the carriage rising */
    hold_step(&c, &s, &in, &up);
    in.v_p_ref_mps = 1.0 - 0.5;
    hold_step(&c, &s, &in, &down);
    assert_above(up.v_c_mps, 0.0);
    assert_below(down.v_c_mps, 0.0);
    assert_above(up.spool_cmd, rest.spool_cmd);
    assert_below(down.spool_cmd, rest.spool_cmd);
    assert_below(down.spool_cmd, 0.0); /* a descending carriage's oil goes out to the return */
    /* Without fresh references, the leakage alone. */
    in.v_ref_ok = false;
    struct hold_out stale;
    hold_step(&c, &s, &in, &stale);
    assert_true(stale.v_c_mps == 0.0 && stale.spool_cmd == rest.spool_cmd);
    /* The reference's rate is fed as compression. */
    in.dp_base_pas = 50 * PSI;
    struct hold_out rising;
    hold_step(&c, &s, &in, &rising);
    assert_true(rising.rate_pas == in.dp_base_pas);
    assert_above(rising.spool_cmd, rest.spool_cmd);
}

static void test_hold_failsafe(void **st)
{
    (void)st;
    struct hold_coef c = coef();
    struct hold_state s;
    hold_reset(&s);
    struct hold_in in = at_rest(&c);
    struct hold_out out;
    in.p_pa = NAN; /* no pressure known */
    hold_step(&c, &s, &in, &out);
    assert_true(out.spool_cmd == c.failsafe_spool);
    in.p_pa = c.model.p_s_pa + 10 * PSI; /* no drop left across the supply's edge */
    hold_step(&c, &s, &in, &out);
    assert_true(out.spool_cmd == c.failsafe_spool);
}

static void test_hold_trims_tension_moving(void **st)
{
    (void)st;
    struct hold_coef c = coef();
    struct hold_state s;
    hold_reset(&s);
    struct hold_in in = at_rest(&c);
    in.v_p_ref_mps = 1.0 + 0.1;
    struct hold_out base, out;
    struct hold_state s0 = s;
    hold_step(&c, &s0, &in, &base);
    in.t_meas_n = c.t_ref_n - 50 * LBF; /* slack: more pressure */
    hold_step(&c, &s, &in, &out);
    assert_above(out.rate_pas, 0.0);
    assert_above(s.int_ns, 0.0);
    assert_above(out.spool_cmd, base.spool_cmd);
    /* PI to the rate: r = (2 w e + w^2 integral(e)) N/A. */
    double w = 2.0 * M_PI * c.trim_hz, e = 50 * LBF;
    double r = (2.0 * w * e + w * w * e * c.dt_s) / (c.model.a_cyl_m2 / c.model.n_spans);
    assert_near(out.rate_pas, r, 1e-9 * r);
    /* Against a spool stop, no further integration the same way. */
    s.u_last = 1.0;
    double i0 = s.int_ns;
    hold_step(&c, &s, &in, &out);
    assert_true(s.int_ns == i0);
    /* Without a good load cell, no trim. */
    in.t_ok = false;
    hold_step(&c, &s, &in, &out);
    assert_true(out.rate_pas == 0.0 && s.int_ns == i0);
    hold_reset(&s);
    assert_true(s.int_ns == 0.0 && s.rate_pas == 0.0 && s.u_last == 0.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_valve_law_inverted),
        cmocka_unit_test(test_hold_at_rest_feeds_the_leakage),
        cmocka_unit_test(test_hold_follows_motion),
        cmocka_unit_test(test_hold_failsafe),
        cmocka_unit_test(test_hold_trims_tension_moving),
    };
    return accum_run_tests(tests, setup, NULL);
}
