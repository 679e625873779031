/* The 34-span model (eq. 2-3) against the averaged model (eq. 14): with idler inertia and bearing
 * friction going to zero they agree; with them on, the effects the paper describes appear. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdlib.h>

#include "check.h"
#include "ctl.h"
#include "params.h"
#include "plant.h"
#include "profile.h"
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

/* What one closed-loop run recorded each tick. */
struct trace {
    int n;
    double *t, *exit_span, *first_span, *avg;
};

static void trace_free(struct trace *tr)
{
    free(tr->t);
    free(tr->exit_span);
    free(tr->first_span);
    free(tr->avg);
}

/* The model-based controller on the plant, noise-free sensors, through the profile. */
static void run(const struct plant_params *p, const struct profile *pr, struct trace *tr)
{
    struct ctl_coef c = cfg.ctl;
    struct ctl_state cs;
    ctl_init(&cs);
    struct plant_state s;
    plant_init_equilibrium(p, &s, cfg.sim.x_start_m, fx_p_balance(p, c.t_ref_n), pr->v_p_mps);
    double dt = c.dt_s;
    int n = (int)llround(pr->t_end_s / dt);
    tr->n = n;
    tr->t = calloc((size_t)n, sizeof(double));
    tr->exit_span = calloc((size_t)n, sizeof(double));
    tr->first_span = calloc((size_t)n, sizeof(double));
    tr->avg = calloc((size_t)n, sizeof(double));
    for (int k = 0; k < n; k++) {
        double t = k * dt;
        double t_exit = plant_span_tension(p, &s, p->n_spans);
        struct ctl_in in = {.t_meas_n = t_exit,
                            .t_ok = true,
                            .p_meas_pa = s.p_c_pa,
                            .p_ok = true,
                            .v_p_mps = s.v_p_mps,
                            .v_e_mps = s.v_e_mps,
                            .v_p_ref_mps = pr->v_p_mps,
                            .v_e_ref_mps = profile_exit_ref(pr, t),
                            .v_ref_ok = true,
                            .enable = true,
                            .spool_track = s.x_v};
        struct ctl_out out;
        ctl_step(&c, &cs, &in, &out);
        struct plant_input pi = {out.spool_cmd, pr->v_p_mps, profile_exit_ref(pr, t)};
        plant_advance(p, &s, &pi, dt);
        tr->t[k] = t + dt;
        tr->exit_span[k] = plant_span_tension(p, &s, p->n_spans);
        tr->first_span[k] = plant_span_tension(p, &s, 1);
        tr->avg[k] = s.t_c_n;
    }
}

static void short_roll_change(struct profile *pr)
{
    struct roll_change_params rc = cfg.rc;
    rc.bc_s = 10.0;
    rc.overspeed_mps = 300 * FTMIN; /* a quicker return keeps the test short */
    char err[128];
    assert_int_equal(profile_roll_change(&rc, cfg.plant.n_spans, pr, err, sizeof err), 0);
}

static void test_models_agree_without_inertia_and_bearing_friction(void **st)
{
    (void)st;
    struct profile pr;
    short_roll_change(&pr);
    struct plant_params avg = cfg.plant;
    avg.model = PLANT_AVERAGE;
    struct plant_params sp = cfg.plant;
    sp.model = PLANT_SPANS;
    sp.bearing_nms = 0.0;
    sp.roll_inertia_kgm2 = cfg.plant.roll_inertia_kgm2 * 0.01; /* J -> 0 */
    struct trace a, b;
    run(&avg, &pr, &a);
    run(&sp, &pr, &b);
    double d_all = 0.0, d_steady = 0.0;
    double t_b = cfg.rc.t_start_s + cfg.rc.ab_s, t_c = t_b + 10.0;
    for (int k = 0; k < a.n; k++) {
        double d = fabs(a.exit_span[k] - b.exit_span[k]);
        if (d > d_all)
            d_all = d;
        if (a.t[k] > t_b + 2.0 && a.t[k] < t_c && d > d_steady)
            d_steady = d;
    }
    printf("# J 1%%, B 0: spans vs average: max %.3f lbf through the roll change, %.4f lbf in "
           "steady motion\n",
           d_all / LBF, d_steady / LBF);
    /* How closely: within 2 lbf through the roll change, 0.1 lbf while the carriage rises. */
    assert_below(d_all / LBF, 2.0);
    assert_below(d_steady / LBF, 0.1);
    /* And the agreement improves as J falls further: it is the inertia, not a model error. */
    struct trace c;
    sp.roll_inertia_kgm2 = cfg.plant.roll_inertia_kgm2 * 0.1;
    run(&sp, &pr, &c);
    double d10 = 0.0;
    for (int k = 0; k < a.n; k++)
        if (fabs(a.exit_span[k] - c.exit_span[k]) > d10)
            d10 = fabs(a.exit_span[k] - c.exit_span[k]);
    assert_above(d10, 3.0 * d_all);
    trace_free(&a);
    trace_free(&b);
    trace_free(&c);
}

/* Bearing friction: each idler needs R (t_{j+1} - t_j) = B w, so tension rises toward the exit
 * by B v / R^2 per roll, and the exit span (where the load cell is) reads above the average. */
static void test_tension_loss_along_spans(void **st)
{
    (void)st;
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 3.0, &pr);
    struct plant_params sp = cfg.plant;
    sp.model = PLANT_SPANS;
    struct trace a;
    run(&sp, &pr, &a);
    double v = cfg.rc.v_process_mps, r = sp.roll_radius_m;
    double per_roll = sp.bearing_nms * v / (r * r);
    double expect = per_roll * (sp.n_spans - 1);
    double got = a.exit_span[a.n - 1] - a.first_span[a.n - 1];
    printf("# bearing friction: exit - first span %.2f lbf (B v / R^2 x (N-1) = %.2f lbf)\n",
           got / LBF, expect / LBF);
    assert_above(got, 0.0);
    assert_near_lt(got, expect, 0.1 * expect);
    trace_free(&a);
}

/* Idler inertia: while the exit decelerates (AB) every idler decelerates with it, the strip pays
 * for it, and the tension falls toward the exit: J dw_j/dt = R (t_{j+1} - t_j) with
 * dw_j/dt = -j a_c / R gives t_N - t_1 = -J a_c N (N-1) / (2 R^2). */
static void test_tension_differences_during_acceleration(void **st)
{
    (void)st;
    struct profile pr;
    short_roll_change(&pr);
    struct plant_params sp = cfg.plant;
    sp.model = PLANT_SPANS;
    sp.bearing_nms = 0.0; /* inertia alone */
    struct trace a;
    run(&sp, &pr, &a);
    double a_c = cfg.rc.v_process_mps / sp.n_spans / cfg.rc.ab_s;
    double r = sp.roll_radius_m;
    double expect = -sp.roll_inertia_kgm2 * a_c * sp.n_spans * (sp.n_spans - 1) / (2 * r * r);
    /* Mean over the middle of AB, and over steady motion (BC) for contrast. */
    double t_a = cfg.rc.t_start_s, t_b = t_a + cfg.rc.ab_s;
    double acc_ab = 0, acc_bc = 0;
    int n_ab = 0, n_bc = 0;
    for (int k = 0; k < a.n; k++) {
        double d = a.exit_span[k] - a.first_span[k];
        if (a.t[k] > t_a + 1.0 && a.t[k] < t_b - 1.0) {
            acc_ab += d;
            n_ab++;
        }
        if (a.t[k] > t_b + 2.0 && a.t[k] < t_b + 9.0) {
            acc_bc += d;
            n_bc++;
        }
    }
    double ab = acc_ab / n_ab, bc = acc_bc / n_bc;
    printf("# idler inertia: exit - first span during AB %.1f lbf (theory %.1f), steady BC %.2f "
           "lbf\n",
           ab / LBF, expect / LBF, bc / LBF);
    assert_near_lt(ab, expect, 0.2 * fabs(expect));
    assert_near_lt(bc, 0, 0.1 * fabs(ab));
    trace_free(&a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_models_agree_without_inertia_and_bearing_friction),
        cmocka_unit_test(test_tension_loss_along_spans),
        cmocka_unit_test(test_tension_differences_during_acceleration),
    };
    return accum_run_tests(tests, setup, NULL);
}
