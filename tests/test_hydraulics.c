/* Hydraulics: the Darcy friction factor (laminar, blend, Blasius), the valve-to-cylinder pipe
 * drop in both directions, the closed-form laminar solution against the fixed-point one, the
 * transducer at the valve port, the pump's supply sag, and the throttled accumulator. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "check.h"
#include "paper.h"
#include "plant.h"
#include "units.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    return config_finalize(&cfg, err, sizeof err);
}

static void test_friction_factor(void **st)
{
    (void)st;
    assert_near_lt(pipe_friction_factor(1000.0), 0.064, 1e-12);
    assert_near_lt(pipe_friction_factor(1e4), 0.316 * pow(1e4, -0.25), 1e-12);
    /* No jump at either end of the transition. */
    assert_near_lt(pipe_friction_factor(2000.0), pipe_friction_factor(2000.0001), 1e-6);
    assert_near_lt(pipe_friction_factor(3999.9999), pipe_friction_factor(4000.0), 1e-6);
}

static void test_pipe_drop_both_ways_and_turbulent(void **st)
{
    (void)st;
    const struct pipe_params *pp = &cfg.plant.pipe;
    double q = 118 * IN3;
    double dp = pipe_drop_to_cylinder(pp, q);
    assert_within(dp, 5 * PSI, 15 * PSI);
    assert_true(pipe_drop_to_cylinder(pp, -q) == -dp); /* the drop opposes the flow */
    /* Laminar (below rated flow): proportional to flow plus the small quadratic fittings term. */
    /* The fittings (K rho v^2 / 2) are about 40 % of the drop at rated flow. */
    double dph = pipe_drop_to_cylinder(pp, 0.5 * q);
    assert_within(dp, 2.0 * dph, 3.0 * dph);
    /* Turbulent at 5x flow: Blasius grows as q^1.75, faster than laminar. */
    struct pipe_leg_result r;
    pipe_leg_drop(pp, &pp->common, 10 * q, &r);
    assert_above(r.re, 4000.0);
    struct pipe_leg_result r1;
    pipe_leg_drop(pp, &pp->common, 2 * q, &r1);
    assert_above(r.dp_pa, 5.0 * r1.dp_pa * pow(5.0, 0.5));
}

/* The valve and pipe solved to convergence: the reference. */
static double reference_flow(const struct plant_params *p, double xv, double pc)
{
    double q = 0.0;
    for (int i = 0; i < 200; i++) {
        double port = pc + pipe_drop_to_cylinder(&p->pipe, q);
        double dp = xv >= 0.0 ? p->p_s_pa - port : port - p->p_r_pa;
        q = p->k_q * xv * (dp >= 0.0 ? sqrt(dp) : -sqrt(-dp));
    }
    return q;
}

static void test_closed_form_matches_iteration(void **st)
{
    (void)st;
    /* The closed form runs without pump sag; a vanishing sag forces the fixed-point path. */
    struct plant_params a = cfg.plant, b = cfg.plant;
    b.pump.sag_pa_per_m3ps = 1e-30;
    b.pump.q_knee_m3ps = 0.0;
    double worst = 0.0;
    for (double xv = -1.0; xv <= 1.0; xv += 0.125) {
        for (double p = 300 * PSI; p <= 1100 * PSI; p += 100 * PSI) {
            double pa, pb;
            double qa = plant_valve_flow(&a, xv, p, &pa);
            double qb = plant_valve_flow(&b, xv, p, &pb);
            double qr = reference_flow(&a, xv, p);
            double rel = fabs(qb - qr) / (fabs(qr) + 1e-12);
            if (rel > worst)
                worst = rel;
            /* The closed form is exact where both legs are laminar; the four fixed-point passes
             * (turbulent flow, pump sag) stay within 2e-4. */
            struct pipe_leg_result lr;
            pipe_leg_drop(&a.pipe, &a.pipe.common, 2.0 * qr, &lr);
            if (lr.re <= 2000.0)
                assert_near(qa, qr, 1e-9 * fabs(qr) + 1e-15);
            assert_below(rel, 2e-4);
            assert_near_lt(pa, pb, 0.05 * PSI);
        }
    }
    printf("# four fixed-point passes vs converged: worst relative flow error %.2g\n", worst);
}

static void test_transducer_at_valve_port(void **st)
{
    (void)st;
    /* Flow into the cylinders: the port reads above the cylinder by the pipe drop. */
    struct plant_params p = cfg.plant;
    double port;
    double q = plant_valve_flow(&p, 0.5, 780 * PSI, &port);
    assert_above(q, 0.0);
    assert_near_lt(port - 780 * PSI, pipe_drop_to_cylinder(&p.pipe, q), 1e-6);
    q = plant_valve_flow(&p, -0.5, 780 * PSI, &port);
    assert_below(q, 0.0);
    assert_below(port, 780 * PSI);
    /* Without the pipe they are one. */
    p.pipe.enabled = false;
    plant_valve_flow(&p, 0.5, 780 * PSI, &port);
    assert_true(port == 780 * PSI);
}

static void test_pump_sag(void **st)
{
    (void)st;
    struct pump_params pu = {.sag_pa_per_m3ps = 0.5 * PSI / IN3, .q_knee_m3ps = 236 * IN3};
    assert_true(pump_supply(&pu, 1200 * PSI, 100 * IN3) == 1200 * PSI);
    assert_near_lt(pump_supply(&pu, 1200 * PSI, 336 * IN3), 1150 * PSI, 1e-6);
    /* At full spool the sagging supply passes less flow. */
    struct plant_params p = cfg.plant;
    double q0 = plant_valve_flow(&p, 1.0, 780 * PSI, NULL);
    p.pump = pu;
    double q1 = plant_valve_flow(&p, 1.0, 780 * PSI, NULL);
    assert_below(q1, q0);
}

/* Through a throttle the accumulator is slower to help than connected directly: the same carriage
 * rise costs a pressure drop between the no-gas and the direct-gas cases. */
static void test_throttled_accumulator(void **st)
{
    (void)st;
    double drop[3];
    for (int k = 0; k < 3; k++) {
        struct plant_params p = cfg.plant;
        p.gas.enabled = k > 0;
        if (k == 2)
            p.gas.k_in = p.gas.k_out = 2e-7; /* m^3/s per sqrt(Pa): a throttle */
        p.fr.coulomb_up_n = p.fr.coulomb_down_n = p.fr.static_up_n = p.fr.static_down_n = 0.0;
        struct plant_state s;
        double vl = 561 * FTMIN, v = 2.0 * INCH;
        plant_init_equilibrium(&p, &s, 1.0, 780 * PSI, vl);
        s.stuck = false;
        s.v_c_mps = v;
        struct plant_input in = {s.x_v, vl, vl - p.n_spans * v};
        s.v_e_mps = in.v_e_ref_mps;
        double p0 = s.p_c_pa;
        for (int i = 0; i < 20; i++)
            plant_advance(&p, &s, &in, 0.001);
        drop[k] = p0 - s.p_c_pa;
    }
    printf("# 20 ms of rise: drop %.1f psi without gas, %.1f direct, %.1f throttled\n",
           drop[0] / PSI, drop[1] / PSI, drop[2] / PSI);
    assert_below(drop[1], drop[2]);
    assert_below(drop[2], drop[0]);
    /* The rig with its one-way throttle runs, and throttling changes its ripple. */
    struct heave_params hp = cfg.heave;
    struct heave_result direct, thr;
    heave_run(&hp, 3, 1, &direct, NULL, NULL);
    hp.gas.k_in = 1e-6;
    hp.gas.k_out = 1e-4;
    hp.dt_s = 2e-5;
    char err[256];
    assert_int_equal(heave_params_check(&hp, err, sizeof err), 0);
    heave_run(&hp, 3, 1, &thr, NULL, NULL);
    assert_true(isfinite(thr.t_ripple_n));
    assert_above(thr.t_ripple_n, 0.0);
    assert_above(fabs(thr.t_ripple_n - direct.t_ripple_n), 0.01 * direct.t_ripple_n);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_friction_factor),
        cmocka_unit_test(test_pipe_drop_both_ways_and_turbulent),
        cmocka_unit_test(test_closed_form_matches_iteration),
        cmocka_unit_test(test_transducer_at_valve_port),
        cmocka_unit_test(test_pump_sag),
        cmocka_unit_test(test_throttled_accumulator),
    };
    return accum_run_tests(tests, setup, NULL);
}
