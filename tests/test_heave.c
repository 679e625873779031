/* Seed 001's three results from the rig model, the polytropic index by eq. (8), and the gas
 * spring on the accumulator's own cylinder line. */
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

/* 1. Pressure moves against the cylinder displacement, with the paper's order of magnitude. */
static void test_pressure_against_displacement(void **st)
{
    (void)st;
    struct heave_result r;
    paper_001_ripple(&cfg, 0.1, 12.0, &r); /* the paper's 200 mm bench range at 12 s */
    printf("# 200 mm, 12 s: pressure %.1f +- %.2f bar, corr(p, x) %.4f\n", r.p_mean_pa * 1e-5,
           r.p_ripple_pa * 1e-5, r.corr_p_x);
    assert_below(r.corr_p_x, -0.99);
    /* The paper measured +-7.5 bar; ours within a factor 1.5 of it. */
    assert_within(r.p_ripple_pa, 5e5, 11.25e5);
    /* Half the stroke, about half the ripple (the paper: +-5 bar at 100 mm). */
    struct heave_result h;
    paper_001_ripple(&cfg, 0.05, 12.0, &h);
    assert_within(h.p_ripple_pa, 0.4 * r.p_ripple_pa, 0.6 * r.p_ripple_pa);
}

/* 2. More gas, less ripple; never none: it falls only as 1/V. */
static void test_larger_volume_smaller_ripple_never_zero(void **st)
{
    (void)st;
    static const double scale[] = {0.5, 1, 2, 4, 8, 16, 64};
    double rip[7];
    paper_001_volume_sweep(&cfg, scale, 7, rip, NULL);
    for (int i = 0; i < 7; i++) {
        printf("# V_0 x %g: ripple %.1f N\n", scale[i], rip[i]);
        assert_above(rip[i], 0.0);
        if (i > 0)
            assert_below(rip[i], rip[i - 1]);
    }
    /* Past the nonlinear small-volume end, doubling the gas halves the ripple (+-15 %). */
    for (int i = 2; i < 6; i++) {
        double ratio = rip[i] / rip[i + 1] * scale[i] / scale[i + 1] * 2.0;
        assert_near_lt(ratio / 2.0, 1.0, 0.15);
    }
    /* At 64 x the volume the ripple is still a finite part of the 1 x ripple / 64. */
    assert_above(rip[6], 0.5 * rip[1] / 64.0);
}

/* 3. Below lambda = sqrt(2) the spring amplifies base motion; the simulated curve follows eq. (2).
 */
static void test_amplification_below_sqrt2(void **st)
{
    (void)st;
    static const double lam[] = {0.5, 0.7, 1.3, 1.6, 2.0, 3.0};
    double amp[6], wn;
    const double zeta = 0.1;
    paper_001_amplification(&cfg, zeta, lam, 6, amp, &wn);
    for (int i = 0; i < 6; i++) {
        double b = gas_amplification(lam[i], zeta);
        printf("# lambda %.2f: eq. (2) %.3f, simulated %.3f\n", lam[i], b, amp[i]);
        if (lam[i] < sqrt(2.0))
            assert_above(amp[i], 1.05);
        else
            assert_below(amp[i], 0.95);
        assert_near_lt(amp[i], b, 0.05 * b);
    }
    /* eq. (2) itself: exactly 1 at sqrt(2), whatever the damping. */
    assert_near_lt(gas_amplification(sqrt(2.0), 0.05), 1.0, 1e-12);
    assert_near_lt(gas_amplification(sqrt(2.0), 0.7), 1.0, 1e-12);
}

static void test_polytropic_index_recovered(void **st)
{
    (void)st;
    struct index_result ix;
    paper_001_index(&cfg, &ix);
    assert_near_lt(ix.n_mean, 1.35, 1e-9);
    static struct accum_config c;
    c = cfg;
    c.heave.gas.n = 1.2;
    paper_001_index(&c, &ix);
    assert_near_lt(ix.n_mean, 1.2, 1e-9);
    /* The pairs span a real compression, not one point. */
    assert_above(ix.p_pa[IDX_PAIRS], 1.05 * ix.p_pa[0]);
    /* eq. (8) on a pair made by hand: p V^1.4 = const. */
    double v1 = 0.8, p1 = pow(1.0 / v1, 1.4);
    assert_near_lt(gas_index_from_pair(1.0, 1.0, p1, v1), 1.4, 1e-12);
}

/* The gas spring on the accumulator's cylinder line: the same upward carriage motion with the
 * valve still costs much less pressure with the gas spring there. */
static void test_gas_spring_on_cylinder_line(void **st)
{
    (void)st;
    double drop[2];
    for (int g = 0; g < 2; g++) {
        struct plant_params p = cfg.plant;
        p.gas.enabled = g == 1;
        p.fr.coulomb_up_n = p.fr.coulomb_down_n = 0.0;
        p.fr.static_up_n = p.fr.static_down_n = 0.0;
        struct plant_state s;
        double vl = 561 * FTMIN, v = 2.0 * INCH;
        plant_init_equilibrium(&p, &s, 1.0, 780 * PSI, vl);
        s.stuck = false;
        s.v_c_mps = v;
        double p0 = s.p_c_pa;
        struct plant_input in = {s.x_v, vl, vl - p.n_spans * v};
        s.v_e_mps = in.v_e_ref_mps; /* no-slip: the strip lets the carriage move */
        for (int i = 0; i < 20; i++)
            plant_advance(&p, &s, &in, 0.001);
        drop[g] = p0 - s.p_c_pa;
    }
    printf("# pressure drop in 20 ms of 2 in/s rise: %.1f psi without gas, %.1f psi with\n",
           drop[0] / PSI, drop[1] / PSI);
    assert_above(drop[0], 0.0);
    assert_above(drop[1], 0.0);
    assert_below(drop[1], 0.5 * drop[0]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pressure_against_displacement),
        cmocka_unit_test(test_larger_volume_smaller_ripple_never_zero),
        cmocka_unit_test(test_amplification_below_sqrt2),
        cmocka_unit_test(test_polytropic_index_recovered),
        cmocka_unit_test(test_gas_spring_on_cylinder_line),
    };
    return accum_run_tests(tests, setup, NULL);
}
