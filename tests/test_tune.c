/* accumctl tune on the sim: the relay finds the pressure loop's ultimate point; the gains it
 * suggests give a stable loop whose step response has the overshoot it promised; it refuses to
 * run at an end stop or with the pressure outside its limits; the tension loop is tuned while the
 * carriage moves and refused at rest. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "check.h"
#include "hal_sim.h"
#include "pid.h"
#include "sim.h"
#include "sim_fixture.h"
#include "tune.h"
#include "units.h"

static struct accum_config cfg;
static struct profile pr;

static struct hal_sim *make(double x_start_m, double p0_pa, struct hal *h)
{
    char err[256];
    fx_config(&cfg, NULL);
    assert_int_equal(profile_slow_exit(cfg.rc.v_process_mps, cfg.sim.step_slowdown_mps, 4.0, 2.0,
                                       60.0, &pr, err, sizeof err),
                     0);
    return fx_hal_sim(&cfg, &pr, x_start_m, p0_pa, h);
}

static void test_model_overshoot_function(void **st)
{
    (void)st;
    /* Integrator + delay under P alone: ~4 % overshoot at 65 deg of margin, ~16 % at 45. */
    double k = 1.0, tau = 0.01;
    double o65 = tune_model_overshoot(k, tau, (M_PI / 2 - 65 * M_PI / 180) / tau / k, 0.0);
    double o45 = tune_model_overshoot(k, tau, (M_PI / 2 - 45 * M_PI / 180) / tau / k, 0.0);
    printf("# model overshoot: %.2f %% at 65 deg, %.2f %% at 45 deg\n", o65, o45);
    assert_below(o65, o45);
    assert_within(o65, 0.1, 5.0);
    assert_within(o45, 15.0, 40.0);
}

static void test_pressure_step_has_promised_overshoot(void **st)
{
    (void)st;
    struct hal h;
    struct hal_sim *hs = make(0.9144, 780 * PSI, &h); /* 36 in, pid.x_ref */
    struct tune_opts o;
    tune_opts_default(&o);
    struct tune_result r;
    char err[256];
    assert_int_equal(tune_pressure(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), 0);
    printf("# relay: Ku %.4g 1/psi, Tu %.1f ms; kp %.4g, ki %.4g; promised overshoot %.1f %%\n",
           r.ku * PSI, r.tu_s * 1e3, r.kp * PSI, r.ki * PSI, r.overshoot_pct);
    assert_within(r.tu_s, 0.01, 0.2);
    /* The suggested PI on the valve, a 20 psi step of the set-point (the carriage stays held by
     * its friction: 20 psi is far inside the static band). */
    struct pid_coef pc = {.kp = r.kp, .ki = r.ki, .out_min = -1, .out_max = 1, .t_track_s = 0.05};
    struct pid_state ps;
    pid_reset(&ps);
    uint64_t next = h.clock.ops->now_ns(h.clock.be);
    uint64_t period = (uint64_t)llround(cfg.hal.tick_s * 1e9);
    struct hal_sample p;
    /* Start from the command the relay left (the spool itself still lags it): the downward
     * friction band is only ~11 psi wide, so a start from the lagging spool would move it. */
    double u = r.u0;
    double base = 0.0, peak = -INFINITY, final = 0.0;
    int n_base = 0, n_final = 0;
    const double step = 20 * PSI;
    for (int k = 0; k < 2500; k++) {
        next += period;
        h.clock.ops->wait_until(h.clock.be, next);
        h.pressure.ops->read(h.pressure.be, &p);
        double set = k < 500 ? r.p0_pa : r.p0_pa + step;
        u = pid_step(&pc, &ps, cfg.hal.tick_s, set, p.value, 0.0, true, u);
        h.valve.ops->write(h.valve.be, u);
        const struct plant_state *s = hal_sim_plant(hs);
        if (k >= 300 && k < 500) {
            base += s->p_c_pa;
            n_base++;
        }
        if (k >= 500 && s->p_c_pa > peak)
            peak = s->p_c_pa;
        if (k >= 2000) {
            final += s->p_c_pa;
            n_final++;
        }
        if (!s->stuck)
            fail_msg("the carriage moved at tick %d, t %.3f s, p %.1f psi, x %.4f m", k, s->time_s,
                     s->p_c_pa / PSI, s->x_c_m);
    }
    base /= n_base;
    final /= n_final;
    double rise = final - base;
    double overshoot = 100.0 * (peak - final) / rise;
    printf("# step: %.2f psi rise, measured overshoot %.1f %% (promised %.1f %%)\n", rise / PSI,
           overshoot, r.overshoot_pct);
    assert_near_lt(rise, step, 0.05 * step); /* it settles where asked: stable, no offset */
    assert_near_lt(overshoot, r.overshoot_pct, 5.0);
    hal_sim_destroy(hs);
}

static void test_refuses_where_unsafe(void **st)
{
    (void)st;
    struct hal h;
    struct tune_opts o;
    tune_opts_default(&o);
    struct tune_result r;
    char err[256];
    struct hal_sim *hs = make(0.0, 780 * PSI, &h); /* on the bottom stop */
    assert_int_equal(tune_pressure(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), -1);
    assert_non_null(strstr(err, "end stop"));
    hal_sim_destroy(hs);
    hs = make(0.9144, 1180 * PSI, &h); /* above p_ref_max */
    assert_int_equal(tune_pressure(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), -1);
    assert_non_null(strstr(err, "outside p_ref_min"));
    hal_sim_destroy(hs);
    /* The tension loop with the carriage at rest: refused. */
    hs = make(0.9144, 780 * PSI, &h);
    assert_int_equal(tune_pressure(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), 0);
    assert_int_equal(tune_tension(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), -1);
    assert_non_null(strstr(err, "moving"));
    hal_sim_destroy(hs);
}

/* The gains written for the full strategy keep the roll change stable. */
static void test_tuned_gains_run_the_roll_change(void **st)
{
    (void)st;
    struct hal h;
    struct hal_sim *hs = make(0.9144, 780 * PSI, &h);
    struct tune_opts o;
    tune_opts_default(&o);
    struct tune_result r;
    char err[256];
    assert_int_equal(tune_pressure(&h, cfg.hal.tick_s, &cfg, &o, &r, err, sizeof err), 0);
    hal_sim_destroy(hs);
    static struct accum_config c;
    fx_defaults(&c, NULL);
    c.ctl.pressure.kp = r.kp_ref;
    c.ctl.pressure.ki = r.ki_ref;
    fx_finalize(&c);
    struct sim_summary s;
    fx_sim_run(&c, NULL, &s);
    printf("# roll change with the tuned pressure gains: peak %.1f lbf, RMS %.2f lbf\n",
           s.peak_dev_lbf, s.rms_dev_lbf);
    assert_below(s.peak_dev_lbf, 60.0);
    assert_below(s.rms_dev_lbf, 3.0);
}

/* Both loops tuned on the sim as accumctl tune does it, the gains written into the preset, and its
 * roll change (three in a row) with the full strategy, and with the paper's practice. */
static void tune_and_run(const char *preset, struct tune_result *r, struct sim_summary *full,
                         struct sim_summary *paper)
{
    static struct accum_config c;
    char err[512];
    fx_defaults(&c, preset);
    fx_finalize(&c);
    if (tune_sim(&c, true, r, err, sizeof err) != 0)
        fail_msg("%s: %s", preset, err);
    assert_true(r->tension_done);
    printf("# %s: tension relay over %.1f .. %.1f in, smallest Ku %.4g psi/lbf at %.1f in; kp "
           "%.4g psi/lbf, ki %.4g psi/(lbf*s)\n",
           preset, r->x_t_start_m / INCH, r->x_t_end_m / INCH, r->ku_t * LBF / PSI, r->x_t_m / INCH,
           r->kp_t * LBF / PSI, r->ki_t * LBF / PSI);
    c.ctl.pressure.kp = r->kp_ref;
    c.ctl.pressure.ki = r->ki_ref;
    c.ctl.tension.kp = r->kp_t;
    c.ctl.tension.ki = r->ki_t;
    c.rc.count = 3;
    fx_finalize(&c);
    fx_sim_run(&c, NULL, full);
    c.ctl.strategy = CTL_STRATEGY_PAPER;
    fx_sim_run(&c, NULL, paper);
    printf("# %s: full peak %.1f lbf (%.2f %%), steady RMS %.2f lbf; paper peak %.1f lbf\n", preset,
           full->peak_dev_lbf, full->peak_dev_pct, full->steady_rms_lbf, paper->peak_dev_lbf);
}

/* The tension gains hold the roll change: the relay runs through the cascade's own pressure
 * loop and over the stroke the roll change uses. (Measured through a bare PI near the bottom of
 * the stroke, they made the default preset's roll change ring at the carriage-on-strip mode:
 * 476 lbf peak, 170 lbf RMS in steady motion.) */
static void test_tuned_tension_gains_hold_the_roll_change(void **st)
{
    (void)st;
    struct tune_result r;
    struct sim_summary full, paper;
    tune_and_run("alcoa", &r, &full, &paper);
    assert_above(r.x_t_m, r.x_t_start_m); /* the least stable place is up the stroke */
    assert_below(full.peak_dev_pct, 2.0);
    assert_below(full.steady_rms_lbf, 2.0);
    assert_below(full.peak_dev_lbf * 15.0, paper.peak_dev_lbf);
}

/* The second line's preset carries the gains tune gives it (re-run accumctl tune --preset
 * coil-line-16 --loop both and put its output in the preset if this fails), and with them its
 * roll change meets its targets: full within 3 % of t_ref, 10 x below the paper's practice. */
static void test_coil_line_gains_are_tunes(void **st)
{
    (void)st;
    static struct accum_config c;
    fx_defaults(&c, "coil-line-16");
    fx_finalize(&c);
    struct tune_result r;
    struct sim_summary full, paper;
    tune_and_run("coil-line-16", &r, &full, &paper);
    assert_near_rel(c.ctl.pressure.kp, r.kp_ref, 1e-3);
    assert_near_rel(c.ctl.pressure.ki, r.ki_ref, 1e-3);
    assert_near_rel(c.ctl.tension.kp, r.kp_t, 1e-3);
    assert_near_rel(c.ctl.tension.ki, r.ki_t, 1e-3);
    assert_at_most(full.peak_dev_pct, 3.0);
    assert_at_most(full.peak_dev_lbf * 10.0, paper.peak_dev_lbf);
    assert_int_equal(full.sticks_in_motion, 0);
}

/* A 100 Hz transmitter 10 ms late: the full strategy closes its pressure loop on the pressure
 * predicted to now, so the relay switches on that prediction too, and tune does not detune for a
 * dead time the loop never sees (a relay on the late reading measures it, and suggests about a
 * third of the gains). */
static void test_late_transmitter_tuned_for_the_predicted_loop(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    fx_config(&c,
              (const char *[]){"sensor.pressure.rate=100", "sensor.pressure.latency=0.01", NULL});
    struct tune_result r;
    if (tune_sim(&c, true, &r, err, sizeof err) != 0)
        fail_msg("%s", err);
    double kp0 = c.ctl.pressure.kp;
    c.ctl.pressure.kp = r.kp_ref;
    c.ctl.pressure.ki = r.ki_ref;
    c.ctl.tension.kp = r.kp_t;
    c.ctl.tension.ki = r.ki_t;
    c.rc.count = 3;
    fx_finalize(&c);
    struct sim_summary s;
    fx_sim_run(&c, NULL, &s);
    printf("# 100 Hz, 10 ms: pid.kp %.4g 1/psi (fresh-transmitter default %.4g); roll change peak "
           "%.1f lbf\n",
           r.kp_ref * PSI, kp0 * PSI, s.peak_dev_lbf);
    assert_above(r.kp_ref, 0.7 * kp0);
    assert_at_most(s.peak_dev_lbf, 25.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_model_overshoot_function),
        cmocka_unit_test(test_pressure_step_has_promised_overshoot),
        cmocka_unit_test(test_refuses_where_unsafe),
        cmocka_unit_test(test_tuned_gains_run_the_roll_change),
        cmocka_unit_test(test_tuned_tension_gains_hold_the_roll_change),
        cmocka_unit_test(test_coil_line_gains_are_tunes),
        cmocka_unit_test(test_late_transmitter_tuned_for_the_predicted_loop),
    };
    return accum_run_tests(tests, NULL, NULL);
}
