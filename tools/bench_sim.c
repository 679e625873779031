/* bench_sim - closed-loop simulation speed (controller + sim HAL + plant) on the averaged and on
 * the 34-span plant, one core, as real-time factor and steps per second; and the integrator's
 * convergence: the roll-change peak tension deviation at the default substep and at half of it,
 * on every preset.
 * A benchmark, not a test: it prints figures and says whether the targets were met. */
#define _GNU_SOURCE
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/utsname.h>

#include "params.h"
#include "sim.h"

/* The defaults, then preset (if not NULL), then plant.model = model (if not NULL); the substep
 * scaled by substep_scale. */
static int configure(struct accum_config *c, const char *preset, const char *model,
                     double substep_scale)
{
    char err[512];
    config_defaults(c);
    if ((preset && config_apply_preset(c, preset, err, sizeof err) != 0) ||
        (model && param_set(c, "plant.model", model, err, sizeof err) != 0) ||
        config_finalize(c, err, sizeof err) != 0) {
        fprintf(stderr, "bench_sim: %s\n", err);
        return -1;
    }
    c->plant.substep_s *= substep_scale;
    return 0;
}

static void cpu_name(char *buf, size_t len)
{
    snprintf(buf, len, "unknown CPU");
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (!f)
        return;
    char line[512];
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, "model name", 10) == 0) {
            char *c = strchr(line, ':');
            if (c) {
                snprintf(buf, len, "%s", c + 2);
                buf[strcspn(buf, "\n")] = '\0';
            }
            break;
        }
    }
    fclose(f);
}

int main(int argc, char **argv)
{
    int reps = argc > 1 ? atoi(argv[1]) : 5;
    if (reps < 1)
        reps = 1;
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(0, &set);
    int pinned = sched_setaffinity(0, sizeof set, &set) == 0;
    char cpu[256];
    cpu_name(cpu, sizeof cpu);
    struct utsname u;
    uname(&u);
    printf("bench_sim: %s, %s %s, %s, best of %d runs\n", cpu, u.sysname, u.release,
           pinned ? "pinned to CPU 0" : "not pinned", reps);
    printf("scenario: the default roll change (%s), strategy full, no CSV or plot\n\n",
           "181 s simulated, 1 kHz loop");
    printf("%-8s %10s %10s %12s %14s %16s %8s\n", "plant", "sim s", "wall s", "x real time",
           "ticks/s", "substeps/s", "target");
    static struct accum_config c;
    const char *models[] = {"average", "spans"};
    const double target[] = {2000.0, 300.0};
    int missed = 0;
    for (int m = 0; m < 2; m++) {
        if (configure(&c, NULL, models[m], 1.0) != 0)
            return 1;
        struct sim_outputs o = {0};
        struct sim_summary s, best = {0};
        double best_wall = INFINITY;
        for (int r = 0; r < reps; r++) {
            char err[512];
            if (sim_run(&c, &o, &s, err, sizeof err) != 0) {
                fprintf(stderr, "bench_sim: %s\n", err);
                return 1;
            }
            if (s.wall_seconds < best_wall) {
                best_wall = s.wall_seconds;
                best = s;
            }
        }
        double rtf = best.sim_seconds / best_wall;
        int met = rtf >= target[m];
        missed += !met;
        printf("%-8s %10.1f %10.4f %12.0f %14.0f %16.0f %5.0fx %s\n", models[m], best.sim_seconds,
               best_wall, rtf, best.ticks / best_wall, best.plant_substeps / best_wall, target[m],
               met ? "met" : "MISSED");
    }
    printf("\nconvergence: roll-change peak tension deviation at the default substep and at half "
           "of it, every preset\n");
    printf("%-22s %12s %14s %14s %10s\n", "preset", "substep s", "peak lbf", "peak at h/2",
           "change");
    for (int i = 0; i < config_preset_count(); i++) {
        const char *name = config_preset_name(i);
        double peak[2];
        double h = 0.0;
        for (int k = 0; k < 2; k++) {
            if (configure(&c, name, NULL, k == 0 ? 1.0 : 0.5) != 0)
                return 1;
            if (k == 0)
                h = c.plant.substep_s;
            struct sim_outputs o = {0};
            struct sim_summary s;
            char err[512];
            if (sim_run(&c, &o, &s, err, sizeof err) != 0) {
                fprintf(stderr, "bench_sim: %s\n", err);
                return 1;
            }
            peak[k] = s.peak_dev_lbf;
        }
        double d = fabs(peak[0] - peak[1]);
        missed += !(d < 0.5);
        printf("%-22s %12.2g %14.3f %14.3f %9.3f %s\n", name, h, peak[0], peak[1], d,
               d < 0.5 ? "< 0.5 lbf: met" : ">= 0.5 lbf: MISSED");
    }
    printf("\n(the span model shortens its substep further where the idler-roll modes need it)\n");
    /* A benchmark reports its targets; the exit status says only whether it ran (the speed
     * targets are this project's development machine's, and a shared or slower one misses
     * them). */
    if (missed)
        printf("%d target%s missed\n", missed, missed == 1 ? "" : "s");
    return 0;
}
