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

#include "check.h"
#include "params.h"
#include "sim.h"
#include "sim_fixture.h"

/* Three roll changes with the sets applied over the defaults. */
static void run(const char *const *sets, struct sim_summary *sum)
{
    static struct accum_config cfg;
    fx_defaults(&cfg, NULL);
    fx_set(&cfg, (const char *[]){"profile.count=3", NULL});
    fx_set(&cfg, sets);
    fx_finalize(&cfg);
    fx_sim_run(&cfg, NULL, sum);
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
    assert_at_most(worst(&on, 1), 35.0);
    assert_above(worst(&off, 1), 3.0 * worst(&on, 1));
    /* 50 Hz and 20 ms: within the default age limit, no sustained oscillation (the steady
     * motion's RMS stays at the noise's level). */
    struct sim_summary slow;
    run((const char *[]){"sensor.pressure.rate=50", "sensor.pressure.latency=0.02", NULL}, &slow);
    print_message("50 Hz, 20 ms: peak %.1f lbf, steady RMS %.2f lbf, faults '%s'\n",
                  worst(&slow, 1), slow.steady_rms_lbf, slow.faults);
    assert_at_most(worst(&slow, 1), 60.0);
    assert_at_most(slow.steady_rms_lbf, 3.0);
    assert_string_equal(slow.faults, "");
}

/* The model wrong, the plant changed, none of it told to the controller: 30 spans where it
 * believes 34, a carriage 10 % heavier, friction at 0.3, 1.5 and 2 times its estimate, a valve
 * passing 20 % more or less than its data, a valve at 20 or 25 Hz modelled at 35, oil half as
 * stiff. The probe at rest measures the forces that start the carriage before the first motion,
 * the adaptation follows from there, the pressure's fast transients give the valve's flow gain
 * and its actual spool its speed, the reference model asks no more than the valve can give, and
 * at rest the pressure waits in the middle of the static band: every roll change stays within
 * bounds far below the paper's practice. Without the probe the first roll change jolts; without
 * the flow gain, the valve's speed or the rate limit the pre-load's step overshoots on every roll
 * change; without the park, the wide band's slew costs every start. */
static void test_wrong_model(void **st)
{
    (void)st;
    /* each case with the piece it needs most, and what that piece is worth there: on RC1 (a
     * ratio) or on RC3 (lbf) */
    static const struct {
        const char *set;
        double rc1, rc3;
        const char *off;
        double rc1_ratio, rc3_gain;
    } cases[] = {
        {"plant.n_spans=30", 100.0, 30.0, "comp.probe=off", 1.3, 0.0},
        {"plant.carriage_weight=17747.4", 100.0, 30.0, "comp.probe=off", 1.3, 0.0},
        {"friction.scale=0.3", 120.0, 25.0, "comp.probe=off", 1.3, 0.0},
        {"friction.scale=1.5", 120.0, 25.0, "comp.park=off", 0.0, 3.0},
        {"friction.scale=2", 120.0, 40.0, "comp.probe=off", 1.3, 0.0},
        {"valve.q_full=354", 100.0, 30.0, "comp.flow_gain_id=off", 0.0, 5.0},
        {"valve.q_full=236", 100.0, 30.0, "comp.flow_gain_id=off", 0.0, 0.0},
        {"valve.fn=20", 100.0, 30.0, "comp.valve_id=off", 0.0, 5.0},
        {"valve.fn=25", 100.0, 30.0, "comp.valve_id=off", 0.0, 5.0},
        {"plant.beta=75000", 100.0, 30.0, "comp.ref_model_rate=0", 0.0, 5.0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct sim_summary s, np;
        run((const char *[]){cases[i].set, NULL}, &s);
        const char *off = cases[i].off;
        run((const char *[]){cases[i].set, off, NULL}, &np);
        print_message("%s: RC1 %.1f, RC3 %.1f lbf (%s: RC1 %.1f, RC3 %.1f)\n", cases[i].set,
                      s.rc_peak_lbf[0], s.rc_peak_lbf[2], off, np.rc_peak_lbf[0],
                      np.rc_peak_lbf[2]);
        assert_at_most(s.rc_peak_lbf[0], cases[i].rc1);
        assert_at_most(s.rc_peak_lbf[2], cases[i].rc3);
        if (cases[i].rc3_gain > 0.0)
            assert_above(np.rc_peak_lbf[2], s.rc_peak_lbf[2] + cases[i].rc3_gain);
        if (cases[i].rc1_ratio > 0.0)
            assert_above(np.rc_peak_lbf[0], cases[i].rc1_ratio * s.rc_peak_lbf[0]);
        /* and without it no better on the third */
        assert_at_least(np.rc_peak_lbf[2], s.rc_peak_lbf[2] - 1.0);
    }
}

/* The probe at rest, on the nominal line: its walk moves the tension a few lbf and leaves it
 * at the set-point; the first roll change is no worse for it. */
static void test_probe_bump(void **st)
{
    (void)st;
    static struct accum_config cfg;
    fx_config(&cfg, (const char *[]){"sim.csv_decimation=1", NULL});
    const char *csv = "probe.csv";
    struct sim_outputs o = {.csv_path = csv};
    struct sim_summary s;
    fx_sim_run(&cfg, &o, &s);
    FILE *f = fopen(csv, "r");
    assert_non_null(f);
    char line[1024];
    assert_non_null(fgets(line, sizeof line, f)); /* header: t_true_lbf is column 11 */
    double lo = 1e9, hi = -1e9, at_a = NAN, p_hi = 0.0;
    while (fgets(line, sizeof line, f)) {
        double v[11];
        char *q = line;
        for (int k = 0; k < 11; k++) {
            v[k] = strtod(q, &q);
            if (*q == ',')
                q++;
        }
        if (v[0] >= 2.0) {
            at_a = v[10];
            break;
        }
        lo = v[10] < lo ? v[10] : lo;
        hi = v[10] > hi ? v[10] : hi;
        p_hi = v[6] > p_hi ? v[6] : p_hi;
    }
    fclose(f);
    remove(csv);
    double t_ref = s.t_ref_lbf;
    print_message("probe: tension %.1f .. %.1f lbf before A (set-point %.1f), %.1f at A; "
                  "pressure up to %.0f psi; RC1 %.1f lbf\n",
                  lo, hi, t_ref, at_a, p_hi, s.rc_peak_lbf[0]);
    assert_above(p_hi, 900.0); /* it walked up to the breakaway (780 + 155 psi) */
    assert_at_most(hi - t_ref, 20.0);
    assert_at_most(t_ref - lo, 20.0);
    assert_near(at_a, t_ref, 5.0);
    assert_at_most(s.rc_peak_lbf[0], 16.0);
}

/* The supply at 1000 psi: the valve saturates on the rise. The adaptation freezes while it does,
 * so it is no worse on than off, and the full strategy stays below the cascade alone. */
static void test_saturation(void **st)
{
    (void)st;
    struct sim_summary on, off, pid;
    run((const char *[]){"plant.p_supply=1000", NULL}, &on);
    run((const char *[]){"plant.p_supply=1000", "comp.adapt=off", NULL}, &off);
    run((const char *[]){"plant.p_supply=1000", "strategy=pid", NULL}, &pid);
    print_message("supply 1000 psi: full %.1f, without adaptation %.1f, pid %.1f lbf; valve "
                  "saturated %.1f s\n",
                  worst(&on, 1), worst(&off, 1), worst(&pid, 1), on.valve_saturated_s);
    assert_above(on.valve_saturated_s, 1.0); /* the condition is what it says */
    assert_at_most(worst(&on, 1), worst(&off, 1) + 1.0);
    assert_below(worst(&on, 1), 0.5 * worst(&pid, 1));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_late_pressure),
        cmocka_unit_test(test_wrong_model),
        cmocka_unit_test(test_probe_bump),
        cmocka_unit_test(test_saturation),
    };
    return accum_run_tests(tests, NULL, NULL);
}
