/* The papers reproduced from the presets: seed 000's static figures within 3 %, and Table I by
 * simulation (each row within 30 lbf, the slope within 10 %). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "check.h"
#include "paper.h"

static struct accum_config cfg;

static int setup(void **st)
{
    (void)st;
    char err[256];
    config_defaults(&cfg);
    return config_finalize(&cfg, err, sizeof err);
}

static void test_static_figures(void **st)
{
    (void)st;
    struct paper_line l[PAPER_MAX_LINES];
    int n = paper_static_000(&cfg, l, PAPER_MAX_LINES);
    int checked = 0;
    for (int i = 0; i < n; i++) {
        double rel = fabs(l[i].ours - l[i].paper) / fabs(l[i].paper);
        printf("# %-52s paper %10.5g ours %10.5g %s (%.1f %%)\n", l[i].what, l[i].paper, l[i].ours,
               l[i].unit, 100 * rel);
        if (!l[i].checked)
            continue;
        checked++;
        if (rel > 0.03)
            fail_msg("%s: ours %g vs paper %g (%.1f %%)", l[i].what, l[i].ours, l[i].paper,
                     100 * rel);
    }
    assert_true(checked >= 10);
}

static void test_table1(void **st)
{
    (void)st;
    struct table1_result t;
    char err[256];
    assert_int_equal(paper_table1(&cfg, &t, err, sizeof err), 0);
    for (int i = 0; i < TABLE1_ROWS; i++) {
        printf("# boost %3.0f psi: paper %+5.0f lbf, ours %+7.1f lbf\n", table1_boost_psi[i],
               table1_dt_lbf[i], t.sim_dt_lbf[i]);
        if (fabs(t.sim_dt_lbf[i] - table1_dt_lbf[i]) > 30.0)
            fail_msg("row %d (boost %g psi): %g vs %g lbf", i, table1_boost_psi[i], t.sim_dt_lbf[i],
                     table1_dt_lbf[i]);
    }
    assert_near_lt(t.slope_paper, 2.07, 0.01);
    assert_below(fabs(t.slope_sim - t.slope_paper) / t.slope_paper, 0.10);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_static_figures),
        cmocka_unit_test(test_table1),
    };
    return accum_run_tests(tests, setup, NULL);
}
