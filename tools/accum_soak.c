/* accum_soak - the simulated soak: hours of line operation at full simulation speed,
 * the real loop (runner_tick with the supervisor and the fault injector on the sim HAL, 1 kHz in
 * lock-step, the default `full` strategy) run continuously for the whole duration:
 *
 *  - a roll change every --rc-every-min minutes, one after another, each on a profile of its own
 *    (its stop time BC varied, seeded), handed to the sim with hal_sim_set_profile;
 *  - the process speed drifting a few % (a cosine over 6 h plus a bounded seeded random walk),
 *    changed between roll changes (both drives' references together);
 *  - the plant's friction drifting (a sine over 24 h plus a bounded random walk, +-20 % by
 *    default), which the controller is not told of (hal_sim_set_friction_scale);
 *  - sensor dropouts injected at seeded random times: the load cell stale or NaN, the pressure
 *    stale, some shorter than the loop's age limit (ridden through, no fault), some longer (the
 *    supervisor raises its fault); an "operator" acknowledges once the cause has cleared, as a
 *    line operator would, and puts the mode back to run if it is not there.
 *
 * Per period it prints a row of figures, and at the end the verdict on each stability
 * criterion; --check makes a failed criterion exit 1. A program that prints figures, not a timed
 * test: the same seed gives the same figures (except the wall time and the RSS). SI inside. */
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fsutil.h"
#include "units.h"
#include "hal_sim.h"
#include "inject.h"
#include "params.h"
#include "rng.h"
#include "runner.h"
#include "supervisor.h"

/* The run's fixed choices (not options). */
#define RC_LEAD_S        15.0   /* from a slot's start (the speed change) to point A */
#define BC_VAR_S         5.0    /* the stop time BC varies by +- this */
#define SPEED_PERIOD_S   21600. /* the speed drift's cosine: 6 h */
#define FRIC_PERIOD_S    86400. /* the friction drift's sine: 24 h */
#define OP_DELAY_MIN_S   2.0    /* the operator acknowledges 2 .. 10 s after the cause cleared */
#define OP_DELAY_MAX_S   10.0
#define OP_RETRY_S       5.0   /* ... and again after this if the ack cleared nothing */
#define EXPLAIN_AFTER_S  0.5   /* a fault raised up to this after a dropout ends is its own */
#define QUIET_END_S      300.0 /* no dropout in the run's last 5 min: the line ends settled */
#define GUARD_S          5.0   /* a roll change this close after an incident is "disturbed" */
#define SPACING_S        20.0  /* the least time between one incident's end and the next */
#define STEADY_SKIP_S    10.0  /* steady running: from this after the start */
#define RC_GROWTH_LIMIT  1.25  /* last period / first period, peak and RMS */
#define RSS_GROWTH_KIB   64L   /* after the first period */
#define X_DRIFT_LIMIT_IN 1.0   /* carriage position at each point A against the start */

struct opts {
    double hours, period_min, rc_every_min, dropouts_per_hour;
    double speed_drift, friction_drift; /* fractions */
    uint64_t seed;
    const char *csv;
    bool check;
    bool verbose;
};

enum drop_kind { D_LC_STALE_SHORT, D_LC_STALE_LONG, D_LC_NAN, D_P_STALE_SHORT, D_P_STALE_LONG };
static const char *const drop_names[] = {"load_cell stale (short)", "load_cell stale (long)",
                                         "load_cell NaN", "pressure stale (short)",
                                         "pressure stale (long)"};

/* One dropout and what followed it, until the line is back in RUN with nothing latched. */
struct incident {
    bool armed, resolved;
    int kind;     /* enum drop_kind */
    int sig;      /* 0 load cell, 1 pressure */
    int primary;  /* the fault it must raise, or -1 (ridden through) */
    bool faulted; /* the primary fault was raised */
    uint64_t from_ns, to_ns, resolved_ns;
};

/* Per report period. */
struct period {
    int rc, rc_clean;
    double peak_clean_n, sq_clean;
    unsigned long n_clean;
    double peak_all_n;
    double steady_sq;
    unsigned long steady_n;
    int drops_short, drops_long;
    int faults_inj, faults_sec, faults_unexp, missed;
    unsigned long lc_degraded_ticks, fault_ticks, unexplained_ticks;
    double x_dev_max_m;
    unsigned long substeps, events;
    double fc_up_est, fc_down_est, fc_up_plant, fc_down_plant;
    double v_p_mps, fscale;
    long rss_kib;
    double wall_s;
};

/* One roll change being measured. */
struct rc_meas {
    bool active, disturbed;
    double a_s, end_s;
    double peak_n, peak_t, sq;
    unsigned long n;
    bool after_fault; /* the first after a FAULT */
};

/* The run: the options and the configuration, the sim and its loop, the drifts, the dropouts
 * and the operator, and the figures gathered per period and over the run. The first block is
 * what the loop's hook measures every tick. */
struct soak {
    struct hal_sim *hs;
    double t_ref_n, x_start_m;
    struct rc_meas rc;
    struct period cur;
    bool in_incident;        /* an incident under way, or within GUARD_S after it */
    bool seen_run;           /* the supervisor has reached RUN once */
    bool prev_clean;         /* the last roll change was not disturbed (or there was none) */
    bool fault_since_rc;     /* the supervisor was in FAULT since the last roll change began */
    double after_fault_peak; /* the worst roll change after a FAULT, N */
    int n_after_fault;
    double x_meas_m; /* the position transducer's last reading */
    double fc_up, fc_down;

    struct opts o;
    struct accum_config cfg;
    char err[512];
    double dt, slot_s, v0, bc0;
    uint64_t tick_ns, n_periods, slot_ticks, period_ticks, sec_ticks, n_ticks;
    int n_spans;
    FILE *csv; /* NULL without --csv */
    struct outfile csv_out;
    /* The run's own randomness (speeds, stop times, friction, dropouts) and the drifts. */
    struct rng rs;
    double v_walk, f_walk, v_walk_max, v_cos, f_walk_max, f_sin;
    struct roll_change_params rcp; /* the slot's roll change */
    struct profile pr;
    struct hal h;
    struct inj inj_lc, inj_p; /* the load cell's and the pressure's dropouts */
    struct supervisor sup;
    struct runner r;
    const struct plant_state *ps;
    const struct plant_params *pp;
    /* The dropouts and the operator. */
    struct incident inc;
    double mean_gap_s, next_drop_s;
    uint64_t ack_at_ns; /* the operator's next acknowledgement */
    int acks, acks_void, acks_stuck, mode_requests;
    int drops[5]; /* by enum drop_kind */
    int printed_secondary, printed_unexpected;
    unsigned long secondary_total, unexpected_total, missed_total, injected_total;
    /* The periods and the run's totals. */
    unsigned long unexplained_total;
    long rss_first, rss_max_after;
    struct period first, last;
    double x_dev_max_all, x_dev_after_disturbed;
    int recentred;
    unsigned long substeps0, events0;
    double wall0, wall_p;
    uint64_t rc_done;
};

static void usage(FILE *f)
{
    fprintf(f,
            "usage: accum_soak [--hours H] [--period-min M] [--rc-every-min M] [--seed N]\n"
            "                  [--dropouts-per-hour K] [--speed-drift PCT] [--friction-drift PCT]\n"
            "                  [--csv FILE] [--check] [--verbose] [--help]\n"
            "\n"
            "A simulated soak: H hours (default 24, fractional allowed) of line operation on the\n"
            "sim HAL at full simulation speed, the real loop with the supervisor and the fault\n"
            "injector, the default strategy (full). A roll change every M minutes (default 4),\n"
            "the process speed drifting (default +-3 %%), the plant's friction drifting (default\n"
            "+-20 %%), sensor dropouts (default 6 an hour: load cell stale or NaN, pressure\n"
            "stale, some shorter than the age limit, some longer; none in the last 5 min, so\n"
            "that the line ends settled) with an operator acknowledging\n"
            "the faults once their cause has cleared. One row of figures per report period\n"
            "(--period-min, default 60; a run under 2 h or of a fraction of an hour in two\n"
            "halves), then the verdict on each stability criterion:\n"
            "  the last period's peak and RMS tension deviation (clean roll changes) within\n"
            "  %.0f %% of the first period's; RSS growth after the first period <= %ld KiB; no\n"
            "  unexpected fault, no missed dropout, no unexplained degraded tick, no loop error\n"
            "  counter above 0; the carriage back within %.1f in of its start at every point A.\n"
            "--csv FILE writes the rows as CSV. --check exits 1 if a criterion fails. --verbose\n"
            "prints each dropout, acknowledgement and supervisor event on stderr.\n"
            "The same --seed gives the same figures (except the wall time and the RSS).\n"
            "Exit status: 0, 1 (a criterion failed with --check, or a runtime error), 2 (usage).\n",
            100.0 * (RC_GROWTH_LIMIT - 1.0), RSS_GROWTH_KIB, X_DRIFT_LIMIT_IN);
}

static int bad(const char *opt, const char *val, const char *limit)
{
    fprintf(stderr, "accum_soak: %s %s: %s\n", opt, val, limit);
    return -1;
}

static int num(const char *opt, const char *val, double lo, double hi, bool lo_open, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(val, &end);
    char lim[128];
    snprintf(lim, sizeof lim, "must be a number %s %.10g and <= %.10g", lo_open ? ">" : ">=", lo,
             hi);
    if (end == val || *end != '\0' || errno != 0 || !isfinite(v))
        return bad(opt, val, lim);
    if ((lo_open ? !(v > lo) : !(v >= lo)) || !(v <= hi))
        return bad(opt, val, lim);
    *out = v;
    return 0;
}

static int parse(int argc, char **argv, struct opts *o)
{
    *o = (struct opts){.hours = 24.0,
                       .period_min = 0.0, /* not given: see below */
                       .rc_every_min = 4.0,
                       .dropouts_per_hour = 6.0,
                       .speed_drift = 0.03,
                       .friction_drift = 0.20,
                       .seed = 1};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        }
        if (strcmp(a, "--check") == 0) {
            o->check = true;
            continue;
        }
        if (strcmp(a, "--verbose") == 0) {
            o->verbose = true;
            continue;
        }
        static const char *const with_value[] = {
            "--hours",       "--period-min",     "--rc-every-min", "--seed", "--dropouts-per-hour",
            "--speed-drift", "--friction-drift", "--csv"};
        bool known = false;
        for (size_t k = 0; k < sizeof with_value / sizeof with_value[0]; k++)
            known |= strcmp(a, with_value[k]) == 0;
        if (!known) {
            fprintf(stderr, "accum_soak: %s: unknown option (--help lists them)\n", a);
            return -1;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "accum_soak: %s: needs a value\n", a);
            return -1;
        }
        const char *v = argv[++i];
        double d;
        if (strcmp(a, "--hours") == 0) {
            if (num(a, v, 0.0, 240.0, true, &o->hours) != 0)
                return -1;
        } else if (strcmp(a, "--period-min") == 0) {
            if (num(a, v, 0.0, 1440.0, true, &o->period_min) != 0)
                return -1;
        } else if (strcmp(a, "--rc-every-min") == 0) {
            if (num(a, v, 0.0, 1440.0, true, &o->rc_every_min) != 0)
                return -1;
        } else if (strcmp(a, "--dropouts-per-hour") == 0) {
            if (num(a, v, 0.0, 60.0, false, &o->dropouts_per_hour) != 0)
                return -1;
        } else if (strcmp(a, "--speed-drift") == 0) {
            if (num(a, v, 0.0, 10.0, false, &d) != 0)
                return -1;
            o->speed_drift = d / 100.0;
        } else if (strcmp(a, "--friction-drift") == 0) {
            if (num(a, v, 0.0, 50.0, false, &d) != 0)
                return -1;
            o->friction_drift = d / 100.0;
        } else if (strcmp(a, "--seed") == 0) {
            if (num(a, v, 0.0, 2147483647.0, false, &d) != 0)
                return -1;
            if (d != floor(d))
                return bad(a, v, "must be a whole number 0 .. 2147483647");
            o->seed = (uint64_t)d;
        } else {
            o->csv = v;
        }
    }
    double total_min = o->hours * 60.0;
    /* An hour a period, unless the run is shorter than two hours or not a whole number of them:
     * then two halves, so that any --hours runs and --check has a first and a last period. */
    if (o->period_min == 0.0) {
        double whole = floor(o->hours + 0.5);
        o->period_min = whole >= 2.0 && fabs(o->hours - whole) < 1e-9 ? 60.0 : total_min / 2.0;
        if (o->rc_every_min > o->period_min) {
            fprintf(stderr,
                    "accum_soak: --hours %g: too short: its two periods need a roll change "
                    "each (--rc-every-min %g), so at least %.4g h\n",
                    o->hours, o->rc_every_min, 2.0 * o->rc_every_min / 60.0);
            return -1;
        }
    }
    double n = total_min / o->period_min;
    if (fabs(n - floor(n + 0.5)) > 1e-6 || floor(n + 0.5) < 1.0) {
        char v[64], lim[160];
        snprintf(v, sizeof v, "%g", o->period_min);
        snprintf(lim, sizeof lim,
                 "must divide the run (--hours %g = %g min) into a whole number of periods",
                 o->hours, total_min);
        return bad("--period-min", v, lim);
    }
    if (o->rc_every_min > o->period_min) {
        char v[64], lim[128];
        snprintf(v, sizeof v, "%g", o->rc_every_min);
        snprintf(lim, sizeof lim, "must be <= --period-min (%g): a roll change in every period",
                 o->period_min);
        return bad("--rc-every-min", v, lim);
    }
    if (o->check && floor(n + 0.5) < 2.0) {
        fprintf(stderr,
                "accum_soak: --check needs at least 2 periods to compare the first with the "
                "last (--hours %g, --period-min %g gives 1)\n",
                o->hours, o->period_min);
        return -1;
    }
    return 0;
}

/* The resident set, KiB, from /proc/self/status (no stdio: nothing allocated). */
static long rss_kib(void)
{
    int fd = open("/proc/self/status", O_RDONLY);
    if (fd < 0)
        return -1;
    char buf[4096];
    ssize_t n = read(fd, buf, sizeof buf - 1);
    close(fd);
    if (n <= 0)
        return -1;
    buf[n] = '\0';
    const char *p = strstr(buf, "VmRSS:");
    return p ? strtol(p + 6, NULL, 10) : -1;
}

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double uniform(struct rng *r, double lo, double hi)
{
    return lo + (hi - lo) * rng_uniform(r);
}

static void hook(void *user, const struct runner_record *rec)
{
    struct soak *x = user;
    struct hal_sim_truth tr;
    hal_sim_truth(x->hs, &tr);
    double t = (double)rec->t_ns * 1e-9;
    double d = fabs(tr.t_loadcell_n - x->t_ref_n);
    struct rc_meas *m = &x->rc;
    bool in_rc = m->active && t >= m->a_s && t <= m->end_s;
    if (in_rc) {
        if (d > m->peak_n) {
            m->peak_n = d;
            m->peak_t = t;
        }
        m->sq += d * d;
        m->n++;
        m->disturbed |= x->in_incident;
    } else if (!x->in_incident && t >= STEADY_SKIP_S) {
        x->cur.steady_sq += d * d;
        x->cur.steady_n++;
    }
    if (rec->sup_state == SUP_RUN)
        x->seen_run = true;
    if (x->seen_run) {
        bool fault = rec->sup_state == SUP_FAULT;
        bool degraded = rec->sup_state == SUP_RUN && rec->out.mode != CTL_MODE_CASCADE;
        x->cur.fault_ticks += fault;
        x->fault_since_rc |= fault;
        x->cur.lc_degraded_ticks += degraded;
        if ((fault || degraded || rec->sup_state != SUP_RUN) && !x->in_incident)
            x->cur.unexplained_ticks++;
    }
    if (rec->x_c_ok)
        x->x_meas_m = rec->x_c_meas_m;
    x->fc_up = rec->out.fc_up_est_n;
    x->fc_down = rec->out.fc_down_est_n;
}

static void rc_finish(struct soak *x)
{
    struct rc_meas *m = &x->rc;
    if (!m->active)
        return;
    m->active = false;
    x->prev_clean = !m->disturbed;
    if (m->after_fault) {
        x->n_after_fault++;
        if (m->peak_n > x->after_fault_peak)
            x->after_fault_peak = m->peak_n;
    }
    struct period *p = &x->cur;
    p->rc++;
    if (m->peak_n > p->peak_all_n)
        p->peak_all_n = m->peak_n;
    if (!m->disturbed) {
        p->rc_clean++;
        if (m->peak_n > p->peak_clean_n)
            p->peak_clean_n = m->peak_n;
        p->sq_clean += m->sq;
        p->n_clean += m->n;
    }
}

static double p_peak(const struct period *p)
{
    return p->peak_clean_n / LBF;
}
static double p_rms(const struct period *p)
{
    return p->n_clean ? sqrt(p->sq_clean / (double)p->n_clean) / LBF : 0.0;
}
static double p_steady(const struct period *p)
{
    return p->steady_n ? sqrt(p->steady_sq / (double)p->steady_n) / LBF : 0.0;
}

static void print_header(FILE *f)
{
    fprintf(f,
            "%3s %6s %3s %3s %8s %7s %8s %7s %5s %5s %5s %5s %5s %7s %7s %5s %6s %6s %6s %6s %6s "
            "%10s %7s %7s %8s %6s\n",
            "per", "end_h", "rc", "cln", "peak_lbf", "rms_lbf", "peakall", "std_rms", "d_sh",
            "d_lg", "f_inj", "f_sec", "f_unx", "lcdeg_s", "fault_s", "unexp", "fcu_x", "fcd_x",
            "fcu_e", "vp_fpm", "fric_x", "substeps", "events", "xdev_in", "rss_kib", "wall_s");
}

static void print_row(FILE *f, int k, double end_h, const struct period *p, double dt)
{
    fprintf(f,
            "%3d %6.2f %3d %3d %8.2f %7.3f %8.2f %7.3f %5d %5d %5d %5d %5d %7.2f %7.2f %5lu %6.3f "
            "%6.3f %6.0f %6.1f %6.3f %10lu %7lu %7.3f %8ld %6.2f\n",
            k + 1, end_h, p->rc, p->rc_clean, p_peak(p), p_rms(p), p->peak_all_n / LBF, p_steady(p),
            p->drops_short, p->drops_long, p->faults_inj, p->faults_sec, p->faults_unexp,
            (double)p->lc_degraded_ticks * dt, (double)p->fault_ticks * dt, p->unexplained_ticks,
            p->fc_up_est / p->fc_up_plant, p->fc_down_est / p->fc_down_plant, p->fc_up_est / LBF,
            p->v_p_mps / FTMIN, p->fscale, p->substeps, p->events, p->x_dev_max_m / INCH,
            p->rss_kib, p->wall_s);
}

static void csv_row(FILE *f, int k, double end_h, const struct period *p, double dt)
{
    fprintf(f,
            "%d,%.4f,%d,%d,%.3f,%.4f,%.3f,%.4f,%d,%d,%d,%d,%d,%d,%.3f,%.3f,%lu,%.4f,%.4f,%.1f,%.1f,"
            "%.1f,%.1f,%.3f,%.4f,%lu,%lu,%.4f,%ld,%.3f\n",
            k + 1, end_h, p->rc, p->rc_clean, p_peak(p), p_rms(p), p->peak_all_n / LBF, p_steady(p),
            p->drops_short, p->drops_long, p->faults_inj, p->faults_sec, p->faults_unexp, p->missed,
            (double)p->lc_degraded_ticks * dt, (double)p->fault_ticks * dt, p->unexplained_ticks,
            p->fc_up_est / p->fc_up_plant, p->fc_down_est / p->fc_down_plant, p->fc_up_est / LBF,
            p->fc_down_est / LBF, p->fc_up_plant / LBF, p->fc_down_plant / LBF, p->v_p_mps / FTMIN,
            p->fscale, p->substeps, p->events, p->x_dev_max_m / INCH, p->rss_kib, p->wall_s);
}

static bool is_lc_fault(int f)
{
    return f >= SUPF_LOAD_CELL_STALE && f <= SUPF_LOAD_CELL_FROZEN;
}
static bool is_p_fault(int f)
{
    return f >= SUPF_PRESSURE_STALE && f <= SUPF_PRESSURE_FROZEN;
}

static bool any_latched(const struct supervisor *s)
{
    for (int f = 0; f < SUPF_COUNT; f++)
        if (s->latched[f])
            return true;
    return false;
}

/* The configuration at its defaults with the seed, the run's ticks, and the check that the
 * longest roll change the drift can ask for fits its slot, and its rise the travel. 0, or 2
 * (said on stderr). */
static int soak_config(struct soak *s)
{
    const struct opts *o = &s->o;
    struct accum_config *cfg = &s->cfg;
    config_defaults(cfg);
    cfg->sim.seed = (int)o->seed;
    if (config_finalize(cfg, s->err, sizeof s->err) != 0) {
        fprintf(stderr, "accum_soak: %s\n", s->err);
        return 2;
    }
    s->dt = cfg->loop_period_s;
    s->tick_ns = (uint64_t)llround(s->dt * 1e9);
    s->slot_s = o->rc_every_min * 60.0;
    const double period_s = o->period_min * 60.0;
    s->n_periods = (uint64_t)llround(o->hours * 60.0 / o->period_min);
    s->slot_ticks = (uint64_t)llround(s->slot_s / s->dt);
    s->period_ticks = (uint64_t)llround(period_s / s->dt);
    s->sec_ticks = (uint64_t)llround(1.0 / s->dt);
    s->n_ticks = s->n_periods * s->period_ticks;
    s->v0 = cfg->rc.v_process_mps;
    s->bc0 = cfg->rc.bc_s;
    s->n_spans = cfg->plant.n_spans;

    struct roll_change_params rc = cfg->rc;
    rc.v_process_mps = s->v0 * (1.0 + o->speed_drift);
    rc.bc_s = s->bc0 + BC_VAR_S;
    rc.t_start_s = RC_LEAD_S;
    rc.count = 1;
    struct profile pr;
    if (profile_roll_change(&rc, s->n_spans, &pr, s->err, sizeof s->err) != 0) {
        fprintf(stderr, "accum_soak: %s\n", s->err);
        return 2;
    }
    if (pr.t_end_s > s->slot_s) {
        fprintf(stderr,
                "accum_soak: --rc-every-min %g: a roll change with its %.0f s lead-in takes up "
                "to %.1f s (%.2f min) at the drift's highest speed; must be >= %.2f\n",
                o->rc_every_min, RC_LEAD_S, pr.t_end_s, pr.t_end_s / 60.0, pr.t_end_s / 60.0);
        return 2;
    }
    double top = cfg->sim.x_start_m + profile_max_rise(&pr, s->n_spans);
    if (top > cfg->plant.travel_m) {
        fprintf(stderr,
                "accum_soak: --speed-drift %g: the carriage would rise to %.1f in, above "
                "plant.travel = %.1f in\n",
                100.0 * o->speed_drift, top / INCH, cfg->plant.travel_m / INCH);
        return 2;
    }
    return 0;
}

/* --csv: the file and its header. 0, or 1 (said on stderr). */
static int open_csv(struct soak *s)
{
    const char *path = s->o.csv;
    if (mkdir_parent(path, s->err, sizeof s->err) != 0) {
        fprintf(stderr, "accum_soak: --csv %s\n", s->err);
        return 1;
    }
    s->csv = outfile_open(&s->csv_out, path, OUT_STREAM, s->err, sizeof s->err);
    if (!s->csv) {
        fprintf(stderr, "accum_soak: %s: cannot write CSV: %s\n", path, strerror(errno));
        return 1;
    }
    fprintf(s->csv, "period,end_h,roll_changes,clean,peak_lbf,rms_lbf,peak_all_lbf,steady_rms_lbf,"
                    "dropouts_short,dropouts_long,faults_injected,faults_secondary,faults_"
                    "unexpected,missed,"
                    "lc_degraded_s,fault_s,unexplained_ticks,fc_up_ratio,fc_down_ratio,"
                    "fc_up_est_lbf,fc_down_est_lbf,fc_up_plant_lbf,fc_down_plant_lbf,v_p_ftmin,"
                    "friction_scale,plant_substeps,plant_events,x_dev_max_in,rss_kib,wall_s\n");
    return 0;
}

/* The sim on the first slot's profile, the injectors, the supervisor and the loop with its
 * hook. 0, or 2 (said on stderr; the CSV abandoned). */
static int soak_setup(struct soak *s)
{
    const struct opts *o = &s->o;
    struct accum_config *cfg = &s->cfg;
    /* The run's own randomness: seeded, apart from the sensors' noise (cfg.hal.seed). */
    rng_seed(&s->rs, o->seed * 7919u + 17u);
    s->v_walk = 0.0;
    s->f_walk = 0.0;
    s->v_walk_max = 0.5 * o->speed_drift;
    s->v_cos = 0.5 * o->speed_drift;
    s->f_walk_max = 0.25 * o->friction_drift;
    s->f_sin = 0.75 * o->friction_drift;

    /* The first slot's profile, the sim created on it. */
    s->rcp = cfg->rc;
    s->rcp.count = 1;
    s->rcp.v_process_mps = s->v0 * (1.0 + s->v_cos);
    s->rcp.bc_s = s->bc0 + uniform(&s->rs, -BC_VAR_S, BC_VAR_S);
    s->rcp.t_start_s = RC_LEAD_S;
    if (profile_roll_change(&s->rcp, s->n_spans, &s->pr, s->err, sizeof s->err) != 0) {
        fprintf(stderr, "accum_soak: %s\n", s->err);
        if (s->csv)
            outfile_abort(&s->csv_out);
        return 2;
    }
    double p0 = (cfg->plant.m_c_kg * cfg->plant.g_mps2 + s->n_spans * cfg->ctl.t_ref_n) /
                cfg->plant.a_cyl_m2;
    s->hs = hal_sim_create(&cfg->plant, &s->pr, &cfg->hal, cfg->sim.x_start_m, p0, s->err,
                           sizeof s->err);
    if (!s->hs) {
        fprintf(stderr, "accum_soak: %s\n", s->err);
        if (s->csv)
            outfile_abort(&s->csv_out);
        return 2;
    }
    hal_sim_bind(s->hs, &s->h);
    /* Two injectors, off until a dropout arms one: the load cell's and the pressure's. */
    inj_bind(&s->inj_lc, &s->h, INJ_LOAD_CELL_STALE, 0.0, 0.0);
    inj_bind(&s->inj_p, &s->h, INJ_PRESSURE_STALE, 0.0, 0.0);
    sup_init(&s->sup, &cfg->sup, &cfg->ctl.model);
    struct runner_limits lim = {.max_age_load_cell_s = cfg->max_age_load_cell_s,
                                .max_age_pressure_s = cfg->max_age_pressure_s,
                                .max_age_speed_s = cfg->max_age_speed_s,
                                .overrun_fault_count = cfg->rt_overrun_count,
                                .overrun_fault_periods = cfg->rt_overrun_periods};
    s->t_ref_n = cfg->ctl.t_ref_n;
    s->x_start_m = cfg->sim.x_start_m;
    s->x_meas_m = cfg->sim.x_start_m;
    s->prev_clean = true;
    runner_init(&s->r, &s->h, &cfg->ctl, &lim, hook, s);
    runner_set_supervisor(&s->r, &s->sup);
    s->ps = hal_sim_plant(s->hs);
    s->pp = hal_sim_params(s->hs);
    return 0;
}

/* What the run is, what the columns mean, the header. */
static void print_intro(const struct soak *s)
{
    const struct opts *o = &s->o;
    const struct accum_config *cfg = &s->cfg;
    printf("accum_soak: %g h simulated, a report every %g min, a roll change every %g min, "
           "seed %" PRIu64 "\n",
           o->hours, o->period_min, o->rc_every_min, o->seed);
    printf("  strategy %s, %s plant, loop %.0f Hz lock-step; process speed %.0f ft/min +-%.1f %%, "
           "friction x1 +-%.0f %%, %g dropouts an hour\n",
           ctl_strategy_name(cfg->ctl.strategy),
           cfg->plant.model == PLANT_SPANS ? "34-span" : "averaged", 1.0 / s->dt, s->v0 / FTMIN,
           100.0 * o->speed_drift, 100.0 * o->friction_drift, o->dropouts_per_hour);
    printf(
        "  peak/rms: true load-cell span tension deviation over the clean roll changes (A to "
        "G + settling) ended in the period;\n"
        "  peakall: every roll change; std_rms: steady running; d_sh/d_lg: dropouts ridden "
        "through / long enough to fault;\n"
        "  f_inj/f_sec/f_unx: faults raised by a dropout / by its safe state before the line was "
        "back / neither; lcdeg_s, fault_s: time degraded "
        "(pressure-only) and in FAULT;\n"
        "  unexp: degraded or FAULT ticks outside any incident; fcu_x/fcd_x: friction estimate "
        "/ plant's, up/down; fcu_e: estimate, lbf;\n"
        "  fric_x: plant friction scale; xdev_in: carriage at point A against its start\n\n");
    print_header(stdout);
    fflush(stdout);
}

/* The loop's state before the first tick: the first dropout's time, nothing counted yet. */
static void loop_init(struct soak *s)
{
    s->inc = (struct incident){0};
    s->mean_gap_s = s->o.dropouts_per_hour > 0.0 ? 3600.0 / s->o.dropouts_per_hour : 0.0;
    s->next_drop_s =
        s->mean_gap_s > 0.0 ? -s->mean_gap_s * log(1.0 - rng_uniform(&s->rs)) : INFINITY;
    s->ack_at_ns = UINT64_MAX;
    s->rss_first = -1;
    s->rss_max_after = -1;
    s->wall0 = wall_now();
    s->wall_p = s->wall0;
}

/* The sim destroyed and the CSV abandoned: a run that stops on an error. 1. */
static int abort_run(struct soak *s)
{
    hal_sim_destroy(s->hs);
    if (s->csv)
        outfile_abort(&s->csv_out);
    return 1;
}

/* A new slot: the speed drifts (both drives' references together), then its roll change after
 * RC_LEAD_S, handed to the sim; the friction's walk steps. 0, or 1 (said on stderr). */
static int next_profile(struct soak *s, double t)
{
    s->v_walk += uniform(&s->rs, -0.1, 0.1) * s->v_walk_max;
    s->v_walk = s->v_walk > s->v_walk_max
                    ? s->v_walk_max
                    : (s->v_walk < -s->v_walk_max ? -s->v_walk_max : s->v_walk);
    s->rcp.v_process_mps =
        s->v0 * (1.0 + s->v_cos * cos(2.0 * M_PI * t / SPEED_PERIOD_S) + s->v_walk);
    s->rcp.bc_s = s->bc0 + uniform(&s->rs, -BC_VAR_S, BC_VAR_S);
    s->rcp.t_start_s = t + RC_LEAD_S;
    s->rcp.ef_s = 0.0; /* EF as long as the nominal return takes */
    int bad_rc = profile_roll_change(&s->rcp, s->n_spans, &s->pr, s->err, sizeof s->err);
    /* The line ends the payback where the carriage is home: a roll change that was disturbed
     * (a fault stopping the carriage) left it off its start, and this one's EF makes up the
     * measured offset, as far as the slot allows. */
    double off = s->x_meas_m - s->x_start_m;
    if (bad_rc == 0 && fabs(off) > 0.05 * INCH) {
        double room = t + s->slot_s - 1.0 - s->pr.t_end_s;
        double ef = s->pr.ef_s + off * s->n_spans / s->rcp.overspeed_mps;
        ef = ef > s->pr.ef_s + room ? s->pr.ef_s + room : ef;
        ef = ef < 0.25 * s->pr.ef_s ? 0.25 * s->pr.ef_s : ef;
        s->rcp.ef_s = ef;
        bad_rc = profile_roll_change(&s->rcp, s->n_spans, &s->pr, s->err, sizeof s->err);
        s->recentred++;
    }
    if (bad_rc != 0) {
        fprintf(stderr, "accum_soak: at %.0f s: %s\n", t, s->err);
        return 1;
    }
    hal_sim_set_profile(s->hs, &s->pr);
    s->f_walk += uniform(&s->rs, -0.1, 0.1) * s->f_walk_max;
    s->f_walk = s->f_walk > s->f_walk_max
                    ? s->f_walk_max
                    : (s->f_walk < -s->f_walk_max ? -s->f_walk_max : s->f_walk);
    return 0;
}

/* The slot's roll change measured from its point A; the last one's figures closed. */
static void rc_begin(struct soak *s)
{
    rc_finish(s);
    s->rc = (struct rc_meas){.active = true, .a_s = s->pr.t_rc_start_s[0], .end_s = s->pr.t_end_s};
    /* One that starts with the carriage off its start (a disturbed one before it) runs on other
     * conditions, and makes up the offset: not clean either. */
    s->rc.disturbed = fabs(s->x_meas_m - s->x_start_m) > X_DRIFT_LIMIT_IN * INCH;
    /* Nor one after a FAULT since the last: the cascade came back with the carriage at rest,
     * and what it picked up then stays until the motion (see docs/hardening.md, Soak). */
    s->rc.after_fault = s->fault_since_rc;
    s->rc.disturbed |= s->rc.after_fault;
    s->fault_since_rc = false;
}

/* A dropout: armed when due and the last incident is over. */
static void maybe_dropout(struct soak *s, uint64_t now_ns, double t)
{
    struct incident *inc = &s->inc;
    if (!((!inc->armed || inc->resolved) && t >= s->next_drop_s &&
          t < (double)s->n_ticks * s->dt - QUIET_END_S))
        return;
    int kind = (int)(rng_uniform(&s->rs) * 5.0);
    double age = kind <= D_LC_NAN ? s->cfg.max_age_load_cell_s : s->cfg.max_age_pressure_s;
    double len = 0.0;
    switch (kind) {
    case D_LC_STALE_SHORT:
    case D_P_STALE_SHORT:
        len = uniform(&s->rs, 0.2, 0.8) * age; /* inside the age limit: ridden through */
        break;
    case D_LC_STALE_LONG:
        len = uniform(&s->rs, 2.0, 30.0) * age;
        break;
    case D_P_STALE_LONG:
        len = uniform(&s->rs, 2.0, 25.0) * age;
        break;
    default: /* NaN: any length faults at once */
        len = uniform(&s->rs, 0.001, 1.0);
        break;
    }
    *inc = (struct incident){.armed = true,
                             .kind = kind,
                             .sig = kind <= D_LC_NAN ? 0 : 1,
                             .from_ns = now_ns,
                             .to_ns = now_ns + (uint64_t)llround(len * 1e9)};
    inc->primary = kind == D_LC_STALE_LONG  ? SUPF_LOAD_CELL_STALE
                   : kind == D_LC_NAN       ? SUPF_LOAD_CELL_NAN
                   : kind == D_P_STALE_LONG ? SUPF_PRESSURE_STALE
                                            : -1;
    struct inj *j = inc->sig == 0 ? &s->inj_lc : &s->inj_p;
    j->kind = kind == D_LC_NAN ? INJ_LOAD_CELL_NAN
                               : (inc->sig == 0 ? INJ_LOAD_CELL_STALE : INJ_PRESSURE_STALE);
    j->from_ns = inc->from_ns;
    j->to_ns = inc->to_ns;
    j->have_held = false;
    s->drops[kind]++;
    if (s->o.verbose)
        fprintf(stderr, "%.3f s: dropout %s for %.3f s (state %s)\n", t, drop_names[kind], len,
                sup_state_name(s->sup.state));
    if (inc->primary < 0)
        s->cur.drops_short++;
    else
        s->cur.drops_long++;
    s->next_drop_s += -s->mean_gap_s * log(1.0 - rng_uniform(&s->rs));
}

/* The operator: once the cause is gone, acknowledge (after a while, as a person would), again
 * if that cleared nothing, and ask for RUN if the line is not there. */
static void operator_acts(struct soak *s, uint64_t now_ns, double t)
{
    const struct incident *inc = &s->inc;
    bool cause_gone = !inc->armed || inc->resolved || now_ns >= inc->to_ns;
    if (cause_gone && any_latched(&s->sup)) {
        if (s->ack_at_ns == UINT64_MAX)
            s->ack_at_ns =
                now_ns + (uint64_t)llround(uniform(&s->rs, OP_DELAY_MIN_S, OP_DELAY_MAX_S) * 1e9);
        else if (now_ns >= s->ack_at_ns) {
            sup_ack(&s->sup);
            s->acks++;
            if (s->o.verbose)
                fprintf(stderr, "%.3f s: operator ack\n", t);
            s->ack_at_ns = now_ns + (uint64_t)llround(OP_RETRY_S * 1e9);
        }
    } else if (cause_gone && s->sup.state == SUP_STANDBY && !s->sup.want_run) {
        sup_mode(&s->sup, true);
        s->mode_requests++;
    } else if (cause_gone && s->sup.state == SUP_RUN && s->ack_at_ns != UINT64_MAX) {
        s->ack_at_ns = UINT64_MAX;
    }
}

/* The incident is over once the dropout has ended and the line is back in RUN with nothing
 * latched: a long dropout that raised nothing is a missed one. */
static void incident_resolve(struct soak *s, uint64_t now_ns, double t)
{
    struct incident *inc = &s->inc;
    if (inc->armed && !inc->resolved && now_ns >= inc->to_ns && !any_latched(&s->sup) &&
        s->sup.state == SUP_RUN) {
        inc->resolved = true;
        inc->resolved_ns = now_ns;
        if (inc->primary >= 0 && !inc->faulted) {
            s->missed_total++;
            s->cur.missed++;
            fprintf(stderr, "accum_soak: %.3f s: %s of %.3f s raised no %s\n",
                    (double)inc->from_ns * 1e-9, drop_names[inc->kind],
                    (double)(inc->to_ns - inc->from_ns) * 1e-9, sup_fault_name(inc->primary));
        }
        /* The next one no sooner than SPACING_S from now. */
        if (s->next_drop_s < t + SPACING_S)
            s->next_drop_s = t + SPACING_S;
    }
    s->in_incident = inc->armed && (!inc->resolved ||
                                    now_ns < inc->resolved_ns + (uint64_t)llround(GUARD_S * 1e9));
}

/* A fault raised: the dropout's own, a consequence of it (raised by its safe state before the
 * line was back), or unexpected. */
static void classify_raise(struct soak *s, const struct sup_event *e)
{
    struct incident *inc = &s->inc;
    bool same = inc->armed &&
                ((inc->sig == 0 && is_lc_fault(e->code)) || (inc->sig == 1 && is_p_fault(e->code)));
    bool in_win =
        e->t_ns >= inc->from_ns && e->t_ns <= inc->to_ns + (uint64_t)llround(EXPLAIN_AFTER_S * 1e9);
    /* ... or within GUARD_S of the line's return (a slack strip snapping back). */
    bool under_way =
        inc->armed && inc->primary >= 0 && e->t_ns >= inc->from_ns &&
        (!inc->resolved || e->t_ns < inc->resolved_ns + (uint64_t)llround(GUARD_S * 1e9));
    if (under_way && inc->resolved)
        inc->resolved = false; /* the incident goes on until the line is back again */
    if (same && in_win && inc->primary >= 0) {
        s->cur.faults_inj++;
        s->injected_total++;
        if (e->code == inc->primary)
            inc->faulted = true;
    } else if (under_way) {
        /* Raised by the dropout's safe state, before the line was back: a consequence of the
         * dropout, counted apart. */
        s->cur.faults_sec++;
        s->secondary_total++;
        if (s->o.verbose || s->printed_secondary++ < 10)
            fprintf(stderr,
                    "accum_soak: %.3f s: secondary fault %s (value %g) during the "
                    "incident of a %s at %.3f s for %.3f s\n",
                    (double)e->t_ns * 1e-9, sup_fault_name(e->code), e->value,
                    drop_names[inc->kind], (double)inc->from_ns * 1e-9,
                    (double)(inc->to_ns - inc->from_ns) * 1e-9);
    } else {
        s->cur.faults_unexp++;
        s->unexpected_total++;
        if (s->printed_unexpected++ < 20)
            fprintf(stderr,
                    "accum_soak: %.3f s: unexpected fault %s (value %g; last dropout: %s "
                    "at %.3f s for %.3f s)\n",
                    (double)e->t_ns * 1e-9, sup_fault_name(e->code), e->value,
                    inc->armed ? drop_names[inc->kind] : "none", (double)inc->from_ns * 1e-9,
                    (double)(inc->to_ns - inc->from_ns) * 1e-9);
    }
}

/* The supervisor's events: each fault raised classified. A cleared fault whose
 * acknowledgement came when nothing was latched counts too. */
static void sup_events(struct soak *s)
{
    const struct incident *inc = &s->inc;
    struct sup_event e;
    while (sup_next_event(&s->sup, &e)) {
        if (e.kind == SUPE_ACK && any_latched(&s->sup)) {
            /* The operator acknowledged with the dropout over, and a fault stayed. */
            if (inc->armed && !inc->resolved && inc->primary >= 0)
                s->acks_stuck++;
            else
                s->acks_void++;
        }
        if (s->o.verbose) {
            char line[160];
            sup_event_format(&e, line, sizeof line);
            fprintf(stderr, "  event %s\n", line);
        }
        if (e.kind != SUPE_RAISE)
            continue;
        classify_raise(s, &e);
    }
}

/* The roll change under way, once past its end at t: its figures into the period's. */
static void rc_end(struct soak *s, double t)
{
    const struct rc_meas *m = &s->rc;
    if (s->o.verbose)
        fprintf(stderr,
                "%.3f s: roll change from %.3f s: peak %.2f lbf at A + %.3f s, RMS %.3f "
                "lbf%s\n",
                t, m->a_s, m->peak_n / LBF, m->peak_t - m->a_s,
                m->n ? sqrt(m->sq / (double)m->n) / LBF : 0.0, m->disturbed ? " (disturbed)" : "");
    rc_finish(s);
    s->rc_done++;
}

/* Period pk ends at t_after: its row printed (and written to the CSV), kept if it is the
 * first, as the last, and cleared for the next. */
static void period_end(struct soak *s, int pk, double t_after)
{
    struct period *p = &s->cur;
    p->substeps = s->ps->substeps - s->substeps0;
    p->events = s->ps->events - s->events0;
    s->substeps0 = s->ps->substeps;
    s->events0 = s->ps->events;
    p->fc_up_est = s->fc_up;
    p->fc_down_est = s->fc_down;
    p->fc_up_plant = s->pp->fr.coulomb_up_n;
    p->fc_down_plant = s->pp->fr.coulomb_down_n;
    p->v_p_mps = s->pr.v_p_mps;
    p->fscale = s->pp->fr.coulomb_up_n / (s->cfg.plant.fr.coulomb_up_n);
    p->rss_kib = rss_kib();
    double w = wall_now();
    p->wall_s = w - s->wall_p;
    s->wall_p = w;
    s->unexplained_total += p->unexplained_ticks;
    if (p->x_dev_max_m > s->x_dev_max_all)
        s->x_dev_max_all = p->x_dev_max_m;
    print_row(stdout, pk, t_after / 3600.0, p, s->dt);
    fflush(stdout);
    if (s->csv)
        csv_row(s->csv, pk, t_after / 3600.0, p, s->dt);
    if (pk == 0) {
        s->first = *p;
        s->rss_first = p->rss_kib;
    } else if (p->rss_kib > s->rss_max_after) {
        s->rss_max_after = p->rss_kib;
    }
    s->last = *p;
    memset(p, 0, sizeof *p);
}

/* Tick k: a new slot's roll change, the friction, the carriage at point A, the dropouts and
 * the operator, the loop's cycle, the supervisor's events, the roll change's and the period's
 * end. 0, or 1 if the run stops on an error (said on stderr). */
static int soak_tick(struct soak *s, uint64_t k)
{
    const uint64_t now_ns = k * s->tick_ns; /* this tick's time */
    const double t = (double)now_ns * 1e-9;
    if (k % s->slot_ticks == 0) {
        if (k > 0 && next_profile(s, t) != 0)
            return abort_run(s);
        rc_begin(s);
    }
    if (k % s->sec_ticks == 0)
        hal_sim_set_friction_scale(s->hs, 1.0 + s->f_sin * sin(2.0 * M_PI * t / FRIC_PERIOD_S) +
                                              s->f_walk);
    if (s->rc.active && fabs(t - s->rc.a_s) < 0.5 * s->dt) {
        double dev = fabs(s->ps->x_c_m - s->x_start_m);
        if (s->prev_clean && dev > s->cur.x_dev_max_m)
            s->cur.x_dev_max_m = dev;
        if (!s->prev_clean && dev > s->x_dev_after_disturbed)
            s->x_dev_after_disturbed = dev;
    }
    maybe_dropout(s, now_ns, t);
    operator_acts(s, now_ns, t);
    incident_resolve(s, now_ns, t);
    if (runner_tick(&s->r) != 0) {
        fprintf(stderr, "accum_soak: the sim clock failed at tick %" PRIu64 "\n", k);
        return abort_run(s);
    }
    sup_events(s);
    const double t_after = (double)(now_ns + s->tick_ns) * 1e-9;
    if (s->rc.active && t >= s->rc.end_s)
        rc_end(s, t);
    if ((k + 1) % s->period_ticks == 0)
        period_end(s, (int)((k + 1) / s->period_ticks) - 1, t_after);
    return 0;
}

/* A criterion's line: "ok" or "FAIL" and why; a failure counted in *fails, and said on stderr
 * with --check. */
static void verdict_line(const struct soak *s, bool ok, int *fails, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void verdict_line(const struct soak *s, bool ok, int *fails, const char *fmt, ...)
{
    char why[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    printf("  %-4s %s\n", ok ? "ok" : "FAIL", why);
    if (!ok) {
        (*fails)++;
        if (s->o.check)
            fprintf(stderr, "accum_soak: criterion failed: %s\n", why);
    }
}

/* The run's totals and the verdict on each stability criterion, then the notes. Returns the
 * number of criteria failed. */
static int verdict(const struct soak *s, double wall_total)
{
    const struct period *first = &s->first, *last = &s->last;
    const struct supervisor *sup = &s->sup;
    const struct runner *r = &s->r;
    const double sim_s = (double)s->n_ticks * s->dt;
    printf("\n%" PRIu64 " ticks, %.1f h simulated in %.1f s wall (%.0fx real time); %" PRIu64
           " roll changes; dropouts: %d + %d load cell stale (short + long), %d load cell NaN, "
           "%d + %d pressure stale; %d acks, %d mode requests\n",
           s->n_ticks, sim_s / 3600.0, wall_total, wall_total > 0 ? sim_s / wall_total : 0.0,
           s->rc_done, s->drops[D_LC_STALE_SHORT], s->drops[D_LC_STALE_LONG], s->drops[D_LC_NAN],
           s->drops[D_P_STALE_SHORT], s->drops[D_P_STALE_LONG], s->acks, s->mode_requests);
    int fails = 0;
    bool have_rc = first->rc_clean > 0 && last->rc_clean > 0;
    verdict_line(s, have_rc, &fails,
                 "clean roll changes in the first and the last period: %d and %d (> 0)",
                 first->rc_clean, last->rc_clean);
    if (have_rc) {
        double rp = p_peak(last) / p_peak(first), rr = p_rms(last) / p_rms(first);
        verdict_line(
            s, rp <= RC_GROWTH_LIMIT, &fails,
            "peak tension deviation: first period %.2f lbf, last %.2f lbf (x%.3f, limit x%.2f)",
            p_peak(first), p_peak(last), rp, RC_GROWTH_LIMIT);
        verdict_line(
            s, rr <= RC_GROWTH_LIMIT, &fails,
            "RMS tension deviation: first period %.3f lbf, last %.3f lbf (x%.3f, limit x%.2f)",
            p_rms(first), p_rms(last), rr, RC_GROWTH_LIMIT);
    }
    if (s->n_periods > 1) {
        long g = s->rss_max_after - s->rss_first;
        verdict_line(s, s->rss_first > 0 && g <= RSS_GROWTH_KIB, &fails,
                     "RSS: %ld KiB after the first period, at most %ld KiB after it (growth %ld "
                     "KiB, limit %ld)",
                     s->rss_first, s->rss_max_after, g, RSS_GROWTH_KIB);
    }
    verdict_line(s, s->unexpected_total == 0, &fails,
                 "unexpected faults (not raised by a dropout, or by one inside the age limit): "
                 "%lu (limit 0); faults raised by the dropouts: %lu",
                 s->unexpected_total, s->injected_total);
    verdict_line(s, s->missed_total == 0, &fails,
                 "long dropouts that raised no fault: %lu (limit 0)", s->missed_total);
    verdict_line(s,
                 r->write_errors == 0 && r->timing.overruns == 0 && !r->timing.fault &&
                     atomic_load(&sup->ev_lost) == 0 && s->acks_void == 0,
                 &fails,
                 "loop counters: valve write errors %lu, overruns %lu, events lost %lu, "
                 "acknowledgements that left a fault latched %d (limit 0 each)",
                 r->write_errors, r->timing.overruns, (unsigned long)atomic_load(&sup->ev_lost),
                 s->acks_void);
    verdict_line(s, s->unexplained_total == 0, &fails,
                 "degraded or FAULT ticks outside an incident: %lu (limit 0)",
                 s->unexplained_total);
    verdict_line(s, sup->state == SUP_RUN && !any_latched(sup), &fails,
                 "the end: supervisor %s, %s latched", sup_state_name(sup->state),
                 any_latched(sup) ? "faults" : "nothing");
    verdict_line(s, s->x_dev_max_all / INCH <= X_DRIFT_LIMIT_IN, &fails,
                 "carriage at point A after a clean roll change: at most %.3f in from its start "
                 "(limit %.1f in); after a disturbed one %.2f in, made up at the next (%d EFs "
                 "adjusted)",
                 s->x_dev_max_all / INCH, X_DRIFT_LIMIT_IN, s->x_dev_after_disturbed / INCH,
                 s->recentred);
    printf("  note: secondary faults (raised during a dropout's incident by its safe state, "
           "before the line was back): %lu; acknowledgements during them that left a fault "
           "latched: %d%s\n",
           s->secondary_total, s->acks_stuck, s->secondary_total ? " (listed on stderr)" : "");
    printf("  note: roll changes that began after a FAULT (not clean): %d, the worst peak %.2f "
           "lbf\n",
           s->n_after_fault, s->after_fault_peak / LBF);
    printf(
        "  friction estimate / plant at the end: up %.3f, down %.3f (first period: %.3f, %.3f)\n",
        last->fc_up_est / last->fc_up_plant, last->fc_down_est / last->fc_down_plant,
        first->fc_up_est / first->fc_up_plant, first->fc_down_est / first->fc_down_plant);
    printf("  plant events per roll change: first period %.1f, last %.1f\n",
           first->rc ? (double)first->events / first->rc : 0.0,
           last->rc ? (double)last->events / last->rc : 0.0);
    printf("%s: %d criteria failed\n", fails ? "FAIL" : "PASS", fails);
    return fails;
}

int main(int argc, char **argv)
{
    static struct soak s;
    if (parse(argc, argv, &s.o) != 0)
        return 2;
    int rc = soak_config(&s);
    if (rc != 0)
        return rc;
    if (s.o.csv && open_csv(&s) != 0)
        return 1;
    if ((rc = soak_setup(&s)) != 0)
        return rc;
    print_intro(&s);
    loop_init(&s);
    for (uint64_t k = 0; k < s.n_ticks; k++)
        if (soak_tick(&s, k) != 0)
            return 1;
    double wall_total = wall_now() - s.wall0;
    int rc_exit = 0;
    if (s.csv && outfile_close(&s.csv_out, s.err, sizeof s.err) != 0) {
        fprintf(stderr, "accum_soak: %s\n", s.err);
        rc_exit = 1;
    }
    int fails = verdict(&s, wall_total);
    hal_sim_destroy(s.hs);
    if (rc_exit)
        return rc_exit;
    return s.o.check && fails ? 1 : 0;
}
