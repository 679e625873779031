/* Friction models: the Stribeck curve, and LuGre's defining behaviour on a block driven by a
 * force: pre-sliding displacement, hysteresis, and a breakaway force that rises with the rate of
 * force increase (Canudas de Wit, Olsson, Astrom, Lischinsky 1995). And the models in the plant:
 * sliding friction is the same whichever model, so the paper's zero-boost row holds with each. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "check.h"
#include "paper.h"
#include "params.h"
#include "plant.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    return config_finalize(&cfg, err, sizeof err);
}

static void test_stribeck_curve(void **st)
{
    (void)st;
    struct plant_friction f = cfg.plant.fr;
    f.model = FRICTION_STRIBECK;
    f.static_up_n = 1.2 * f.coulomb_up_n;
    f.static_down_n = 1.2 * f.coulomb_down_n;
    /* At rest it starts from the breakaway force, and falls to Coulomb + viscous. */
    assert_near_lt(plant_kinetic_friction(&f, 1, 0.0), f.static_up_n, 1e-6);
    assert_near_lt(plant_kinetic_friction(&f, -1, 0.0), -f.static_down_n, 1e-6);
    double v_far = 20 * f.stribeck_up_mps;
    assert_near_lt(plant_kinetic_friction(&f, 1, v_far), f.coulomb_up_n + f.viscous_up_nspm * v_far,
                   1e-3);
    /* Falling through the Stribeck region (the negative slope behind stick-slip). */
    double prev = plant_kinetic_friction(&f, 1, 0.0);
    for (int i = 1; i <= 10; i++) {
        double fr = plant_kinetic_friction(&f, 1, i * 0.1 * f.stribeck_up_mps);
        assert_below(fr, prev);
        prev = fr;
    }
    /* Coulomb has no such region. */
    f.model = FRICTION_COULOMB;
    assert_below(plant_kinetic_friction(&f, 1, 0.001), plant_kinetic_friction(&f, 1, 0.01));
}

/* A block of the carriage's mass on LuGre friction, pushed by force(t). */
struct block {
    double x, v, z;
};

static void block_deriv(const struct plant_friction *f, double m, double force,
                        const struct block *b, struct block *d)
{
    double zd, ff;
    plant_lugre(f, b->z, b->v, &zd, &ff);
    d->x = b->v;
    d->v = (force - ff) / m;
    d->z = zd;
}

static void block_step(const struct plant_friction *f, double m, double force, struct block *b,
                       double h)
{
    struct block k1, k2, k3, k4, t;
    block_deriv(f, m, force, b, &k1);
    t = (struct block){b->x + 0.5 * h * k1.x, b->v + 0.5 * h * k1.v, b->z + 0.5 * h * k1.z};
    block_deriv(f, m, force, &t, &k2);
    t = (struct block){b->x + 0.5 * h * k2.x, b->v + 0.5 * h * k2.v, b->z + 0.5 * h * k2.z};
    block_deriv(f, m, force, &t, &k3);
    t = (struct block){b->x + h * k3.x, b->v + h * k3.v, b->z + h * k3.z};
    block_deriv(f, m, force, &t, &k4);
    b->x += h / 6 * (k1.x + 2 * k2.x + 2 * k3.x + k4.x);
    b->v += h / 6 * (k1.v + 2 * k2.v + 2 * k3.v + k4.v);
    b->z += h / 6 * (k1.z + 2 * k2.z + 2 * k3.z + k4.z);
}

static struct plant_friction lugre(void)
{
    struct plant_friction f = cfg.plant.fr;
    f.model = FRICTION_LUGRE;
    f.static_up_n = 1.2 * f.coulomb_up_n; /* a clear breakaway excess */
    f.static_down_n = 1.2 * f.coulomb_down_n;
    return f;
}

static void test_lugre_presliding(void **st)
{
    (void)st;
    struct plant_friction f = lugre();
    double m = cfg.plant.m_c_kg, h = 2e-5, fc = f.coulomb_up_n;
    struct block b = {0, 0, 0};
    double x_max = 0.0;
    /* Up to half the Coulomb force and back: an elastic, sub-millimetre displacement. */
    for (int i = 0; i < 300000; i++) {
        double t = i * h;
        double force = 0.5 * fc * (t < 2.0 ? t / 2.0 : (t < 4.0 ? 1.0 : (6.0 - t) / 2.0));
        block_step(&f, m, force, &b, h);
        if (b.x > x_max)
            x_max = b.x;
    }
    /* At rest the bristles carry the force, F = sigma0 z, and z grows with x as
     * dz/dx = 1 - sigma0 z / g (loading) or 1 + sigma0 z / g (unloading), g ~ F_s at creep
     * speed; so x = -(g/sigma0) ln(1 - F/g) loaded, and part of it stays when the force goes.
     * Unloading moves the block down, where g is the (much smaller) downward level. */
    double s0 = f.lugre_sigma0_npm;
    double g = f.static_up_n, r = 0.5 * fc / g;
    double expect_max = -(g / s0) * log(1.0 - r);
    double gd = f.static_down_n;
    double expect_rest = expect_max - (gd / s0) * log(1.0 + 0.5 * fc / gd);
    printf("# pre-sliding: max %.4g m (theory %.4g), after release %.4g m (theory %.4g)\n", x_max,
           expect_max, b.x, expect_rest);
    assert_near_lt(x_max, expect_max, 0.1 * expect_max);
    assert_below(x_max, 1e-3);                            /* sub-millimetre: no gross sliding */
    assert_near_lt(b.x, expect_rest, 0.15 * expect_rest); /* partly elastic */
    assert_below(b.x, 0.9 * x_max);                       /* it does spring back some way */
}

static void test_lugre_hysteresis(void **st)
{
    (void)st;
    struct plant_friction f = lugre();
    double m = cfg.plant.m_c_kg, h = 2e-5, fc = f.coulomb_up_n;
    struct block b = {0, 0, 0};
    double area = 0.0, prev_x = 0.0;
    double x_up = NAN, x_down = NAN;
    /* An oscillating force below breakaway both ways (the downward level is the smaller): the
     * force-displacement curve is a loop. */
    double amp = 0.8 * f.coulomb_down_n;
    (void)fc;
    int n = (int)(3.0 / h);
    for (int i = 0; i < n; i++) {
        double t = i * h;
        double force = amp * sin(2 * M_PI * t);
        double prev_f = amp * sin(2 * M_PI * (t - h));
        block_step(&f, m, force, &b, h);
        if (t >= 2.0) {
            area += force * (b.x - prev_x);
            if (prev_f < 0.0 && force >= 0.0)
                x_up = b.x; /* crossing zero force on the way up */
            if (prev_f > 0.0 && force <= 0.0)
                x_down = b.x;
        }
        prev_x = b.x;
    }
    printf("# hysteresis: loop area %.4g J, x at zero force up %.4g m, down %.4g m\n", area, x_up,
           x_down);
    assert_above(area, 0.0); /* energy dissipated per cycle */
    assert_false(isnan(x_up) || isnan(x_down));
    /* At zero force the displacement depends on where it came from. */
    assert_above(x_down - x_up, 0.05 * amp / f.lugre_sigma0_npm);
    assert_near_lt(x_down, 0, 1e-3);
    assert_near_lt(x_up, 0, 1e-3); /* still pre-sliding */
}

/* The force at which the block starts to slide grossly, pushed at rate r (N/s). */
static double breakaway_at_rate(const struct plant_friction *f, double r)
{
    double m = cfg.plant.m_c_kg, h = 1e-5;
    struct block b = {0, 0, 0};
    double x_slide = 10.0 * f->static_up_n / f->lugre_sigma0_npm;
    for (long i = 0; i < 100000000L; i++) {
        double force = r * i * h;
        block_step(f, m, force, &b, h);
        if (b.x > x_slide)
            return force;
    }
    return NAN;
}

static void test_lugre_breakaway_rises_with_rate(void **st)
{
    (void)st;
    struct plant_friction f = lugre();
    double fs = f.static_up_n;
    double slow = breakaway_at_rate(&f, 0.2 * fs);  /* to F_s in 5 s */
    double mid = breakaway_at_rate(&f, 2.0 * fs);   /* in 0.5 s */
    double fast = breakaway_at_rate(&f, 20.0 * fs); /* in 50 ms */
    printf("# breakaway at F_s/5 s: %.0f N, F_s/0.5 s: %.0f N, F_s/50 ms: %.0f N (F_s %.0f N)\n",
           slow, mid, fast, fs);
    assert_false(isnan(slow) || isnan(mid) || isnan(fast));
    assert_below(slow, mid);
    assert_below(mid, fast);
    /* A slow push breaks away near the static level, not below Coulomb. */
    assert_within(slow, f.coulomb_up_n, 1.15 * fs);
}

static void test_models_in_plant(void **st)
{
    (void)st;
    /* Steady sliding friction is the same in every model, so Table I's zero-boost row, the
     * drop once the carriage rises, comes out of each within the test's 30 lbf. */
    static struct accum_config c;
    const char *models[] = {"coulomb", "stribeck", "lugre"};
    for (int i = 0; i < 3; i++) {
        char err[256];
        c = cfg;
        assert_int_equal(param_set(&c, "friction.model", models[i], err, sizeof err), 0);
        assert_int_equal(config_finalize(&c, err, sizeof err), 0);
        struct table1_result t;
        assert_int_equal(paper_table1(&c, &t, err, sizeof err), 0);
        printf("# %s: zero-boost dT %.1f lbf (paper -319)\n", models[i], t.sim_dt_lbf[0]);
        assert_near_lt(t.sim_dt_lbf[0], table1_dt_lbf[0], 30.0);
        assert_below(fabs(t.slope_sim - t.slope_paper) / t.slope_paper, 0.10);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stribeck_curve),
        cmocka_unit_test(test_lugre_presliding),
        cmocka_unit_test(test_lugre_hysteresis),
        cmocka_unit_test(test_lugre_breakaway_rises_with_rate),
        cmocka_unit_test(test_models_in_plant),
    };
    return accum_run_tests(tests, setup, NULL);
}
