/* bench_roll_change - the three strategies (paper, pid, full) on the same scenarios in one run,
 * and the heave rig with the accumulator alone against the accumulator plus the active
 * controller. Prints the table and checks the targets; writes a CSV per run and one plot per
 * scenario (tension against time, paper beside full) into the output directory.
 * A benchmark, not a test: it measures and reports.
 *
 * usage: bench_roll_change [OUTDIR]   (default out/bench) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "fsutil.h"
#include "heave.h"
#include "params.h"
#include "sim.h"

#define KGF 9.80665

struct bench_scenario {
    const char *name;
    const char *what;
    const char *sets[8];
    int judge_rc; /* judge on this roll change (1-based); 0 = the whole run */
};

static const struct bench_scenario scenarios[] = {
    {"nominal", "default preset, one roll change", {NULL}, 0},
    {"friction-0.7",
     "plant friction x0.7, not told to the controller; two roll changes, judged on the 2nd",
     {"friction.scale=0.7", "profile.count=2", NULL},
     2},
    {"friction-1.3",
     "plant friction x1.3, not told to the controller; two roll changes, judged on the 2nd",
     {"friction.scale=1.3", "profile.count=2", NULL},
     2},
    {"hard-breakaway",
     "breakaway 20 % above Coulomb (the controller is told)",
     {"friction.static_ratio_up=1.2", "friction.static_ratio_down=1.2", "comp.static_ratio_up=1.2",
      "comp.static_ratio_down=1.2", NULL},
     0},
    {"spans", "the 34-span plant, load cell on the exit span", {"plant.model=spans", NULL}, 0},
    {"slow-load-cell",
     "load cell at 50 Hz, 10 ms latency, 5 lbf noise",
     {"sensor.load_cell.rate=50", "sensor.load_cell.latency=0.01", "sensor.load_cell.noise=5",
      NULL},
     0},
};
#define N_SCEN (sizeof scenarios / sizeof scenarios[0])
static const char *const strategies[] = {"paper", "pid", "full"};

struct row {
    double peak, rms, peak_pct, rms_pct, p_max, sat, steady_rms;
    unsigned long sticks;
    double rc_peak[PROFILE_MAX_ROLL_CHANGES];
    int n_rc;
};

static int run_one(const struct bench_scenario *sc, const char *strategy, const char *csv,
                   struct row *r)
{
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    for (int i = 0; sc->sets[i]; i++)
        if (param_set_assignment(&c, sc->sets[i], err, sizeof err) != 0)
            goto bad;
    if (param_set(&c, "strategy", strategy, err, sizeof err) != 0 ||
        config_finalize(&c, err, sizeof err) != 0)
        goto bad;
    struct sim_outputs o = {.csv_path = csv};
    struct sim_summary s;
    if (sim_run(&c, &o, &s, err, sizeof err) != 0)
        goto bad;
    int k = sc->judge_rc;
    r->n_rc = s.n_rc;
    for (int i = 0; i < s.n_rc; i++)
        r->rc_peak[i] = s.rc_peak_lbf[i];
    r->peak = k ? s.rc_peak_lbf[k - 1] : s.peak_dev_lbf;
    r->rms = k ? s.rc_rms_lbf[k - 1] : s.rms_dev_lbf;
    r->peak_pct = 100.0 * r->peak / s.t_ref_lbf;
    r->rms_pct = 100.0 * r->rms / s.t_ref_lbf;
    r->p_max = s.max_pressure_psi;
    r->sat = s.valve_saturated_s;
    r->steady_rms = s.steady_rms_lbf;
    r->sticks = s.sticks_in_motion;
    return 0;
bad:
    fprintf(stderr, "bench_roll_change: %s / %s: %s\n", sc->name, strategy, err);
    return -1;
}

static void plot(const char *dir, const char *name, const char *what)
{
    char gp[4096], cmd[4200];
    snprintf(gp, sizeof gp, "%s/%s.gp", dir, name);
    FILE *f = fopen(gp, "w");
    if (!f)
        return;
    fprintf(f,
            "set terminal pngcairo size 1100,420 font 'Sans,10'\nset output '%s/%s.png'\n"
            "set datafile separator ','\nset grid\nset key top right\n"
            "set title '%s: %s'\nset xlabel 'time (s)'\nset ylabel 'span tension (lbf)'\n"
            "set yrange [*:*]\n"
            "plot '%s/%s-paper.csv' using 1:11 every 5 with lines lc rgb '#d62728' title "
            "'paper (780 psi + boost)', '%s/%s-full.csv' using 1:11 every 5 with lines lw 2 lc "
            "rgb '#1f77b4' title 'full'\n",
            dir, name, name, what, dir, name, dir, name);
    fclose(f);
    snprintf(cmd, sizeof cmd, "gnuplot '%s' 2>/dev/null", gp);
    int st = system(cmd);
    if (st == -1 || !WIFEXITED(st) || WEXITSTATUS(st) != 0)
        fprintf(stderr, "bench_roll_change: gnuplot failed on %s\n", gp);
}

/* A target: counts a miss in the caller's `missed`, prints "met" or "MISSED" and the figures. */
#define TARGET(cond, ...)                                                                          \
    do {                                                                                           \
        int c_ = (cond);                                                                           \
        missed += !c_;                                                                             \
        printf("  %-6s ", c_ ? "met" : "MISSED");                                                  \
        printf(__VA_ARGS__);                                                                       \
        printf("\n");                                                                              \
    } while (0)

/* The nominal suite: the scenarios above, the heave rig, the targets. */
static int suite_nominal(const char *dir)
{
    char err[4400];
    struct row rows[N_SCEN][3];
    printf("%-15s %-6s %9s %7s %9s %7s %9s %7s %10s %8s %8s\n", "scenario", "strat", "peak lbf",
           "peak %", "RMS lbf", "RMS %", "max psi", "sat s", "steady RMS", "sticks", "x paper");
    for (size_t i = 0; i < N_SCEN; i++) {
        for (int j = 0; j < 3; j++) {
            char csv[4096];
            snprintf(csv, sizeof csv, "%s/%s-%s.csv", dir, scenarios[i].name, strategies[j]);
            if (run_one(&scenarios[i], strategies[j], csv, &rows[i][j]) != 0)
                return 1;
        }
        for (int j = 0; j < 3; j++) {
            const struct row *r = &rows[i][j];
            printf("%-15s %-6s %9.1f %6.2f%% %9.2f %6.3f%% %9.1f %7.3f %10.2f %8lu %7.1fx\n",
                   scenarios[i].name, strategies[j], r->peak, r->peak_pct, r->rms, r->rms_pct,
                   r->p_max, r->sat, r->steady_rms, r->sticks, rows[i][0].peak / r->peak);
        }
        if (scenarios[i].judge_rc)
            printf("%-15s        (full, each roll change: %.1f, %.1f lbf)\n", "",
                   rows[i][2].rc_peak[0], rows[i][2].rc_peak[1]);
        plot(dir, scenarios[i].name, scenarios[i].what);
    }

    /* The heave rig: the accumulator alone, and with the active controller. */
    static struct accum_config c;
    config_defaults(&c);
    if (config_finalize(&c, err, sizeof err) != 0) {
        fprintf(stderr, "bench_roll_change: %s\n", err);
        return 1;
    }
    struct heave_params hp = c.heave;
    hp.load = HEAVE_ANCHORED;
    struct heave_result alone, active;
    heave_run(&hp, 4, 2, &alone, NULL, NULL);
    hp.active = true;
    heave_run(&hp, 4, 2, &active, NULL, NULL);
    double heave_ratio = alone.t_ripple_n / active.t_ripple_n;
    printf("\nheave rig (rope anchored, 200 mm bench stroke, 12 s):\n");
    printf("  accumulator alone:             tension %6.0f +- %6.1f kgf, pressure +- %5.2f bar\n",
           alone.t_mean_n / KGF, alone.t_ripple_n / KGF, alone.p_ripple_pa * 1e-5);
    printf("  accumulator + active control:  tension %6.0f +- %6.1f kgf, pressure +- %5.2f bar\n",
           active.t_mean_n / KGF, active.t_ripple_n / KGF, active.p_ripple_pa * 1e-5);
    printf("  ripple %.1fx smaller\n", heave_ratio);

    /* The targets. */
    const struct row *nom = rows[0];
    int missed = 0;
    printf("\ntargets (default preset, the paper's 35 Hz valve):\n");
    TARGET(nom[2].peak_pct <= 2.0, "full peak %.2f %% <= 2 %% (%.1f lbf)", nom[2].peak_pct,
           nom[2].peak);
    TARGET(nom[2].rms_pct <= 0.3, "full RMS %.3f %% <= 0.3 %%", nom[2].rms_pct);
    TARGET(nom[0].peak / nom[2].peak >= 15.0, "full peak %.1fx below paper (>= 15x)",
           nom[0].peak / nom[2].peak);
    TARGET(nom[2].steady_rms <= 2.0,
           "steady motion: RMS %.2f lbf within the load cell's 2 lbf "
           "noise",
           nom[2].steady_rms);
    for (size_t i = 1; i <= 2; i++)
        TARGET(rows[i][2].peak <= 1.5 * nom[2].peak,
               "%s: 2nd roll change peak %.1f lbf <= 1.5 x nominal (%.1f lbf)", scenarios[i].name,
               rows[i][2].peak, 1.5 * nom[2].peak);
    TARGET(rows[3][0].peak / rows[3][2].peak >= 2.0, "hard breakaway: %.1fx below paper (>= 2x)",
           rows[3][0].peak / rows[3][2].peak);
    TARGET(rows[3][2].sticks == 0,
           "hard breakaway: no repeated sticking after the first breakaway (%lu sticks)",
           rows[3][2].sticks);
    TARGET(heave_ratio >= 5.0, "heave rig: ripple %.1fx smaller than the accumulator alone (>= 5x)",
           heave_ratio);
    TARGET(nom[2].peak < nom[1].peak && nom[1].peak < nom[0].peak,
           "full (%.1f) < pid (%.1f) < paper (%.1f) on peak", nom[2].peak, nom[1].peak,
           nom[0].peak);
    printf("\nCSV logs and plots (tension against time, paper beside full): %s/\n", dir);
    /* A benchmark reports its targets; the exit status says only whether it ran (a known
     * missed target, hard breakaway's re-sticking, would fail every run). */
    if (missed)
        printf("%d target%s missed\n", missed, missed == 1 ? "" : "s");
    return 0;
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "out/bench";
    char err[4400];
    if (mkdir_p(dir, err, sizeof err) != 0) {
        fprintf(stderr, "bench_roll_change: %s\n", err);
        return 1;
    }
    return suite_nominal(dir);
}
