/* Closed loop through the sim HAL and the runner: the roll change completes and the carriage
 * returns; the model-based strategy beats the paper's practice; runs are bit-identical. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "params.h"
#include "sim.h"
#include "sim_fixture.h"

/* The sim on the defaults with the assignments sets, its CSV and JSON written where asked (NULL:
 * not). */
static void run(const char *const *sets, const char *csv, const char *json, struct sim_summary *sum)
{
    static struct accum_config cfg;
    fx_config(&cfg, sets);
    struct sim_outputs o = {.csv_path = csv, .json_path = json};
    fx_sim_run(&cfg, &o, sum);
}

/* The default roll change with the full strategy (its summary also in model.json) or with the
 * paper's practice (paper.json), each run once, by whichever case needs it first: any case can
 * run alone. */
enum { MODEL, PAPER };
static const struct sim_summary *roll_change(int which)
{
    static const char *const strategy[2] = {"strategy=full", "strategy=paper"};
    static const char *const json[2] = {"model.json", "paper.json"};
    static struct sim_summary sum[2];
    static bool done[2];
    if (!done[which]) {
        run((const char *[]){strategy[which], NULL}, NULL, json[which], &sum[which]);
        done[which] = true;
    }
    return &sum[which];
}

static void test_roll_change_completes_and_returns(void **st)
{
    (void)st;
    struct sim_summary model_sum = *roll_change(MODEL);
    assert_above(model_sum.carriage_max_rise_in, 100.0);
    assert_near_lt(model_sum.carriage_return_error_in, 0, 1.0);
    assert_above(model_sum.sim_seconds, 150.0);
    /* The JSON summary carries the keys docs/accumctl.md promises. */
    FILE *f = fopen("model.json", "r");
    assert_non_null(f);
    char buf[4096];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = '\0';
    fclose(f);
    const char *keys[] = {"peak_dev_lbf",
                          "rms_dev_lbf",
                          "peak_dev_pct",
                          "rms_dev_pct",
                          "max_pressure_psi",
                          "valve_saturated_s",
                          "carriage_return_error_in",
                          "sim_seconds",
                          "wall_seconds"};
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
        if (!strstr(buf, keys[i]))
            fail_msg("JSON summary lacks %s", keys[i]);
}

static void test_model_beats_paper(void **st)
{
    (void)st;
    struct sim_summary model_sum = *roll_change(MODEL), paper_sum = *roll_change(PAPER);
    assert_near_lt(paper_sum.carriage_return_error_in, 0, 1.0);
    /* The paper's practice drops hundreds of lbf (Table I: 319 lbs with no boost). */
    assert_above(paper_sum.peak_dev_lbf, 200.0);
    assert_below(model_sum.peak_dev_lbf, paper_sum.peak_dev_lbf);
    assert_below(model_sum.rms_dev_lbf, paper_sum.rms_dev_lbf);
    printf("# peak_dev_lbf: model %.1f, paper %.1f\n", model_sum.peak_dev_lbf,
           paper_sum.peak_dev_lbf);
}

static int files_equal(const char *a, const char *b, long *size)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    if (!fa || !fb)
        return -1;
    int eq = 1, ca, cb;
    *size = 0;
    do {
        ca = fgetc(fa);
        cb = fgetc(fb);
        if (ca != cb)
            eq = 0;
        (*size)++;
    } while (ca != EOF && cb != EOF && eq);
    fclose(fa);
    fclose(fb);
    return eq;
}

static void test_bit_identical(void **st)
{
    (void)st;
    struct sim_summary s;
    const char *sets[] = {"sim.csv_decimation=1", NULL};
    run(sets, "run_a.csv", NULL, &s);
    run(sets, "run_b.csv", NULL, &s);
    long size = 0;
    assert_int_equal(files_equal("run_a.csv", "run_b.csv", &size), 1);
    assert_true(size > 1000000);
    /* A different noise seed changes the log: the comparison can fail. */
    const char *sets_c[] = {"sim.csv_decimation=1", "sim.seed=2", NULL};
    run(sets_c, "run_c.csv", NULL, &s);
    assert_int_equal(files_equal("run_a.csv", "run_c.csv", &size), 0);
    remove("run_a.csv");
    remove("run_b.csv");
    remove("run_c.csv");
}

static void test_hold_at_780psi(void **st)
{
    (void)st;
    struct sim_summary s;
    run((const char *[]){"strategy=paper", "sim.scenario=hold", NULL}, NULL, NULL, &s);
    assert_near(s.min_tension_lbf, 1165.8, 0.5);
    assert_near(s.max_tension_lbf, 1165.8, 0.5);
    assert_near_lt(s.carriage_return_error_in, 0, 0.01);
}

/* The tension loop follows a set-point step while the carriage rises steadily. */
static void test_step_tracks(void **st)
{
    (void)st;
    struct sim_summary s;
    run((const char *[]){"sim.scenario=step", "sim.csv_decimation=1", NULL}, "step.csv", NULL, &s);
    FILE *f = fopen("step.csv", "r");
    assert_non_null(f);
    char line[512], last[512] = "";
    double sum = 0.0;
    int n = 0;
    while (fgets(line, sizeof line, f)) {
        double t, tt;
        if (sscanf(line, "%lf,%*f,%*f,%*f,%*f,%*f,%*f,%*f,%*f,%*f,%lf", &t, &tt) == 2 && t > 18.0) {
            sum += tt;
            n++;
        }
        strcpy(last, line);
    }
    fclose(f);
    remove("step.csv");
    assert_true(n > 100);
    double mean = sum / n;
    assert_near_lt(mean, 1165.8 + 100.0, 5.0);
}

static void test_slow_noisy_load_cell(void **st)
{
    (void)st;
    struct sim_summary s;
    /* A 50 Hz load cell with 10 ms latency and more noise: the run still completes, returns,
     * and the model-based strategy still beats the paper's practice. */
    run((const char *[]){"sensor.load_cell.rate=50", "sensor.load_cell.latency=0.01",
                         "sensor.load_cell.noise=5", NULL},
        NULL, NULL, &s);
    assert_near_lt(s.carriage_return_error_in, 0, 1.0);
    assert_below(s.peak_dev_lbf, roll_change(PAPER)->peak_dev_lbf);
}

/* A signal configured on Modbus reaches the sim's controller as the backend polls it: the
 * pressure at modbus.pressure.rate = 100 Hz changes at most every 10th tick of 1 ms, and the
 * summary says so. Without Modbus, it is read every tick. */
/* Calls fn on every value of a column of the sim's CSV; the number of rows, or -1. */
static int for_column(const char *csv, const char *col, void (*fn)(void *, double), void *user)
{
    FILE *f = fopen(csv, "r");
    if (!f)
        return -1;
    char line[4096];
    int idx = -1, n = 0;
    if (fgets(line, sizeof line, f)) {
        int k = 0;
        for (char *tok = strtok(line, ",\n"); tok; tok = strtok(NULL, ",\n"), k++)
            if (!strcmp(tok, col))
                idx = k;
    }
    while (idx >= 0 && fgets(line, sizeof line, f)) {
        int k = 0;
        for (char *tok = strtok(line, ",\n"); tok; tok = strtok(NULL, ",\n"), k++) {
            if (k == idx) {
                fn(user, atof(tok));
                n++;
                break;
            }
        }
    }
    fclose(f);
    return idx < 0 ? -1 : n;
}

struct changes {
    int n;
    double prev;
};

static void count_one(void *user, double v)
{
    struct changes *c = user;
    if (!isnan(c->prev) && v != c->prev)
        c->n++;
    c->prev = v;
}

static int count_changes(const char *csv, const char *col, int *rows)
{
    struct changes c = {0, NAN};
    *rows = for_column(csv, col, count_one, &c);
    return *rows < 0 ? -1 : c.n;
}

static void test_modbus_polls_modelled(void **st)
{
    (void)st;
    struct sim_summary s;
    const char *csv = "polls.csv";
    run((const char *[]){"modbus.pressure.enabled=on", "modbus.pressure.rate=100",
                         "sim.csv_decimation=1", "sim.scenario=hold", NULL},
        csv, NULL, &s);
    assert_non_null(strstr(s.polled, "pressure 100 Hz"));
    int rows = 0, changes = count_changes(csv, "p_meas_psi", &rows);
    assert_true(rows > 1000);
    assert_true(changes > rows / 20);      /* it does move (noise) */
    assert_true(changes <= rows / 10 + 1); /* but only at the polls */
    run((const char *[]){"sim.csv_decimation=1", "sim.scenario=hold", NULL}, csv, NULL, &s);
    assert_string_equal(s.polled, "");
    changes = count_changes(csv, "p_meas_psi", &rows);
    assert_true(changes > rows / 2);
    remove(csv);
}

/* The smallest and largest value of a column of the sim's CSV; the number of rows, or -1. */
struct range {
    double lo, hi;
};

static void range_one(void *user, double v)
{
    struct range *r = user;
    r->lo = v < r->lo ? v : r->lo;
    r->hi = v > r->hi ? v : r->hi;
}

static int col_range(const char *csv, const char *col, double *lo, double *hi)
{
    struct range r = {INFINITY, -INFINITY};
    int n = for_column(csv, col, range_one, &r);
    *lo = r.lo;
    *hi = r.hi;
    return n;
}

/* The loops' start is bumpless for the plant: they take over from the model's feedforward (the
 * spool that balances the leakage), not from the amplifier's centred spool, also when enabled
 * on their very first tick. Started from the centre, the pressure fell 17 psi in the first
 * 0.15 s, the carriage settled in its stiction band and the tension stayed 11.6 lbf low until
 * the first roll change (here: the pressure over Modbus at 200 Hz with the gains for it, as the
 * closed loop over the buses runs). */
static void test_bumpless_start(void **st)
{
    (void)st;
    struct sim_summary s;
    const char *csv = "start.csv";
    run((const char *[]){"modbus.pressure.enabled=on", "modbus.pressure.rate=200", "pid.kp=0.0003",
                         "pid.ki=0.003", "sim.scenario=hold", "sim.hold_time=3",
                         "sim.csv_decimation=1", "comp.probe=off", NULL},
        csv, NULL, &s);
    double t_lo, t_hi, p_lo, p_hi, u_lo, u_hi;
    assert_true(col_range(csv, "t_true_lbf", &t_lo, &t_hi) > 2900);
    assert_true(col_range(csv, "p_c_psi", &p_lo, &p_hi) > 2900);
    assert_true(col_range(csv, "spool_cmd", &u_lo, &u_hi) > 2900);
    print_message("start: tension %.2f .. %.2f lbf, pressure %.2f .. %.2f psi, spool %.4f .. "
                  "%.4f\n",
                  t_lo, t_hi, p_lo, p_hi, u_lo, u_hi);
    assert_below(t_hi - t_lo, 0.5);
    assert_above(p_lo, 779.0);
    assert_below(p_hi, 781.5);
    assert_above(u_lo, 0.005); /* from the first tick: never the centre */
    remove(csv);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roll_change_completes_and_returns),
        cmocka_unit_test(test_model_beats_paper),
        cmocka_unit_test(test_bit_identical),
        cmocka_unit_test(test_hold_at_780psi),
        cmocka_unit_test(test_step_tracks),
        cmocka_unit_test(test_slow_noisy_load_cell),
        cmocka_unit_test(test_modbus_polls_modelled),
        cmocka_unit_test(test_bumpless_start),
    };
    return accum_run_tests(tests, NULL, NULL);
}
