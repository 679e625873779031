/* The control law: feedforward, the paper's boost, model-based compensation, the degraded mode,
 * bumpless enable and the coefficient check. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "check.h"
#include "ctl.h"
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

static struct ctl_in steady_in(const struct ctl_coef *c, double v_p, double v_e)
{
    struct ctl_in in = {.t_meas_n = c->t_ref_n,
                        .t_ok = true,
                        .p_meas_pa = 780 * PSI,
                        .p_ok = true,
                        .v_p_mps = v_p,
                        .v_e_mps = v_e,
                        .v_p_ref_mps = v_p,
                        .v_e_ref_mps = v_e,
                        .v_ref_ok = true,
                        .enable = true,
                        .spool_track = 0.0};
    return in;
}

static void test_feedforward(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_PID;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    struct ctl_out out;
    ctl_step(&c, &s, &in, &out);
    double expect =
        (c.model.m_c_kg * c.model.g_mps2 + c.model.n_spans * c.t_ref_n) / c.model.a_cyl_m2;
    assert_near_lt(out.p_ff_pa, expect, 1e-6);
    /* At the default set-point, the feedforward is the paper's 780 psi. */
    assert_near_lt(out.p_ff_pa / PSI, 780.0, 0.1);
    assert_near_lt(out.p_ref_pa, out.p_ff_pa, 1e-6);
    assert_int_equal(out.mode, CTL_MODE_CASCADE);
}

static void test_paper_boost(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_PAPER;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_out out;
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN - 24 * FTMIN);
    ctl_step(&c, &s, &in, &out);
    assert_int_equal(out.mode, CTL_MODE_PRESSURE);
    assert_near_lt(out.p_ref_pa / PSI, 780.0, 1e-9);
    in = steady_in(&c, 561 * FTMIN, 561 * FTMIN - 26 * FTMIN);
    ctl_step(&c, &s, &in, &out);
    assert_int_equal(out.mode, CTL_MODE_BOOST);
    assert_near_lt(out.p_ref_pa / PSI, 945.0, 1e-9);
    /* Moving down: no boost. */
    in = steady_in(&c, 561 * FTMIN, 700 * FTMIN);
    ctl_step(&c, &s, &in, &out);
    assert_int_equal(out.mode, CTL_MODE_PRESSURE);
}

/* Runs the controller with constant speeds until its filters settle. */
static void settle(const struct ctl_coef *c, struct ctl_state *s, double v_p, double v_e,
                   struct ctl_out *out)
{
    for (int i = 0; i < 3000; i++) {
        struct ctl_in in = steady_in(c, v_p, v_e);
        ctl_step(c, s, &in, out);
    }
}

static void test_model_compensation_direction(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    c.comp_accel = false;
    struct ctl_state s;
    struct ctl_out out;
    double vp = 561 * FTMIN;
    /* Exit stopped: carriage rises at v_p/N; compensation = (Fc_up + b_up v)/A. */
    ctl_init(&s);
    settle(&c, &s, vp, 0.0, &out);
    double v = vp / c.model.n_spans;
    assert_near_lt(out.v_hat_mps, v, 1e-9);
    double f_up = c.fr.coulomb_up_n * tanh(v / c.fr.v_smooth_mps) + c.fr.viscous_up_nspm * v;
    assert_near_lt(out.p_comp_pa, f_up / c.model.a_cyl_m2, 1e-6);
    assert_above(out.p_comp_pa / PSI, 150.0);
    /* Exit faster: carriage descends; compensation is negative and smaller. */
    ctl_init(&s);
    settle(&c, &s, vp, vp + 150 * FTMIN, &out);
    assert_below(out.v_hat_mps, 0.0);
    assert_below(out.p_comp_pa, 0.0);
    assert_below(-out.p_comp_pa / PSI, 20.0);
    /* Other strategies add none. */
    c.strategy = CTL_STRATEGY_PID;
    ctl_init(&s);
    settle(&c, &s, vp, 0.0, &out);
    assert_true(out.p_comp_pa == 0.0);
}

static void test_smooth_sign(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.comp_accel = false;
    /* The friction term is continuous through zero velocity: no step in the reference. */
    double prev = ctl_comp_force(&c, c.fr.coulomb_up_n, c.fr.coulomb_down_n, -0.01 * INCH,
                                 -0.01 * INCH, 0, 0.0, NULL);
    double max_jump = 0.0;
    for (int i = -999; i <= 1000; i++) {
        double f = ctl_comp_force(&c, c.fr.coulomb_up_n, c.fr.coulomb_down_n, i * 1e-5 * INCH,
                                  i * 1e-5 * INCH, 0, 0.0, NULL);
        if (fabs(f - prev) > max_jump)
            max_jump = fabs(f - prev);
        prev = f;
    }
    assert_true(
        ctl_comp_force(&c, c.fr.coulomb_up_n, c.fr.coulomb_down_n, 0.0, 0.0, 0, 0.0, NULL) == 0.0);
    /* 2000 steps across +-0.01 in/s: no single step carries more than 1% of the Coulomb force. */
    assert_below(max_jump, 0.01 * c.fr.coulomb_up_n);
    /* Far from zero it is the full direction-dependent Coulomb + viscous force. */
    double v = 3.3 * INCH;
    assert_near_lt(ctl_comp_force(&c, c.fr.coulomb_up_n, c.fr.coulomb_down_n, v, v, 0, 0.0, NULL),
                   c.fr.coulomb_up_n + c.fr.viscous_up_nspm * v, 1.0);
    assert_near_lt(ctl_comp_force(&c, c.fr.coulomb_up_n, c.fr.coulomb_down_n, -v, -v, 0, 0.0, NULL),
                   -(c.fr.coulomb_down_n + c.fr.viscous_down_nspm * v), 1.0);
}

static void test_acceleration_term(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    c.comp_friction = false;
    c.use_speed_ref = false;
    c.speed_filter_s = 0.0;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_out out;
    double vp = 561 * FTMIN, ve = vp;
    /* Exit decelerating at 1 m/s^2: the carriage accelerates up at 1/N m/s^2 (eq. 9). */
    for (int i = 0; i < 500; i++) {
        ve -= 1.0 * c.dt_s;
        struct ctl_in in = steady_in(&c, vp, ve);
        ctl_step(&c, &s, &in, &out);
    }
    double a = 1.0 / c.model.n_spans;
    assert_near_lt(out.a_hat_mps2, a, 1e-3 * a);
    assert_near_lt(out.p_comp_pa, c.model.m_c_kg * a / c.model.a_cyl_m2, 1e-3 * out.p_comp_pa);
}

/* The prediction from the exit drive's reference leads the measured speed. */
static void test_reference_preview(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    struct ctl_state a, b;
    ctl_init(&a);
    ctl_init(&b);
    struct ctl_out oa, ob;
    double vp = 561 * FTMIN;
    settle(&c, &a, vp, vp, &oa);
    settle(&c, &b, vp, vp, &ob);
    struct ctl_coef c_noref = c;
    c_noref.use_speed_ref = false;
    /* The reference steps down; the measured speed has not moved yet. */
    for (int i = 0; i < 10; i++) {
        struct ctl_in in = steady_in(&c, vp, vp);
        in.v_e_ref_mps = vp - 100 * FTMIN;
        ctl_step(&c, &a, &in, &oa);
        ctl_step(&c_noref, &b, &in, &ob);
    }
    assert_above(oa.v_hat_mps, 0.0);
    assert_above(oa.p_comp_pa, 10 * PSI);
    assert_near_lt(ob.v_hat_mps, 0, 1e-12);
}

static void test_load_cell_lost(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_out out;
    double vp = 561 * FTMIN;
    struct ctl_in in = steady_in(&c, vp, 0.0);
    in.t_meas_n = c.t_ref_n - 50 * LBF; /* build a trim */
    for (int i = 0; i < 500; i++)
        ctl_step(&c, &s, &in, &out);
    double trim = out.p_trim_pa;
    assert_above(trim, 0.0);
    in.t_ok = false;
    in.t_meas_n = 0.0; /* garbage from a dead load cell is ignored */
    for (int i = 0; i < 500; i++) {
        ctl_step(&c, &s, &in, &out);
        assert_int_equal(out.mode, CTL_MODE_PRESSURE_ONLY);
        assert_true(out.p_trim_pa == trim);
    }
    /* The compensation stays on. */
    assert_above(out.p_comp_pa / PSI, 150.0);
}

static void test_bumpless_cascade_enable(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_out out;
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    in.enable = false;
    in.spool_track = 0.123;
    in.p_meas_pa = 800 * PSI;
    in.t_meas_n = c.t_ref_n + 30 * LBF;
    for (int i = 0; i < 100; i++) {
        ctl_step(&c, &s, &in, &out);
        assert_true(out.spool_cmd == 0.123);
        assert_int_equal(out.mode, CTL_MODE_OFF);
    }
    in.enable = true;
    ctl_step(&c, &s, &in, &out);
    /* No step in the spool command, and the pressure reference starts at the pressure now. */
    assert_near_lt(out.spool_cmd, 0.123, 0.002);
    assert_near_lt(out.p_ref_pa / PSI, 800.0, 1.0);
}

/* A controller that starts before all its inputs are there (a fieldbus delivers them one by
 * one): the disabled ticks leave nothing behind; once enabled at rest it gives the reference of a
 * controller that saw only the valid inputs. (It used to take the partial speeds for a motion up
 * and hold the upward friction, 152 psi, at rest.) */
static void test_start_before_inputs(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    struct ctl_state a, b;
    ctl_init(&a);
    ctl_init(&b);
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    struct ctl_in partial = in;
    partial.v_e_mps = 0.0; /* the exit speed not read yet */
    partial.v_e_ref_mps = 0.0;
    partial.v_ref_ok = false;
    partial.enable = false;
    partial.p_ok = false;
    partial.p_meas_pa = 0.0;
    struct ctl_out oa, ob;
    for (int k = 0; k < 50; k++)
        ctl_step(&c, &a, &partial, &oa);
    /* The pressure there too, the valve's spool known: the last disabled tick must not leave a
     * flow for the partial speeds' motion in the pressure integrator. */
    partial.p_ok = true;
    partial.p_meas_pa = in.p_meas_pa;
    partial.spool_track = 0.0096;
    for (int k = 0; k < 5; k++)
        ctl_step(&c, &a, &partial, &oa);
    ctl_step(&c, &a, &in, &oa);
    assert_near_lt(oa.spool_cmd, 0.0096, 0.005);
    for (int k = 0; k < 500; k++) {
        ctl_step(&c, &a, &in, &oa);
        ctl_step(&c, &b, &in, &ob);
    }
    assert_near_lt(oa.p_comp_pa, 0, 1.0 * PSI);
    assert_near_lt(oa.p_ref_pa, ob.p_ref_pa, 0.1 * PSI); /* a starts bumpless from its p_meas */
    assert_near_lt(oa.p_trim_pa, 0, 1.0 * PSI);
}

/* Taking over a valve whose spool is unknown (a CAN valve not yet enabled reports none): the
 * pressure loop starts from its feedforward, the spool that holds the pressure, not from zero. */
static void test_takeover_unknown_spool(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    in.p_meas_pa = 780.0 * PSI;
    struct ctl_in off = in;
    off.enable = false;
    off.spool_track = NAN;
    struct ctl_out out;
    for (int k = 0; k < 20; k++) {
        ctl_step(&c, &s, &off, &out);
        assert_true(isfinite(out.spool_cmd));
    }
    ctl_step(&c, &s, &in, &out);
    /* The spool that feeds the leakage at 780 psi (about 0.0096 of full stroke here). */
    const struct ctl_model *m = &c.model;
    double dp = m->p_s_pa - in.p_meas_pa;
    double hold = m->c_m * (in.p_meas_pa - m->p_r_pa) / (m->k_q * sqrt(dp));
    assert_above(hold, 0.005);
    assert_near_lt(out.spool_cmd, hold, 0.1 * hold);
    /* And with the pressure unknown as well, the output stays a number. */
    struct ctl_state s2;
    ctl_init(&s2);
    off.p_ok = false;
    off.p_meas_pa = NAN;
    ctl_step(&c, &s2, &off, &out);
    assert_true(isfinite(out.spool_cmd));
}

static void test_coef_check(void **st)
{
    (void)st;
    char err[256];
    struct ctl_coef c = cfg.ctl;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), 0);
    c.strategy = 7;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "strategy"));
    c = cfg.ctl;
    c.pressure.kp = -1.0;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "pressure loop"));
    c = cfg.ctl;
    c.p_ref_min_pa = c.p_ref_max_pa + 1.0;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), -1);
    c = cfg.ctl;
    c.ref_model_rate = NAN;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "nan must be 0 (off) to 2"));
    c = cfg.ctl;
    c.park_time_s = -1.0;
    assert_int_equal(ctl_coef_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "time -1 s must be >= 0"));
    assert_true(strcmp(ctl_strategy_name(CTL_STRATEGY_FULL), "full") == 0);
}

/* Line speeds lost (NaN) while the loop is held, then back: the motion estimate, the predictor and
 * the outputs come back finite (a NaN once in a filter would stay there). */
static void test_nan_speeds_do_not_stick(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_out out;
    struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    in.p_age_s = 0.01;
    for (int i = 0; i < 200; i++)
        ctl_step(&c, &s, &in, &out);
    in.enable = false;
    in.v_p_mps = in.v_e_mps = in.v_p_ref_mps = in.v_e_ref_mps = NAN;
    in.v_ref_ok = false;
    for (int i = 0; i < 50; i++)
        ctl_step(&c, &s, &in, &out);
    in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
    in.p_age_s = 0.01;
    for (int i = 0; i < 200; i++)
        ctl_step(&c, &s, &in, &out);
    assert_true(isfinite(out.v_hat_mps) && isfinite(out.p_ref_pa) && isfinite(out.spool_cmd));
    assert_true(isfinite(out.p_fb_pa) && isfinite(out.q_dist_m3ps));
}

/* The predictor's spool model stays bounded at a long step and with a fast, heavily damped valve
 * model (an explicit step of its lag would diverge there). */
static void test_predictor_stable_at_any_step(void **st)
{
    (void)st;
    const double dts[3] = {0.005, 0.02, 0.001};
    const double fns[3] = {35.0, 35.0, 1000.0};
    const double zetas[3] = {0.7, 5.0, 5.0};
    for (int k = 0; k < 3; k++) {
        struct ctl_coef c = cfg.ctl;
        c.dt_s = dts[k];
        c.model.valve_fn_hz = fns[k];
        c.model.valve_zeta = zetas[k];
        /* Only the predictor is under test: at these steps the 25 Hz reference model is beyond
         * what ctl_coef_check accepts (f dt < 0.1), and held to the valve's rate it is no
         * longer the linear filter it is there. */
        c.ref_model_rate = 0.0;
        struct ctl_state s;
        ctl_init(&s);
        struct ctl_out out;
        struct ctl_in in = steady_in(&c, 561 * FTMIN, 561 * FTMIN);
        in.p_age_s = 0.02;
        for (int i = 0; i < 2000; i++) {
            in.p_meas_pa = (780 + 5.0 * sin(0.01 * i)) * PSI;
            ctl_step(&c, &s, &in, &out);
        }
        print_message("step %g s, valve %g Hz, zeta %g: spool model %.4f, pressure now %.1f psi\n",
                      dts[k], fns[k], zetas[k], s.pred.x_s, out.p_fb_pa / PSI);
        assert_near(s.pred.x_s, 0, 1.0);
        assert_true(isfinite(out.p_fb_pa));
        assert_near_lt(out.p_fb_pa / PSI, 780, 100.0);
    }
}

/* The rest park: after a motion up the carriage rests with the up friction held; once it has
 * rested a while the pressure moves to the middle of the static band (where the next motion,
 * either way, is half the band's slew away). A turn-round, which passes through zero speed
 * without resting, is left alone. */
static void test_rest_park(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    c.comp_accel = false;
    c.probe = false;
    c.adapt = false;
    double vp = 561 * FTMIN;
    double p_rest[2];
    for (int park = 0; park < 2; park++) {
        c.park = park;
        struct ctl_state s;
        struct ctl_out out;
        ctl_init(&s);
        settle(&c, &s, vp, 0.8 * vp, &out); /* rising */
        assert_above(out.v_hat_mps, 0.0);
        int n = (int)((c.park_settle_s + c.park_time_s + 1.0) / c.dt_s);
        for (int i = 0; i < n; i++) {
            struct ctl_in in = steady_in(&c, vp, vp);
            ctl_step(&c, &s, &in, &out);
        }
        p_rest[park] = out.p_comp_pa;
    }
    double hold = c.fr.coulomb_up_n / c.model.a_cyl_m2;
    double centre = 0.5 * (c.fr.static_up_n - c.fr.static_down_n) / c.model.a_cyl_m2;
    print_message("rest after rising: %.1f psi without the park, %.1f with (band centre %.1f)\n",
                  p_rest[0] / PSI, p_rest[1] / PSI, centre / PSI);
    assert_near_lt(p_rest[0], hold, 1.0 * PSI);
    assert_near_lt(p_rest[1], centre, 1.0 * PSI);
    assert_above(p_rest[0] - p_rest[1], 50.0 * PSI);

    /* A turn-round: the exit speeds up through the process speed over 2 s; with or without the
     * park the compensation is the same. */
    double diff = 0.0;
    struct ctl_state s0, s1;
    struct ctl_out o0, o1;
    ctl_init(&s0);
    ctl_init(&s1);
    struct ctl_coef c0 = c, c1 = c;
    c0.park = false;
    c1.park = true;
    settle(&c0, &s0, vp, 0.9 * vp, &o0);
    settle(&c1, &s1, vp, 0.9 * vp, &o1);
    int n = (int)(2.0 / c.dt_s);
    for (int i = 0; i <= n; i++) {
        struct ctl_in in = steady_in(&c, vp, (0.9 + 0.2 * i / n) * vp);
        ctl_step(&c0, &s0, &in, &o0);
        ctl_step(&c1, &s1, &in, &o1);
        diff = fmax(diff, fabs(o0.p_comp_pa - o1.p_comp_pa));
    }
    assert_below(o1.v_hat_mps, 0.0);
    assert_below(diff, 1e-9 * PSI);
}

/* The reference model held to the rate the valve can give: a 300 psi step of the reference
 * never asks for more than the full-spool flow's pressure rate, and is reached; unlimited, the
 * critically damped model asks for more than the valve can give. */
static void test_ref_model_rate(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_FULL;
    c.probe = false;
    const struct ctl_model *m = &c.model;
    double p0 = 780 * PSI;
    double q_full = m->k_q * sqrt(m->p_s_pa - p0) * c.pressure.out_max;
    double x = 150 * INCH; /* the top of the stroke: the most oil, the slowest pressure */
    double rate_valve = m->beta_pa / ctl_oil_volume(m, x) * q_full;
    double peak[2];
    for (int lim = 0; lim < 2; lim++) {
        c.ref_model_rate = lim ? 1.0 : 0.0;
        struct ctl_state s;
        struct ctl_out out;
        ctl_init(&s);
        double vp = 561 * FTMIN;
        for (int i = 0; i < 3000; i++) {
            struct ctl_in in = steady_in(&c, vp, vp);
            in.x_ok = true;
            in.x_c_m = x;
            ctl_step(&c, &s, &in, &out);
        }
        peak[lim] = 0.0;
        for (int i = 0; i < (int)(0.3 / c.dt_s); i++) {
            struct ctl_in in = steady_in(&c, vp, vp);
            in.x_ok = true;
            in.x_c_m = x;
            in.p_ref_override = true;
            in.p_ref_override_pa = p0 + 300 * PSI;
            ctl_step(&c, &s, &in, &out);
            peak[lim] = fmax(peak[lim], s.dp_m);
        }
        if (lim)
            assert_near_lt(s.p_m, p0 + 300 * PSI, 1.0 * PSI);
    }
    print_message("model's peak rate %.0f psi/s unlimited, %.0f limited; the valve's %.0f\n",
                  peak[0] / PSI, peak[1] / PSI, rate_valve / PSI);
    assert_at_most(peak[1], rate_valve);
    assert_above(peak[1], 0.7 * rate_valve);
    assert_above(peak[0], 1.5 * rate_valve);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_feedforward),
        cmocka_unit_test(test_paper_boost),
        cmocka_unit_test(test_model_compensation_direction),
        cmocka_unit_test(test_smooth_sign),
        cmocka_unit_test(test_acceleration_term),
        cmocka_unit_test(test_reference_preview),
        cmocka_unit_test(test_load_cell_lost),
        cmocka_unit_test(test_bumpless_cascade_enable),
        cmocka_unit_test(test_start_before_inputs),
        cmocka_unit_test(test_takeover_unknown_spool),
        cmocka_unit_test(test_coef_check),
        cmocka_unit_test(test_nan_speeds_do_not_stick),
        cmocka_unit_test(test_predictor_stable_at_any_step),
        cmocka_unit_test(test_rest_park),
        cmocka_unit_test(test_ref_model_rate),
    };
    return accum_run_tests(tests, setup, NULL);
}
