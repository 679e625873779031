/* The integrator's convergence on every shipped preset: the default roll change with the full
 * strategy at the default substep and at half of it gives the same peak tension deviation
 * within 0.5 lbf. A stick lost or found by the step alone moves the peak by far more, so this
 * also checks that the stick and breakaway instants do not depend on the step. */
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

/* The roll change on preset `name`, with the plant's substep scaled by substep_scale. */
static void run(const char *name, double substep_scale, struct sim_summary *s)
{
    static struct accum_config c;
    fx_defaults(&c, name);
    fx_set(&c, (const char *[]){"strategy=full", NULL});
    fx_finalize(&c);
    c.plant.substep_s *= substep_scale;
    fx_sim_run(&c, NULL, s);
}

static void test_step_halving_every_preset(void **st)
{
    (void)st;
    int n = config_preset_count();
    assert_true(n >= 1);
    for (int i = 0; i < n; i++) {
        const char *name = config_preset_name(i);
        struct sim_summary a, b;
        run(name, 1.0, &a);
        run(name, 0.5, &b);
        double d = fabs(a.peak_dev_lbf - b.peak_dev_lbf);
        printf("%-22s peak %8.3f lbf, at half the substep %8.3f lbf (change %.3f); sticks in "
               "motion %lu / %lu\n",
               name, a.peak_dev_lbf, b.peak_dev_lbf, d, a.sticks_in_motion, b.sticks_in_motion);
        assert_above(a.peak_dev_lbf, 0.0);
        assert_true(isfinite(a.peak_dev_lbf));
        assert_below(d, 0.5);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_step_halving_every_preset),
    };
    return accum_run_tests(tests, NULL, NULL);
}
