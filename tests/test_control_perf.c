/* Control performance, as bounds on closed-loop results (not timings): the full strategy's
 * peak on the nominal roll change below 2 %; full better than pid better than paper; the
 * adaptive estimates converging on a 30 % friction mismatch; and gain scheduling and the
 * square-root linearisation each measurably helping. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>

#include "check.h"
#include "params.h"
#include "sim.h"
#include "sim_fixture.h"

/* The sim on the defaults with the assignments sets. */
static void run(const char *const *sets, struct sim_summary *s)
{
    static struct accum_config c;
    fx_config(&c, sets);
    fx_sim_run(&c, NULL, s);
}

static void test_full_below_two_percent(void **st)
{
    (void)st;
    struct sim_summary s;
    run(NULL, &s);
    printf("# full, nominal: peak %.1f lbf (%.2f %%), RMS %.2f lbf (%.3f %%), steady %.2f lbf\n",
           s.peak_dev_lbf, s.peak_dev_pct, s.rms_dev_lbf, s.rms_dev_pct, s.steady_rms_lbf);
    assert_below(s.peak_dev_pct, 2.0);
    assert_below(s.rms_dev_pct, 0.3);
    assert_below(s.steady_rms_lbf, 2.0); /* within the load cell's noise */
}

static void test_full_beats_pid_beats_paper(void **st)
{
    (void)st;
    struct sim_summary f, p, pa;
    run((const char *[]){"strategy=full", NULL}, &f);
    run((const char *[]){"strategy=pid", NULL}, &p);
    run((const char *[]){"strategy=paper", NULL}, &pa);
    printf("# peak: full %.1f, pid %.1f, paper %.1f lbf\n", f.peak_dev_lbf, p.peak_dev_lbf,
           pa.peak_dev_lbf);
    assert_below(f.peak_dev_lbf, p.peak_dev_lbf);
    assert_below(p.peak_dev_lbf, pa.peak_dev_lbf);
    assert_below(f.rms_dev_lbf, p.rms_dev_lbf);
    assert_below(p.rms_dev_lbf, pa.rms_dev_lbf);
    assert_at_least(pa.peak_dev_lbf / f.peak_dev_lbf, 15.0);
}

/* The plant's friction 30 % off, not told to the controller: the estimates move to it, and the
 * second roll change is far better than the first. Steady motion shows the load and the friction
 * of a direction only together (load + friction up, load - friction down), so those two sums are
 * what must converge. */
static void test_adaptation_converges(void **st)
{
    (void)st;
    const double scale[2] = {0.7, 1.3};
    for (int k = 0; k < 2; k++) {
        char s1[64];
        snprintf(s1, sizeof s1, "friction.scale=%g", scale[k]);
        struct sim_summary s;
        run((const char *[]){s1, "profile.count=2", NULL}, &s);
        /* What the plant has at the speeds the estimate learns at: Coulomb plus the viscous
         * part the estimate lacks (the controller keeps its own viscous term). */
        double v_up = 3.3, v_dn = 150.0 * 12.0 / 60.0 / 34.0; /* in/s */
        double true_up = 10900 * scale[k] + 150 * (scale[k] - 1.0) * v_up;
        double true_dn = 800 * scale[k] + 100 * (scale[k] - 1.0) * v_dn;
        double est_up = s.load_est_lbf + s.fc_up_est_lbf;
        double est_dn = s.load_est_lbf - s.fc_down_est_lbf;
        printf("# friction x%.1f: load + up %.0f (true %.0f, start 10900), load - down %.0f (true "
               "%.0f, start -800); peaks %.1f then %.1f lbf\n",
               scale[k], est_up, true_up, est_dn, -true_dn, s.rc_peak_lbf[0], s.rc_peak_lbf[1]);
        assert_near_lt(est_up, true_up, 0.05 * true_up);
        assert_near_lt(est_dn, -true_dn, 0.10 * true_dn);
        assert_below(s.rc_peak_lbf[1], 26.0); /* 1.5 x the nominal ~17 lbf */
    }
    /* Without adaptation the second roll change is no better. */
    struct sim_summary n;
    run((const char *[]){"friction.scale=1.3", "profile.count=2", "comp.adapt=0", NULL}, &n);
    assert_above(n.rc_peak_lbf[1], 2.0 * 26.0);
}

static void test_scheduling_and_linearisation_help(void **st)
{
    (void)st;
    struct sim_summary all, no_sched, no_lin;
    run(NULL, &all);
    run((const char *[]){"comp.sched=0", NULL}, &no_sched);
    run((const char *[]){"comp.lin=0", NULL}, &no_lin);
    printf("# peak / RMS: all %.1f / %.2f, no scheduling %.1f / %.2f, no linearisation %.1f / "
           "%.2f lbf\n",
           all.peak_dev_lbf, all.rms_dev_lbf, no_sched.peak_dev_lbf, no_sched.rms_dev_lbf,
           no_lin.peak_dev_lbf, no_lin.rms_dev_lbf);
    /* Each measurably helps: at least 10 % on peak or RMS. */
    assert_true(no_sched.peak_dev_lbf > 1.1 * all.peak_dev_lbf ||
                no_sched.rms_dev_lbf > 1.1 * all.rms_dev_lbf);
    assert_true(no_lin.peak_dev_lbf > 1.1 * all.peak_dev_lbf ||
                no_lin.rms_dev_lbf > 1.1 * all.rms_dev_lbf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_full_below_two_percent),
        cmocka_unit_test(test_full_beats_pid_beats_paper),
        cmocka_unit_test(test_adaptation_converges),
        cmocka_unit_test(test_scheduling_and_linearisation_help),
    };
    return accum_run_tests(tests, NULL, NULL);
}
