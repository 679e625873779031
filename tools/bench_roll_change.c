/* bench_roll_change - the three strategies (paper, pid, full) on the same scenarios in one run,
 * and the heave rig with the accumulator alone against the accumulator plus the active
 * controller. Prints the table and checks the targets; writes a CSV per run and one plot per
 * scenario (tension against time, paper beside full) into the output directory.
 * A benchmark, not a test: it measures and reports; the exit status says only whether it ran.
 *
 * --suite robust: the same three strategies on conditions set on the plant only (sensors,
 * spans, carriage weight, valve, bulk modulus, friction, supply, speed, and any preset of a line
 * other than ALCOA's), three roll changes each; per roll change peaks and RMS, the robustness
 * targets, and plots with CSV logs of the three conditions worst for full.
 *
 * --suite wiring: the full strategy on each wiring (Modbus or CANopen sensors, the valve in
 * spool or p/Q control) under a few plant conditions, and the wiring recommended.
 *
 * usage: bench_roll_change [--suite nominal|robust|wiring] [--set NAME=VALUE]... [OUTDIR]
 *        (default suite nominal; OUTDIR out/bench, out/robust or out/wiring) */
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fsutil.h"
#include "plot.h"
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
    char err[8400];
    struct plot_files pf;
    const char *gdir = pf.gdir;
    FILE *f = plot_script(&pf, dir, name, err, sizeof err);
    if (!f) {
        fprintf(stderr, "bench_roll_change: %s\n", err);
        return;
    }
    fprintf(f,
            "set terminal pngcairo size 1100,420 font 'Sans,10'\nset output '%s/%s.png'\n"
            "set datafile separator ','\nset grid\nset key top right\n"
            "set title '%s: %s'\nset xlabel 'time (s)'\nset ylabel 'span tension (lbf)'\n"
            "set yrange [*:*]\n"
            "plot '%s/%s-paper.csv' using 1:11 every 5 with lines lc rgb '#d62728' title "
            "'paper (780 psi + boost)', '%s/%s-full.csv' using 1:11 every 5 with lines lw 2 lc "
            "rgb '#1f77b4' title 'full'\n",
            gdir, name, name, what, gdir, name, gdir, name);
    /* A plot that fails is said, and the suite's figures stand: the plots are its extras. */
    const char *pngs[] = {pf.png};
    if (outfile_close(&pf.of, err, sizeof err) != 0 ||
        gnuplot_run(pf.gp, pngs, 1, true, err, sizeof err) != 0)
        fprintf(stderr, "bench_roll_change: %s\n", err);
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
    /* A benchmark reports its targets; the exit status says only whether it ran (a target
     * missed for a known limitation of the plant or the controller would fail every run). */
    if (missed)
        printf("%d target%s missed\n", missed, missed == 1 ? "" : "s");
    return 0;
}

/* The robust suite: each condition changes the plant only (plant.*, friction.*, valve.*,
 * sensor.*, profile.*); the controller keeps its defaults. Three roll changes a condition,
 * the three strategies on each; full's targets are the condition's own (0: none) plus, on every
 * condition, full no worse than pid and than paper / 5 from the second roll change on. */
#define ROBUST_RC 3 /* profile.count */
#define MAX_SETS  10

struct condition {
    const char *name;
    const char *what;
    const char *sets[MAX_SETS]; /* "name=value", up to a NULL */
    const char *preset;         /* applied before the sets (a second line's preset), or NULL */
    const char *alt_full;       /* one more full run with this setting, or NULL */
    /* full's targets; 0 or false: none */
    double rc1_peak_max, rc1_rms_max, rc3_peak_max; /* lbf */
    double peak_max;                                /* lbf, the peak over every roll change */
    bool no_oscillation;     /* RC3 RMS <= RC3 peak / 3, steady-motion RMS <= 2 lbf */
    bool vs_pid;             /* the peak over every roll change no higher than pid's */
    bool vs_alt;             /* the peak over every roll change no higher than alt_full's */
    double peak_pct_max;     /* % of the set-point, the peak over every roll change */
    double paper_factor_min; /* paper's peak / full's, over every roll change */
};

/* Groups of targets: a model mismatch (spans, weight, valve, bulk modulus) and a friction
 * change. */
#define MISMATCH   .rc1_peak_max = 100, .rc3_peak_max = 30
#define FRICTION   .rc1_peak_max = 120, .rc3_peak_max = 25
#define EVERY_ONLY .peak_max = 0 /* only the targets on every condition */

/* No apostrophes in `what`: it goes into gnuplot's single-quoted title. */
static const struct condition robust_conditions[] = {
    {"nominal",
     "the default preset, nothing changed",
     {NULL},
     .rc1_peak_max = 16,
     .rc1_rms_max = 0.6},
    {"p-100hz-10ms",
     "pressure transducer at 100 Hz with 10 ms latency",
     {"sensor.pressure.rate=100", "sensor.pressure.latency=0.01", NULL},
     .peak_max = 35},
    {"p-50hz-20ms",
     "pressure transducer at 50 Hz with 20 ms latency",
     {"sensor.pressure.rate=50", "sensor.pressure.latency=0.02", NULL},
     .peak_max = 60,
     .no_oscillation = true},
    {"spans-30", "30 strip spans (34 by default)", {"plant.n_spans=30", NULL}, MISMATCH},
    {"spans-38", "38 strip spans (34 by default)", {"plant.n_spans=38", NULL}, MISMATCH},
    {"heavy-10",
     "carriage 10 % heavier (16134 lbf x 1.1)",
     {"plant.carriage_weight=17747.4", NULL},
     MISMATCH},
    {"light-10",
     "carriage 10 % lighter (16134 lbf x 0.9)",
     {"plant.carriage_weight=14520.6", NULL},
     MISMATCH},
    {"flow+20", "valve flow 20 % above (295 in3/s x 1.2)", {"valve.q_full=354", NULL}, MISMATCH},
    {"flow-20", "valve flow 20 % below (295 in3/s x 0.8)", {"valve.q_full=236", NULL}, MISMATCH},
    {"valve-20hz", "valve spool at 20 Hz (35 Hz by default)", {"valve.fn=20", NULL}, MISMATCH},
    {"beta-0.5", "bulk modulus halved (75000 psi)", {"plant.beta=75000", NULL}, MISMATCH},
    {"friction-0.3", "plant friction x0.3", {"friction.scale=0.3", NULL}, FRICTION},
    {"friction-0.6", "plant friction x0.6", {"friction.scale=0.6", NULL}, FRICTION},
    {"friction-1.5", "plant friction x1.5", {"friction.scale=1.5", NULL}, FRICTION},
    {"friction-2.0", "plant friction x2", {"friction.scale=2.0", NULL}, FRICTION},
    {"supply-1000",
     "supply at 1000 psi (1200 by default)",
     {"plant.p_supply=1000", NULL},
     .alt_full = "comp.adapt=off",
     .vs_pid = true,
     .vs_alt = true},
    {"lc-20hz-noisy",
     "load cell at 20 Hz with 6 lbf noise (3x)",
     {"sensor.load_cell.rate=20", "sensor.load_cell.noise=6", NULL},
     EVERY_ONLY},
    {"speed-800",
     "process speed 800 ft/min (561 by default)",
     {"profile.v_process=800", NULL},
     EVERY_ONLY},
    {"exit-stop-1s",
     "the exit stops in 1 s (AB, 5 s by default)",
     {"profile.ab=1", NULL},
     EVERY_ONLY},
};
#define N_ROBUST         (sizeof robust_conditions / sizeof robust_conditions[0])
#define MAX_PRESET_CONDS 8

struct rres {
    int status; /* 0, or -1 with err */
    double rc_peak[ROBUST_RC], rc_rms[ROBUST_RC];
    double peak, t_ref, steady_rms;
    char err[300];
};

struct job {
    const struct condition *c;
    const char *strategy;
    const char *extra; /* one more setting after the condition's, or NULL */
    char csv[4096];    /* "" for none */
};

/* Settings from the command line, applied to every run of the robust suite after the preset
 * and before the condition's: a candidate change to the controller, tried on every condition. */
#define MAX_USER_SETS 32
static const char *user_sets[MAX_USER_SETS];
static int n_user_sets;

static void run_job(const struct job *jb, struct rres *r)
{
    static struct accum_config c;
    struct sim_summary s;
    memset(r, 0, sizeof *r);
    config_defaults(&c);
    if (jb->c->preset && config_apply_preset(&c, jb->c->preset, r->err, sizeof r->err) != 0)
        goto bad;
    char count[16];
    snprintf(count, sizeof count, "%d", ROBUST_RC);
    if (param_set(&c, "profile.count", count, r->err, sizeof r->err) != 0)
        goto bad;
    for (int i = 0; i < n_user_sets; i++)
        if (param_set_assignment(&c, user_sets[i], r->err, sizeof r->err) != 0)
            goto bad;
    for (int i = 0; i < MAX_SETS && jb->c->sets[i]; i++)
        if (param_set_assignment(&c, jb->c->sets[i], r->err, sizeof r->err) != 0)
            goto bad;
    if ((jb->extra && param_set_assignment(&c, jb->extra, r->err, sizeof r->err) != 0) ||
        param_set(&c, "strategy", jb->strategy, r->err, sizeof r->err) != 0 ||
        config_finalize(&c, r->err, sizeof r->err) != 0)
        goto bad;
    struct sim_outputs o = {.csv_path = jb->csv[0] ? jb->csv : NULL};
    if (sim_run(&c, &o, &s, r->err, sizeof r->err) != 0)
        goto bad;
    if (s.n_rc != ROBUST_RC) {
        snprintf(r->err, sizeof r->err, "%d roll changes run, %d asked for", s.n_rc, ROBUST_RC);
        goto bad;
    }
    for (int k = 0; k < ROBUST_RC; k++) {
        r->rc_peak[k] = s.rc_peak_lbf[k];
        r->rc_rms[k] = s.rc_rms_lbf[k];
    }
    r->peak = s.peak_dev_lbf;
    r->t_ref = s.t_ref_lbf;
    r->steady_rms = s.steady_rms_lbf;
    return;
bad:
    r->status = -1;
}

static int write_all(int fd, const void *buf, size_t n)
{
    const char *p = buf;
    while (n) {
        ssize_t k = write(fd, p, n);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1;
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

static int read_all(int fd, void *buf, size_t n)
{
    char *p = buf;
    while (n) {
        ssize_t k = read(fd, p, n);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1;
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

/* Runs the jobs, on two worker processes where there are two cores: worker w takes jobs w,
 * w + 2, ... and sends each result back through its pipe in that order, so that the results,
 * and what is printed from them, do not depend on which worker finished first. A worker that
 * cannot be started, or ends early, leaves its jobs to this process. Returns the number of
 * processes that ran jobs. */
static int run_jobs(const struct job *jobs, int n, struct rres *res)
{
    enum { NW = 2 };
    int nw = sysconf(_SC_NPROCESSORS_ONLN) >= NW && n >= NW ? NW : 1;
    int fd[NW] = {-1, -1};
    pid_t pid[NW] = {-1, -1};
    if (nw > 1) {
        fflush(stdout);
        fflush(stderr);
        for (int w = 0; w < nw; w++) {
            int p[2];
            if (pipe(p) != 0)
                continue;
            pid[w] = fork();
            if (pid[w] == 0) {
                close(p[0]);
                for (int k = 0; k < w; k++)
                    if (fd[k] >= 0)
                        close(fd[k]);
                for (int i = w; i < n; i += nw) {
                    struct rres r;
                    run_job(&jobs[i], &r);
                    if (write_all(p[1], &r, sizeof r) != 0)
                        _exit(1);
                }
                _exit(0);
            }
            close(p[1]);
            if (pid[w] < 0)
                close(p[0]);
            else
                fd[w] = p[0];
        }
    }
    int procs = 0;
    for (int w = 0; w < nw; w++)
        procs += fd[w] >= 0;
    procs += procs < nw; /* this one, for a worker not started */
    for (int w = 0; w < nw; w++) {
        int i = w;
        if (fd[w] >= 0) {
            for (; i < n; i += nw)
                if (read_all(fd[w], &res[i], sizeof res[i]) != 0)
                    break;
            close(fd[w]);
            int st;
            waitpid(pid[w], &st, 0);
        }
        for (; i < n; i += nw) /* not started, or ended early: here */
            run_job(&jobs[i], &res[i]);
    }
    return procs;
}

static void plot_robust(const char *dir, const struct condition *c)
{
    char err[8400];
    struct plot_files pf;
    const char *gdir = pf.gdir;
    FILE *f = plot_script(&pf, dir, c->name, err, sizeof err);
    if (!f) {
        fprintf(stderr, "bench_roll_change: %s\n", err);
        return;
    }
    fprintf(f,
            "set terminal pngcairo size 1400,480 font 'Sans,10'\nset output '%s/%s.png'\n"
            "set datafile separator ','\nset grid\nset key top right\n"
            "set title '%s: %s, %d roll changes'\nset xlabel 'time (s)'\n"
            "set ylabel 'span tension (lbf)'\nset yrange [*:*]\n"
            "plot '%s/%s-paper.csv' using 1:11 every 5 with lines lc rgb '#d62728' title "
            "'paper', '%s/%s-pid.csv' using 1:11 every 5 with lines lc rgb "
            "'#2ca02c' title 'pid', '%s/%s-full.csv' using 1:11 every 5 with lines lw 2 lc rgb "
            "'#1f77b4' title 'full'\n",
            gdir, c->name, c->name, c->what, ROBUST_RC, gdir, c->name, gdir, c->name, gdir,
            c->name);
    const char *pngs[] = {pf.png};
    if (outfile_close(&pf.of, err, sizeof err) != 0 ||
        gnuplot_run(pf.gp, pngs, 1, true, err, sizeof err) != 0)
        fprintf(stderr, "bench_roll_change: %s\n", err);
}

static double max2(double a, double b)
{
    return a > b ? a : b;
}

/* The higher peak of the second and later roll changes. */
static double from_rc2(const struct rres *r)
{
    double m = 0;
    for (int k = 1; k < ROBUST_RC; k++)
        m = max2(m, r->rc_peak[k]);
    return m;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

enum { S_PAPER, S_PID, S_FULL, S_ALT, N_SLOT };

/* The robust suite's conditions, runs and results. */
struct robust {
    struct condition conds[N_ROBUST + MAX_PRESET_CONDS];
    char what[MAX_PRESET_CONDS][128];
    int nc, n_preset;
    struct job jobs[(N_ROBUST + MAX_PRESET_CONDS) * N_SLOT];
    struct rres res[(N_ROBUST + MAX_PRESET_CONDS) * N_SLOT];
    int slot[N_ROBUST + MAX_PRESET_CONDS][N_SLOT]; /* condition, strategy: the job, or -1 */
    int nj;
};

/* The result of condition i with strategy slot j (S_*). */
static const struct rres *rres_of(const struct robust *s, int i, int j)
{
    return &s->res[s->slot[i][j]];
}

/* The table's conditions, then one per preset of another line than ALCOA's. */
static void robust_conditions_set(struct robust *s)
{
    s->nc = 0;
    s->n_preset = 0;
    for (size_t i = 0; i < N_ROBUST; i++)
        s->conds[s->nc++] = robust_conditions[i];
    for (int i = 0; i < config_preset_count(); i++) {
        const char *p = config_preset_name(i);
        if (!p || strncmp(p, "alcoa", 5) == 0)
            continue;
        if (s->n_preset == MAX_PRESET_CONDS) {
            fprintf(stderr, "bench_roll_change: more than %d presets of other lines; %s left out\n",
                    MAX_PRESET_CONDS, p);
            continue;
        }
        snprintf(s->what[s->n_preset], sizeof s->what[s->n_preset],
                 "preset %s (another line), nothing else", p);
        s->conds[s->nc++] = (struct condition){.name = p,
                                               .what = s->what[s->n_preset],
                                               .sets = {NULL},
                                               .preset = p,
                                               .peak_pct_max = 3,
                                               .paper_factor_min = 10};
        s->n_preset++;
    }
}

/* Every condition with each strategy (and its alternative full, if it has one). Returns the
 * number of processes that ran them, or -1 (said on stderr) if a run failed. */
static int robust_run(struct robust *s)
{
    s->nj = 0;
    for (int i = 0; i < s->nc; i++)
        for (int j = 0; j < N_SLOT; j++) {
            s->slot[i][j] = -1;
            if (j == S_ALT && !s->conds[i].alt_full)
                continue;
            s->jobs[s->nj] = (struct job){.c = &s->conds[i],
                                          .strategy = j == S_ALT ? "full" : strategies[j],
                                          .extra = j == S_ALT ? s->conds[i].alt_full : NULL};
            s->slot[i][j] = s->nj++;
        }
    int nw = run_jobs(s->jobs, s->nj, s->res);
    int failed = 0;
    for (int k = 0; k < s->nj; k++) {
        const struct job *jb = &s->jobs[k];
        if (s->res[k].status != 0) {
            fprintf(stderr, "bench_roll_change: %s / %s%s%s: %s\n", jb->c->name, jb->strategy,
                    jb->extra ? " " : "", jb->extra ? jb->extra : "",
                    s->res[k].err[0] ? s->res[k].err : "the run ended without a result");
            failed++;
        }
    }
    return failed ? -1 : nw;
}

/* The conditions, then each run's peaks and RMS per roll change. */
static void robust_table(const struct robust *s)
{
    printf("robust suite: %d conditions, each set on the plant only (the controller at its "
           "defaults; a preset's condition: that preset), %d roll changes (profile.count=%d), "
           "paper, pid and full\n",
           s->nc, ROBUST_RC, ROBUST_RC);
    for (int i = 0; i < s->nc; i++) {
        printf("  %-14s %s", s->conds[i].name, s->conds[i].what);
        for (int k = 0; k < MAX_SETS && s->conds[i].sets[k]; k++)
            printf("%s%s", k ? ", " : ": ", s->conds[i].sets[k]);
        printf("\n");
    }
    printf("\npeaks and RMS of the tension deviation (lbf), each roll change from its point A to "
           "the next; x paper = paper's peak / the strategy's\n");
    printf("%-14s %-6s %9s %8s %9s %8s %10s %10s %10s %10s\n", "condition", "strat", "RC1 peak",
           "RC1 RMS", "RC3 peak", "RC3 RMS", "RC2-3 max", "x paper 1", "x paper 3", "steady RMS");
    for (int i = 0; i < s->nc; i++) {
        const struct rres *pa = rres_of(s, i, S_PAPER);
        for (int j = 0; j < N_SLOT; j++) {
            if (s->slot[i][j] < 0)
                continue;
            const struct rres *r = rres_of(s, i, j);
            printf("%-14s %-6s %9.1f %8.2f %9.1f %8.2f %10.1f %9.1fx %9.1fx %10.2f\n",
                   s->conds[i].name, j == S_ALT ? "full'" : strategies[j], r->rc_peak[0],
                   r->rc_rms[0], r->rc_peak[ROBUST_RC - 1], r->rc_rms[ROBUST_RC - 1], from_rc2(r),
                   pa->rc_peak[0] / r->rc_peak[0],
                   pa->rc_peak[ROBUST_RC - 1] / r->rc_peak[ROBUST_RC - 1], r->steady_rms);
        }
        if (s->conds[i].alt_full)
            printf("%-14s (full' = full with %s, for this condition only)\n", "",
                   s->conds[i].alt_full);
    }
}

/* Full against pid and paper from RC2 on, a row a condition; *n_vs_pid and *n_vs_paper count
 * the conditions where full is no worse. */
static void robust_summary(const struct robust *s, int *n_vs_pid, int *n_vs_paper)
{
    printf("\nsummary (lbf); from RC2 on = the higher peak of RC2 and RC3; x below paper = "
           "paper's from RC2 on / full's;\nfull<=pid: full's from RC2 on <= pid's; "
           "full<=paper/5: full's from RC2 on <= paper's from RC2 on / 5\n");
    printf("%-14s %9s %9s %9s %9s %15s %10s %14s\n", "condition", "full RC1", "full RC3", "pid RC3",
           "paper RC3", "x below paper", "full<=pid", "full<=paper/5");
    *n_vs_pid = 0;
    *n_vs_paper = 0;
    for (int i = 0; i < s->nc; i++) {
        const struct rres *fu = rres_of(s, i, S_FULL), *pi = rres_of(s, i, S_PID),
                          *pa = rres_of(s, i, S_PAPER);
        int ok_pid = from_rc2(fu) <= from_rc2(pi);
        int ok_paper = from_rc2(fu) <= from_rc2(pa) / 5.0;
        *n_vs_pid += ok_pid;
        *n_vs_paper += ok_paper;
        printf("%-14s %9.1f %9.1f %9.1f %9.1f %14.1fx %10s %14s\n", s->conds[i].name,
               fu->rc_peak[0], fu->rc_peak[ROBUST_RC - 1], pi->rc_peak[ROBUST_RC - 1],
               pa->rc_peak[ROBUST_RC - 1], from_rc2(pa) / from_rc2(fu), ok_pid ? "yes" : "NO",
               ok_paper ? "yes" : "NO");
    }
}

/* Condition i's own targets for full, a line each; returns the number missed. */
static int condition_targets(const struct robust *s, int i)
{
    const struct condition *c = &s->conds[i];
    const struct rres *fu = rres_of(s, i, S_FULL), *pi = rres_of(s, i, S_PID),
                      *pa = rres_of(s, i, S_PAPER);
    const char *n = c->name;
    int missed = 0;
    if (c->rc1_peak_max > 0)
        TARGET(fu->rc_peak[0] <= c->rc1_peak_max, "%s: RC1 peak %.1f <= %g lbf", n, fu->rc_peak[0],
               c->rc1_peak_max);
    if (c->rc1_rms_max > 0)
        TARGET(fu->rc_rms[0] <= c->rc1_rms_max, "%s: RC1 RMS %.2f <= %g lbf", n, fu->rc_rms[0],
               c->rc1_rms_max);
    if (c->rc3_peak_max > 0)
        TARGET(fu->rc_peak[ROBUST_RC - 1] <= c->rc3_peak_max, "%s: RC3 peak %.1f <= %g lbf", n,
               fu->rc_peak[ROBUST_RC - 1], c->rc3_peak_max);
    if (c->peak_max > 0)
        TARGET(fu->peak <= c->peak_max, "%s: peak %.1f <= %g lbf", n, fu->peak, c->peak_max);
    if (c->no_oscillation) {
        double p3 = fu->rc_peak[ROBUST_RC - 1], r3 = fu->rc_rms[ROBUST_RC - 1];
        TARGET(r3 <= p3 / 3.0 && fu->steady_rms <= 2.0,
               "%s: no sustained oscillation: RC3 RMS %.2f <= RC3 peak / 3 (%.2f), "
               "steady-motion RMS %.2f <= 2 lbf",
               n, r3, p3 / 3.0, fu->steady_rms);
    }
    if (c->vs_pid)
        TARGET(fu->peak <= pi->peak, "%s: peak full %.1f <= pid %.1f lbf", n, fu->peak, pi->peak);
    if (c->vs_alt && c->alt_full)
        TARGET(fu->peak <= rres_of(s, i, S_ALT)->peak,
               "%s: peak full %.1f <= full with %s %.1f lbf", n, fu->peak, c->alt_full,
               rres_of(s, i, S_ALT)->peak);
    if (c->peak_pct_max > 0)
        TARGET(fu->peak <= c->peak_pct_max / 100.0 * fu->t_ref,
               "%s: peak %.1f lbf = %.2f %% <= %g %% of its set-point (%.0f lbf)", n, fu->peak,
               100.0 * fu->peak / fu->t_ref, c->peak_pct_max, fu->t_ref);
    if (c->paper_factor_min > 0)
        TARGET(pa->peak >= c->paper_factor_min * fu->peak,
               "%s: peak %.1fx below paper (%.1f lbf; >= %gx)", n, pa->peak / fu->peak, pa->peak,
               c->paper_factor_min);
    return missed;
}

/* The targets on every condition: one line each, naming the conditions that missed. Returns
 * the number missed. */
static int every_condition_targets(const struct robust *s, int n_vs_pid, int n_vs_paper)
{
    int missed = 0;
    for (int t = 0; t < 2; t++) {
        int n_ok = t ? n_vs_paper : n_vs_pid;
        char list[2048] = "";
        size_t len = 0;
        for (int i = 0; i < s->nc; i++) {
            double f = from_rc2(rres_of(s, i, S_FULL));
            double lim =
                t ? from_rc2(rres_of(s, i, S_PAPER)) / 5.0 : from_rc2(rres_of(s, i, S_PID));
            if (f <= lim || len >= sizeof list)
                continue;
            int k = snprintf(list + len, sizeof list - len, "%s %s %.1f > %.1f",
                             len ? "," : "; missed:", s->conds[i].name, f, lim);
            len = k > 0 ? len + (size_t)k : len;
        }
        TARGET(n_ok == s->nc, "every condition, from RC2 on: full <= %s on %d of %d%s",
               t ? "paper / 5" : "pid", n_ok, s->nc, list);
    }
    return missed;
}

/* The targets and the verdict line. */
static void robust_targets(const struct robust *s, int n_vs_pid, int n_vs_paper)
{
    int missed = 0;
    printf("\ntargets (the full strategy; peak = over RC1..RC3; no sustained oscillation = RC3 "
           "RMS <= RC3 peak / 3\n(a sustained sine's RMS is 0.71 of its peak) and RMS in steady "
           "motion (BC, EF, every roll change) <= 2 lbf, the load cell's noise):\n");
    for (int i = 0; i < s->nc; i++)
        missed += condition_targets(s, i);
    if (s->n_preset == 0)
        printf("  (no preset of another line: every preset's name starts with alcoa)\n");
    missed += every_condition_targets(s, n_vs_pid, n_vs_paper);
    if (missed)
        printf("%d target%s missed\n", missed, missed == 1 ? "" : "s");
    else
        printf("every target met\n");
}

/* The three worst for full (its peak over every roll change, as a part of the set-point): run
 * again with their CSV logs, and plotted. Returns the number of runs. */
static int robust_worst(const struct robust *s, const char *dir)
{
    int worst[3], n_worst = 0;
    for (int w = 0; w < 3 && w < s->nc; w++) {
        int best = -1;
        for (int i = 0; i < s->nc; i++) {
            int taken = 0;
            for (int k = 0; k < n_worst; k++)
                taken |= worst[k] == i;
            if (taken)
                continue;
            const struct rres *fu = rres_of(s, i, S_FULL);
            if (best < 0 || fu->peak / fu->t_ref >
                                rres_of(s, best, S_FULL)->peak / rres_of(s, best, S_FULL)->t_ref)
                best = i;
        }
        worst[n_worst++] = best;
    }
    static struct job pj[3 * 3];
    static struct rres pr[3 * 3];
    int np = 0;
    for (int w = 0; w < n_worst; w++)
        for (int j = 0; j < 3; j++) {
            pj[np] = (struct job){.c = &s->conds[worst[w]], .strategy = strategies[j]};
            snprintf(pj[np].csv, sizeof pj[np].csv, "%s/%s-%s.csv", dir, s->conds[worst[w]].name,
                     strategies[j]);
            np++;
        }
    run_jobs(pj, np, pr);
    printf("\nthe three worst conditions for full (its peak over RC1..RC3 against its "
           "set-point), plotted:\n");
    for (int w = 0; w < n_worst; w++) {
        const struct condition *c = &s->conds[worst[w]];
        const struct rres *fu = rres_of(s, worst[w], S_FULL);
        printf("  %-14s full peak %.1f lbf (%.2f %% of the set-point, %.1fx nominal's)\n", c->name,
               fu->peak, 100.0 * fu->peak / fu->t_ref, fu->peak / rres_of(s, 0, S_FULL)->peak);
        for (int j = 0; j < 3; j++) {
            const struct rres *again = &pr[3 * w + j];
            if (again->status != 0)
                fprintf(stderr, "bench_roll_change: %s / %s, with its CSV: %s\n", c->name,
                        strategies[j], again->err);
            else if (again->peak != rres_of(s, worst[w], j)->peak)
                printf("  note: %s / %s with its CSV: peak %.3f lbf, %.3f without\n", c->name,
                       strategies[j], again->peak, rres_of(s, worst[w], j)->peak);
        }
        plot_robust(dir, c);
        printf("                 %s/%s.png; %s/%s-{paper,pid,full}.csv\n", dir, c->name, dir,
               c->name);
    }
    printf("CSV logs (column 11 the true span tension) and plots: %s/ (those three only)\n", dir);
    return np;
}

static int suite_robust(const char *dir)
{
    double t0 = now_s();
    static struct robust s;
    robust_conditions_set(&s);
    int nw = robust_run(&s);
    if (nw < 0)
        return 1;
    robust_table(&s);
    int n_vs_pid, n_vs_paper;
    robust_summary(&s, &n_vs_pid, &n_vs_paper);
    robust_targets(&s, n_vs_pid, n_vs_paper);
    int np = robust_worst(&s, dir);
    printf("wall time %.1f s: %d runs, %d more with CSV logs, on %d process%s\n", now_s() - t0,
           s.nj, np, nw, nw == 1 ? "" : "es");
    return 0;
}

/* --- the wiring suite: where the sensors sit and which loop the valve closes --- */

/* The sensors' rates and ages each wiring's bus can carry. Modbus RTU at 115200 baud: a read of
 * two registers is an 8-byte request and a 9-byte answer, 1.5 ms on the line, plus the 1.75 ms
 * gap after each frame and a device's turnaround of about 1 ms: 5 ms a poll; two sensors on one
 * line are read every 10 ms each, and a reading is up to that old when it arrives. CANopen on
 * SYNC: each sensor samples at the SYNC of every tick, and the simulation gives the loop its
 * sample the two ticks later it arrives over the bus (the CAN sensors' delay stage). */
#define WIRING_MODBUS_SETS                                                                         \
    "sensor.load_cell.rate=100", "sensor.load_cell.latency=0.01", "sensor.pressure.rate=100",      \
        "sensor.pressure.latency=0.01"
#define WIRING_CAN_SETS "can.load_cell.node=10", "can.pressure.node=11"

struct wiring {
    const char *name, *what;
    const char *sets[6];
    bool option; /* one of the four wirings the recommendation chooses from */
};

/* The first three rows are the references: the spool-mode ideal, and the valve in p/Q with the
 * sensors in process, with the Modbus transmitter's rate and age too (a monitor only in p/Q). */
static const struct wiring wirings[] = {
    {"ideal", "in process: 1 kHz sensors read at once, the valve in spool control", {NULL}, false},
    {"pq", "in process: 1 kHz sensors, the valve in p/Q", {"valve.control_mode=pq", NULL}, false},
    {"pq-tx",
     "in process, the valve in p/Q, the transmitter at Modbus's 100 Hz and 10 ms",
     {"sensor.pressure.rate=100", "sensor.pressure.latency=0.01", "valve.control_mode=pq", NULL},
     false},
    {"a", "Modbus sensors + valve in spool control", {WIRING_MODBUS_SETS, NULL}, true},
    {"b",
     "Modbus sensors + valve in p/Q",
     {WIRING_MODBUS_SETS, "valve.control_mode=pq", NULL},
     true},
    {"c",
     "CANopen sensors on SYNC + valve in p/Q",
     {WIRING_CAN_SETS, "valve.control_mode=pq", NULL},
     true},
    {"d", "CANopen sensors on SYNC + valve in spool control", {WIRING_CAN_SETS, NULL}, true},
};
#define N_WIRING (sizeof wirings / sizeof wirings[0])

static const struct {
    const char *name;
    const char *sets[3];
} wiring_conds[] = {
    {"nominal", {NULL}},
    {"spans-30", {"plant.n_spans=30", NULL}},
    {"flow+20", {"valve.q_full=354", NULL}},
    {"valve-20hz", {"valve.fn=20", NULL}},
    {"friction-1.5", {"friction.scale=1.5", NULL}},
};
#define N_WCOND (sizeof wiring_conds / sizeof wiring_conds[0])

/* The bus load a wiring puts on a 1 Mbit/s bus at the 1 ms SYNC, by the budget accumctl params
 * --can-budget prints (at 500 kbit/s two sensors and the valve at 1 kHz do not fit under
 * can.max_load). */
static double wiring_can_load(const struct wiring *w)
{
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    for (int i = 0; i < 6 && w->sets[i]; i++)
        if (param_set_assignment(&c, w->sets[i], err, sizeof err) != 0)
            return NAN;
    if (param_set_assignment(&c, "can.interface=can0", err, sizeof err) != 0 ||
        param_set_assignment(&c, "can.bitrate=1000000", err, sizeof err) != 0 ||
        config_finalize(&c, err, sizeof err) != 0)
        return NAN;
    struct can_budget b;
    return config_can_budget(&c, &b, err, sizeof err) == 0 ? b.load : NAN;
}

static int suite_wiring(const char *dir)
{
    (void)dir;
    double t0 = now_s();
    static struct condition conds[N_WIRING * N_WCOND];
    static char names[N_WIRING * N_WCOND][48];
    static struct job jobs[N_WIRING * N_WCOND];
    static struct rres res[N_WIRING * N_WCOND];
    int nj = 0;
    for (size_t w = 0; w < N_WIRING; w++)
        for (size_t k = 0; k < N_WCOND; k++) {
            struct condition *c = &conds[nj];
            memset(c, 0, sizeof *c);
            snprintf(names[nj], sizeof names[nj], "%s/%s", wirings[w].name, wiring_conds[k].name);
            c->name = names[nj];
            c->what = wirings[w].what;
            int n = 0;
            for (int i = 0; i < 6 && wirings[w].sets[i]; i++)
                c->sets[n++] = wirings[w].sets[i];
            for (int i = 0; i < 3 && wiring_conds[k].sets[i]; i++)
                c->sets[n++] = wiring_conds[k].sets[i];
            jobs[nj] = (struct job){.c = c, .strategy = "full", .extra = NULL};
            nj++;
        }
    int nw = run_jobs(jobs, nj, res);
    for (int k = 0; k < nj; k++)
        if (res[k].status != 0) {
            fprintf(stderr, "bench_roll_change: %s: %s\n", jobs[k].c->name,
                    res[k].err[0] ? res[k].err : "the run ended without a result");
            return 1;
        }
#define W(w, k) (&res[(w)*N_WCOND + (k)])
    printf("wiring suite: the full strategy, %d roll changes (profile.count=%d), on each wiring "
           "and condition\n",
           ROBUST_RC, ROBUST_RC);
    for (size_t w = 0; w < N_WIRING; w++) {
        printf("  %-6s %s", wirings[w].name, wirings[w].what);
        for (int i = 0; i < 6 && wirings[w].sets[i]; i++)
            printf("%s%s", i ? ", " : ": ", wirings[w].sets[i]);
        printf("\n");
    }
    printf("  sensor rates and ages: Modbus RTU at 115200 baud, two sensors on one line, a 5 ms "
           "poll each: 100 Hz,\n  up to 10 ms old; CANopen on SYNC: sampled at each 1 ms SYNC, "
           "in the loop two ticks later: 1 kHz, 2 ms old\n");
    printf("\npeak tension deviation (lbf), the worst of the three roll changes; nominal also RC3 "
           "RMS; CAN: the bus load at 1 Mbit/s\n");
    printf("%-6s %9s %9s", "wiring", "nominal", "RMS");
    for (size_t k = 1; k < N_WCOND; k++)
        printf(" %12s", wiring_conds[k].name);
    printf(" %9s %9s\n", "worst", "CAN load");
    double worst[N_WIRING];
    for (size_t w = 0; w < N_WIRING; w++) {
        worst[w] = 0.0;
        for (size_t k = 0; k < N_WCOND; k++)
            worst[w] = fmax(worst[w], W(w, k)->peak);
        printf("%-6s %9.1f %9.2f", wirings[w].name, W(w, 0)->peak, W(w, 0)->rc_rms[ROBUST_RC - 1]);
        for (size_t k = 1; k < N_WCOND; k++)
            printf(" %12.1f", W(w, k)->peak);
        printf(" %9.1f", worst[w]);
        if (wirings[w].option) {
            double load = wiring_can_load(&wirings[w]);
            printf("  %6.1f %%", 100.0 * load);
        }
        printf("\n");
    }
    printf("(CAN load for a and b: the valve alone on the bus)\n");
    int missed = 0;
    const double ideal = W(0, 0)->peak;
    printf("\ntargets:\n");
    TARGET(W(1, 0)->peak <= 1.1 * ideal,
           "p/Q, the valve's own loop: nominal %.1f within 10 %% of the in-process spool figure "
           "(%.1f)",
           W(1, 0)->peak, ideal);
    TARGET(W(2, 0)->peak <= 25.0,
           "p/Q with the transmitter at 100 Hz and 10 ms: nominal %.1f <= 25 lbf", W(2, 0)->peak);
    TARGET(W(5, 0)->peak <= 1.1 * ideal,
           "c: CANopen sensors + p/Q, nominal %.1f within 10 %% of the in-process ideal (%.1f)",
           W(5, 0)->peak, ideal);
    size_t best = 0;
    for (size_t w = 0; w < N_WIRING; w++)
        if (wirings[w].option && (!wirings[best].option || worst[w] < worst[best]))
            best = w;
    printf("\nrecommended: %s (%s): the lowest worst case, %.1f lbf over the conditions, against "
           "a %.1f, b %.1f, c %.1f, d %.1f\n",
           wirings[best].name, wirings[best].what, worst[best], worst[3], worst[4], worst[5],
           worst[6]);
#undef W
    printf("%d target%s missed\nwall time %.1f s: %d runs on %d process%s\n", missed,
           missed == 1 ? "" : "s", now_s() - t0, nj, nw, nw == 1 ? "" : "es");
    return 0;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: bench_roll_change [--suite nominal|robust|wiring] [--set NAME=VALUE]... "
               "[OUTDIR]\n"
               "  --suite nominal  the scenarios, the heave rig and their targets (the default;\n"
               "                   OUTDIR out/bench)\n"
               "  --suite robust   plant-only conditions, three roll changes each, and the\n"
               "                   robustness targets (OUTDIR out/robust)\n"
               "  --suite wiring   the four wirings (Modbus or CANopen sensors, the valve in\n"
               "                   spool or p/Q control) side by side, and a recommendation\n"
               "  --set NAME=VALUE robust and wiring suites: a setting for every run, after the\n"
               "                   preset and before the condition's own (a candidate change)\n");
}

int main(int argc, char **argv)
{
    const char *suite = "nominal", *dir = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--suite") == 0) {
            if (i + 1 >= argc) {
                fprintf(stderr, "bench_roll_change: --suite needs a value (accepted: nominal, "
                                "robust, wiring)\n");
                usage(stderr);
                return 2;
            }
            suite = argv[++i];
        } else if (strncmp(a, "--suite=", 8) == 0) {
            suite = a + 8;
        } else if (strcmp(a, "--set") == 0 || strncmp(a, "--set=", 6) == 0) {
            const char *v = a[5] == '=' ? a + 6 : NULL;
            if (!v) {
                if (i + 1 >= argc) {
                    fprintf(stderr, "bench_roll_change: --set needs NAME=VALUE\n");
                    usage(stderr);
                    return 2;
                }
                v = argv[++i];
            }
            if (n_user_sets >= MAX_USER_SETS) {
                fprintf(stderr, "bench_roll_change: at most %d --set, '%s' is one more\n",
                        MAX_USER_SETS, v);
                return 2;
            }
            static struct accum_config probe;
            char perr[300];
            config_defaults(&probe);
            if (param_set_assignment(&probe, v, perr, sizeof perr) != 0) {
                fprintf(stderr, "bench_roll_change: --set %s: %s\n", v, perr);
                return 2;
            }
            user_sets[n_user_sets++] = v;
        } else if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            usage(stdout);
            return 0;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr,
                    "bench_roll_change: unknown option '%s' (accepted: --suite "
                    "nominal|robust|wiring, --set NAME=VALUE, --help)\n",
                    a);
            usage(stderr);
            return 2;
        } else if (dir) {
            fprintf(stderr, "bench_roll_change: one output directory only, '%s' after '%s'\n", a,
                    dir);
            usage(stderr);
            return 2;
        } else {
            dir = a;
        }
    }
    int robust = strcmp(suite, "robust") == 0, wiring = strcmp(suite, "wiring") == 0;
    if (!robust && !wiring && strcmp(suite, "nominal") != 0) {
        fprintf(stderr,
                "bench_roll_change: unknown suite '%s' (accepted: nominal, robust, wiring)\n",
                suite);
        usage(stderr);
        return 2;
    }
    if (!robust && !wiring && n_user_sets) {
        fprintf(stderr,
                "bench_roll_change: --set is for the robust suite ('%s' given with the "
                "nominal one, whose scenarios set their own)\n",
                user_sets[0]);
        return 2;
    }
    if (!dir)
        dir = robust ? "out/robust" : (wiring ? "out/wiring" : "out/bench");
    char err[4400];
    if (mkdir_p(dir, err, sizeof err) != 0) {
        fprintf(stderr, "bench_roll_change: %s\n", err);
        return 1;
    }
    return robust ? suite_robust(dir) : (wiring ? suite_wiring(dir) : suite_nominal(dir));
}
