/* Plant: equilibrium, the corrected tension equation, friction direction and breakaway, end
 * stops, slack strip, determinism, and the event location of the hybrid integrator (also of a
 * stick that neither end of a substep shows). */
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
#include "plant.h"
#include "profile.h"
#include "units.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    if (config_finalize(&cfg, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return -1;
    }
    return 0;
}

/* Spool position that feeds the leakage at the current pressure, so the pressure holds. */
static void balance_spool(const struct plant_params *p, struct plant_state *s)
{
    double leak = p->c_m_m3ps_pa * (s->p_c_pa - p->p_r_pa);
    s->x_v = leak / (p->k_q * sqrt(p->p_s_pa - s->p_c_pa));
    s->x_v_rate = 0.0;
}

/* Runs the controller directly on the plant (no sensors) for duration_s. */
static void closed_loop(const struct plant_params *p, const struct ctl_coef *c,
                        struct plant_state *s, const struct profile *pr, double duration_s,
                        double *t_min_n, double *t_mean_last_s_n)
{
    struct ctl_state cs;
    ctl_init(&cs);
    double dt = c->dt_s, tmin = INFINITY, acc = 0.0;
    int n_last = 0;
    int n = (int)llround(duration_s / dt);
    for (int k = 0; k < n; k++) {
        double t = k * dt;
        struct ctl_in in = {.t_meas_n = s->t_c_n,
                            .t_ok = true,
                            .p_meas_pa = s->p_c_pa,
                            .p_ok = true,
                            .v_p_mps = s->v_p_mps,
                            .v_e_mps = s->v_e_mps,
                            .v_p_ref_mps = pr->v_p_mps,
                            .v_e_ref_mps = profile_exit_ref(pr, t),
                            .v_ref_ok = true,
                            .enable = true,
                            .spool_track = s->x_v};
        struct ctl_out out;
        ctl_step(c, &cs, &in, &out);
        struct plant_input pi = {out.spool_cmd, pr->v_p_mps, profile_exit_ref(pr, t)};
        plant_advance(p, s, &pi, dt);
        if (s->t_c_n < tmin)
            tmin = s->t_c_n;
        if (t >= duration_s - 1.0) {
            acc += s->t_c_n;
            n_last++;
        }
    }
    if (t_min_n)
        *t_min_n = tmin;
    if (t_mean_last_s_n)
        *t_mean_last_s_n = acc / n_last;
}

/* With the carriage free to find its balance and the pressure regulated at 780 psi, the span
 * tension settles at (780 * 71.5 - 16134) / 34 = 1165.8 lbf. */
static void test_equilibrium_780psi(void **st)
{
    (void)st;
    struct plant_params p = cfg.plant;
    /* No Coulomb or breakaway friction, so the carriage cannot stick short of the balance. */
    p.fr.coulomb_up_n = p.fr.coulomb_down_n = 0.0;
    p.fr.static_up_n = p.fr.static_down_n = 0.0;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_PAPER;
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 20.0, &pr);
    struct plant_state s;
    plant_init_equilibrium(&p, &s, 36 * INCH, 780 * PSI, pr.v_p_mps);
    /* Disturb it: 150 lbf low and not held. */
    s.t_c_n -= 150 * LBF;
    s.stuck = false;
    double mean;
    closed_loop(&p, &c, &s, &pr, 20.0, NULL, &mean);
    double expect_lbf = (780.0 * 71.5 - 16134.0) / 34.0;
    assert_near_lt(expect_lbf, 1165.8, 0.05);
    assert_near(mean / LBF, 1165.8, 0.5);
    assert_near_lt(s.p_c_pa / PSI, 780.0, 0.5);
}

/* Eq. (14) keeps the A*E*v_c/L term that the printed (24) drops: when the carriage follows the
 * no-slip speed (v_p - v_e)/N the A*E terms cancel and only -t v_c / L remains. */
static void test_ae_terms_cancel(void **st)
{
    (void)st;
    const struct plant_params *p = &cfg.plant;
    struct plant_state s;
    plant_init_equilibrium(p, &s, 60 * INCH, 780 * PSI, 561 * FTMIN);
    s.v_e_mps = 0.0; /* exit stopped */
    s.stuck = false;
    s.v_c_mps = (s.v_p_mps - s.v_e_mps) / p->n_spans;
    double len = plant_span_length(p, s.x_c_m);
    double rate = plant_tension_rate(p, &s);
    double expect = -s.t_c_n * s.v_c_mps / len;
    assert_near_lt(rate, expect, 1e-6 * fabs(expect) + 1e-9);
    /* Stuck, the same speeds pull the strip slack at A E v^/L: some 10^5 lbf/s per in/s. */
    s.stuck = true;
    s.v_c_mps = 0.0;
    double rate_stuck = plant_tension_rate(p, &s);
    double v_hat = (s.v_p_mps - s.v_e_mps) / p->n_spans;
    assert_near_lt(rate_stuck, -(p->strip_ae_n / len * v_hat), 1e-6 * fabs(rate_stuck));
    assert_below(rate_stuck / LBF, -1e5 * (v_hat / INCH));
}

static void test_friction_opposes_motion(void **st)
{
    (void)st;
    const struct plant_params *p = &cfg.plant;
    struct plant_params p0 = *p;
    p0.fr.coulomb_up_n = p0.fr.coulomb_down_n = 0.0;
    p0.fr.static_up_n = p0.fr.static_down_n = 0.0;
    p0.fr.viscous_up_nspm = p0.fr.viscous_down_nspm = 0.0;
    for (int dir = -1; dir <= 1; dir += 2) {
        struct plant_state a, b;
        plant_init_equilibrium(p, &a, 100 * INCH, 780 * PSI, 561 * FTMIN);
        a.stuck = false;
        a.v_c_mps = dir * 2.0 * INCH;
        b = a;
        struct plant_input in = {a.x_v, a.v_p_mps, a.v_e_mps};
        plant_advance(p, &a, &in, 1e-4);
        plant_advance(&p0, &b, &in, 1e-4);
        /* Friction decelerates in both directions, and is reported with the sign of motion. */
        assert_below(dir * a.v_c_mps, dir * b.v_c_mps);
        assert_above(dir * a.friction_n, 0.0);
        double fc = dir > 0 ? p->fr.coulomb_up_n : p->fr.coulomb_down_n;
        double fv = dir > 0 ? p->fr.viscous_up_nspm : p->fr.viscous_down_nspm;
        assert_near_lt(fabs(a.friction_n), fc + fv * 2.0 * INCH, 0.01 * fc + 50.0);
    }
    /* Up and down differ (the dry ram moving in, the lubricated ram moving out). */
    assert_above(p->fr.coulomb_up_n, 5.0 * p->fr.coulomb_down_n);
}

/* Sets the pressure so that the applied force is f_n, spool balanced, tension unchanged. */
static void set_applied(const struct plant_params *p, struct plant_state *s, double f_n)
{
    s->p_c_pa = (f_n + p->m_c_kg * p->g_mps2 + p->n_spans * s->t_c_n) / p->a_cyl_m2;
    balance_spool(p, s);
}

static void test_breakaway(void **st)
{
    (void)st;
    struct plant_params p = cfg.plant;
    p.fr.static_up_n = 1.2 * p.fr.coulomb_up_n; /* hard breakaway */
    p.fr.static_down_n = 1.2 * p.fr.coulomb_down_n;
    struct plant_state s;
    struct plant_input in;
    double vl = 561 * FTMIN;
    /* Below breakaway up (but above Coulomb): the stuck carriage stays. */
    plant_init_equilibrium(&p, &s, 100 * INCH, 780 * PSI, vl);
    set_applied(&p, &s, 1.1 * p.fr.coulomb_up_n);
    double x0 = s.x_c_m;
    in = (struct plant_input){s.x_v, vl, vl};
    plant_advance(&p, &s, &in, 0.05);
    assert_true(s.stuck);
    assert_true(s.x_c_m == x0);
    assert_near_lt(s.friction_n, 1.1 * p.fr.coulomb_up_n, 0.01 * p.fr.coulomb_up_n);
    /* The same force on a carriage already moving up keeps it moving: kinetic < applied. (A
     * compliant strip here, so that the strip's spring does not stop it first.) */
    struct plant_params soft = p;
    soft.strip_ae_n = 1.0;
    s.stuck = false;
    s.v_c_mps = 0.5 * INCH;
    plant_advance(&soft, &s, &in, 0.001);
    assert_false(s.stuck);
    assert_above(s.v_c_mps, 0.5 * INCH);
    /* Above breakaway up: it goes. */
    plant_init_equilibrium(&p, &s, 100 * INCH, 780 * PSI, vl);
    set_applied(&p, &s, 1.25 * p.fr.coulomb_up_n);
    in = (struct plant_input){s.x_v, vl, vl};
    plant_advance(&p, &s, &in, 0.002);
    assert_false(s.stuck);
    assert_above(s.x_c_m, 100 * INCH);
    /* Down: below and above its own (smaller) breakaway. */
    plant_init_equilibrium(&p, &s, 100 * INCH, 780 * PSI, vl);
    set_applied(&p, &s, -1.1 * p.fr.coulomb_down_n);
    in = (struct plant_input){s.x_v, vl, vl};
    plant_advance(&p, &s, &in, 0.002);
    assert_true(s.stuck);
    set_applied(&p, &s, -1.3 * p.fr.coulomb_down_n);
    in = (struct plant_input){s.x_v, vl, vl};
    plant_advance(&p, &s, &in, 0.002);
    assert_false(s.stuck);
    assert_below(s.x_c_m, 100 * INCH);
}

static void test_end_stops(void **st)
{
    (void)st;
    const struct plant_params *p = &cfg.plant;
    double vl = 561 * FTMIN;
    struct plant_state s;
    /* Pinned on the bottom stop by a low pressure. */
    plant_init_equilibrium(p, &s, 0.0, 780 * PSI, vl);
    set_applied(p, &s, -5.0 * p->fr.static_down_n - 20000.0);
    struct plant_input in = {s.x_v, vl, vl};
    plant_advance(p, &s, &in, 0.5);
    assert_true(s.x_c_m == 0.0);
    assert_true(s.v_c_mps == 0.0);
    /* Driven up into the top stop by a wide-open valve (the strip made compliant, so it does
     * not hold the carriage first): it arrives and stays, never beyond. */
    struct plant_params soft = *p;
    soft.strip_ae_n = 1.0;
    plant_init_equilibrium(&soft, &s, p->travel_m - 0.5 * INCH, 780 * PSI, vl);
    in = (struct plant_input){1.0, vl, vl};
    int arrived = -1;
    for (int i = 0; i < 1000; i++) {
        plant_advance(&soft, &s, &in, 0.001);
        assert_at_most(s.x_c_m, p->travel_m);
        if (arrived < 0 && s.x_c_m == p->travel_m)
            arrived = i;
    }
    assert_true(arrived > 0);
    assert_true(s.x_c_m == p->travel_m);
    assert_true(s.stuck);
    assert_true(s.v_c_mps == 0.0);
}

static void test_slack_strip(void **st)
{
    (void)st;
    const struct plant_params *p = &cfg.plant;
    struct plant_state s;
    /* Carriage pinned on the bottom stop, exit stopped, strip pouring in: the spans go slack. */
    plant_init_equilibrium(p, &s, 0.0, 780 * PSI, 561 * FTMIN);
    set_applied(p, &s, -30000.0);
    struct plant_input in = {s.x_v, 561 * FTMIN, 0.0};
    for (int i = 0; i < 2000; i++) {
        plant_advance(p, &s, &in, 0.001);
        assert_at_least(s.t_c_n, 0.0);
    }
    assert_true(s.t_c_n == 0.0);
}

static void test_deterministic(void **st)
{
    (void)st;
    const struct plant_params *p = &cfg.plant;
    struct plant_state a, b;
    plant_init_equilibrium(p, &a, 36 * INCH, 800 * PSI, 561 * FTMIN);
    b = a;
    for (int i = 0; i < 3000; i++) {
        struct plant_input in = {0.05 * sin(i * 0.01), 561 * FTMIN, 400 * FTMIN};
        plant_advance(p, &a, &in, 0.001);
        plant_advance(p, &b, &in, 0.001);
    }
    assert_memory_equal(&a, &b, sizeof a);
}

/* The paper's practice at the start of a roll change: the tension dip converges as the substep
 * halves, because the stick and breakaway instants are located inside the step. */
static void test_event_location_converges(void **st)
{
    (void)st;
    struct ctl_coef c = cfg.ctl;
    c.strategy = CTL_STRATEGY_PAPER;
    struct roll_change_params rc = cfg.rc;
    rc.t_start_s = 0.5;
    struct profile pr;
    char err[128];
    assert_int_equal(profile_roll_change(&rc, 34, &pr, err, sizeof err), 0);
    double tmin[2];
    for (int i = 0; i < 2; i++) {
        struct plant_params p = cfg.plant;
        p.substep_s = i == 0 ? 1e-4 : 2.5e-5;
        struct plant_state s;
        plant_init_equilibrium(&p, &s, 36 * INCH, 780 * PSI, pr.v_p_mps);
        closed_loop(&p, &c, &s, &pr, 3.0, &tmin[i], NULL);
    }
    /* The dip itself is hundreds of lbf; the step changes it by a fraction of one. */
    assert_below(tmin[0] / LBF, 1000.0);
    assert_below(fabs(tmin[0] - tmin[1]) / LBF, 0.5);
}

/* A touch of rest inside one substep. The carriage slips up slowly and decelerates, while the
 * strip, accumulating faster than the carriage rises, loses tension so quickly that the applied
 * force climbs back past Coulomb within the step: the velocity dips below zero mid-step and is
 * positive again at its end, and at the end the applied force lies between Coulomb and breakaway.
 * The carriage must stick at the touch and stay stuck, as a fine-step reference does, though
 * neither end of the 1 ms substep shows the zero. */
static void test_stick_inside_substep(void **st)
{
    (void)st;
    struct plant_params p = cfg.plant;
    p.fr.static_up_n = 1.2 * p.fr.coulomb_up_n; /* hard breakaway */
    p.fr.static_down_n = 1.2 * p.fr.coulomb_down_n;
    p.substep_s = 1e-3;
    const double vl = 561 * FTMIN, h = 1e-3;
    assert_true(plant_substep(&p, 36 * INCH) == h); /* one substep per millisecond here */
    struct plant_state s0;
    plant_init_equilibrium(&p, &s0, 36 * INCH, 780 * PSI, vl);
    /* The strip accumulates at v^ = 0.3 in/s: the applied force rises at N A E v^ / L. */
    double v_hat = 0.3 * INCH;
    s0.v_e_mps = vl - p.n_spans * v_hat;
    s0.stuck = false;
    double f_rate = -p.n_spans * plant_tension_rate(&p, &s0); /* N/s, carriage at rest */
    double jerk = f_rate / p.m_c_kg;
    /* v(t) = v0 + a0 t + jerk t^2 / 2 has its minimum -v0 at t = h/2 and v(h) = v0; its first
     * zero is at (1 - 1/sqrt(2)) h/2. */
    double a0 = -jerk * 0.5 * h;
    double v0 = a0 * a0 / (4.0 * jerk);
    s0.v_c_mps = v0;
    set_applied(&p, &s0, p.fr.coulomb_up_n + p.fr.viscous_up_nspm * v0 + p.m_c_kg * a0);
    /* The force at the end is past Coulomb but short of breakaway, so once at rest it holds. */
    double f_end = p.fr.coulomb_up_n + p.m_c_kg * (a0 + jerk * h);
    assert_within(f_end, p.fr.coulomb_up_n, p.fr.static_up_n);
    struct plant_input in = {s0.x_v, vl, s0.v_e_mps};

    /* Reference: 10 us steps, the stick seen where it happens. */
    struct plant_params fine = p;
    fine.substep_s = 1e-5;
    struct plant_state r = s0;
    double t_stick = -1.0;
    for (int i = 0; i < 100; i++) {
        plant_advance(&fine, &r, &in, 1e-5);
        if (t_stick < 0.0 && r.stuck)
            t_stick = (i + 1) * 1e-5;
    }
    /* Inside the step, clear of its ends. */
    assert_within(t_stick, 0.1 * h, 0.5 * h);
    assert_true(r.stuck);
    assert_int_equal(r.events, 1);

    /* One 1 ms substep finds the same stick. */
    struct plant_state s = s0;
    plant_advance(&p, &s, &in, h);
    assert_int_equal(s.substeps, 1);
    assert_true(s.stuck);
    assert_int_equal(s.events, 1);
    assert_true(s.v_c_mps == 0.0);
    assert_above(s.x_c_m, s0.x_c_m);
    assert_near_lt(s.x_c_m, r.x_c_m, 1e-3 * (r.x_c_m - s0.x_c_m));
    assert_near_lt(s.t_c_n, r.t_c_n, 0.01 * LBF);
    double f = plant_applied_force(&p, &s);
    assert_within(f, p.fr.coulomb_up_n, p.fr.static_up_n);
    assert_near_lt(s.friction_n, f, 1e-6 * f); /* static friction carries it */
}

static void test_profile_returns(void **st)
{
    (void)st;
    struct profile pr;
    char err[128];
    assert_int_equal(profile_roll_change(&cfg.rc, 34, &pr, err, sizeof err), 0);
    assert_near_lt(profile_travel(&pr, 34), 0, 1e-9);
    assert_above(profile_max_rise(&pr, 34), 100 * INCH);
    /* The exit stops during BC and runs above the process speed during EF. */
    double tb = cfg.rc.t_start_s + cfg.rc.ab_s + 1.0;
    assert_true(profile_exit_ref(&pr, tb) == 0.0);
    double te = cfg.rc.t_start_s + cfg.rc.ab_s + cfg.rc.bc_s + cfg.rc.cd_s + cfg.rc.de_s + 1.0;
    assert_near_lt(profile_exit_ref(&pr, te), pr.v_p_mps + cfg.rc.overspeed_mps, 1e-12);
    /* Too fast an overspeed cannot pay the strip back in DE + FG alone. */
    struct roll_change_params bad = cfg.rc;
    bad.overspeed_mps = 100.0;
    assert_int_equal(profile_roll_change(&bad, 34, &pr, err, sizeof err), -1);
    assert_non_null(strstr(err, "overspeed"));
}

static void test_params_check(void **st)
{
    (void)st;
    char err[256];
    struct plant_params p = cfg.plant;
    assert_int_equal(plant_params_check(&p, err, sizeof err), 0);
    p.fr.static_up_n = 0.5 * p.fr.coulomb_up_n;
    assert_int_equal(plant_params_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "breakaway"));
    /* A long substep is shortened where the modes need it: omega h <= 1 on the carriage-on-strip
     * mode at the bottom stop (~650 rad/s) and on the idler chain of the span model. */
    p = cfg.plant;
    p.substep_s = 0.01;
    assert_int_equal(plant_params_check(&p, err, sizeof err), 0);
    double w_strip = sqrt(p.n_spans * p.strip_ae_n / (p.span_len_min_m * p.m_c_kg));
    assert_at_most(plant_substep(&p, 0.0), 1.0 / w_strip + 1e-12);
    assert_below(plant_substep(&p, 0.0), plant_substep(&p, 3.0)); /* longer spans, softer */
    p.model = PLANT_SPANS;
    double w_roll =
        2 * p.roll_radius_m * sqrt(p.strip_ae_n / (p.span_len_min_m * p.roll_inertia_kgm2));
    assert_at_most(plant_substep(&p, 0.0), 1.0 / w_roll + 1e-12);
    p.substep_s = 1e-5;
    assert_true(plant_substep(&p, 0.0) == 1e-5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_equilibrium_780psi),
        cmocka_unit_test(test_ae_terms_cancel),
        cmocka_unit_test(test_friction_opposes_motion),
        cmocka_unit_test(test_breakaway),
        cmocka_unit_test(test_end_stops),
        cmocka_unit_test(test_slack_strip),
        cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_event_location_converges),
        cmocka_unit_test(test_stick_inside_substep),
        cmocka_unit_test(test_profile_returns),
        cmocka_unit_test(test_params_check),
    };
    return accum_run_tests(tests, setup, NULL);
}
