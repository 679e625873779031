/* The full strategy on conditions a real line has and the controller is not told: a pressure
 * transmitter that is slow and late, a model that is off, a valve that saturates. Each case is
 * a lock-step run of three roll changes, judged on each roll change's peak deviation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "sim.h"

/* Three roll changes with the sets applied over the defaults; 0 or fails. */
static void run(const char *const *sets, struct sim_summary *sum)
{
    static struct accum_config cfg;
    char err[512];
    config_defaults(&cfg);
    if (param_set_assignment(&cfg, "profile.count=3", err, sizeof err) != 0)
        fail_msg("%s", err);
    for (int i = 0; sets[i]; i++)
        if (param_set_assignment(&cfg, sets[i], err, sizeof err) != 0)
            fail_msg("%s", err);
    if (config_finalize(&cfg, err, sizeof err) != 0)
        fail_msg("%s", err);
    struct sim_outputs o = {0};
    if (sim_run(&cfg, &o, sum, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(sum->n_rc, 3);
}

static double worst(const struct sim_summary *s, int from_rc)
{
    double w = 0.0;
    for (int i = from_rc - 1; i < s->n_rc; i++)
        w = s->rc_peak_lbf[i] > w ? s->rc_peak_lbf[i] : w;
    return w;
}

/* A 100 Hz transmitter whose readings are 10 ms old: the predictor closes the pressure loop on
 * the pressure now, and the roll change stays near the nominal one; without it the loop rings
 * at every turn-round. */
static void test_late_pressure(void **st)
{
    (void)st;
    struct sim_summary on, off;
    run((const char *[]){"sensor.pressure.rate=100", "sensor.pressure.latency=0.01", NULL}, &on);
    run((const char *[]){"sensor.pressure.rate=100", "sensor.pressure.latency=0.01",
                         "comp.predict=off", NULL},
        &off);
    print_message("100 Hz, 10 ms: peak %.1f lbf predicted, %.1f lbf not\n", worst(&on, 1),
                  worst(&off, 1));
    assert_true(worst(&on, 1) <= 35.0);
    assert_true(worst(&off, 1) > 3.0 * worst(&on, 1));
    /* 50 Hz and 20 ms: within the default age limit, no sustained oscillation (the steady
     * motion's RMS stays at the noise's level). */
    struct sim_summary slow;
    run((const char *[]){"sensor.pressure.rate=50", "sensor.pressure.latency=0.02", NULL}, &slow);
    print_message("50 Hz, 20 ms: peak %.1f lbf, steady RMS %.2f lbf, faults '%s'\n",
                  worst(&slow, 1), slow.steady_rms_lbf, slow.faults);
    assert_true(worst(&slow, 1) <= 60.0);
    assert_true(slow.steady_rms_lbf <= 3.0);
    assert_string_equal(slow.faults, "");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_late_pressure),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
