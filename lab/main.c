/* main.c - accumlab: the lab's commands, which accumctl hands over (accumctl sim runs
 * accumlab sim): sim, paper, identify, tune and trend. They simulate, reproduce, fit and plot;
 * the daemon (accumctl run) links none of this. Exit status: 0 ok, 1 runtime failure, 2 bad
 * usage or a bad parameter (the message names the parameter and its limit). */
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "busrig.h"
#include "cli.h"
#include "identify.h"
#include "paper.h"
#include "params.h"
#include "sim.h"
#include "trend.h"
#include "tune.h"
#include "units.h"
#include "version.h"

static void lab_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl sim|paper|identify|tune|trend [options]   (or accumlab COMMAND)\n"
            "\n"
            "The lab's commands, apart from the daemon (see accumctl help):\n"
            "  sim      run a scenario closed loop against the simulated plant\n"
            "  paper    the papers' figures recomputed from the presets, beside the papers' own\n"
            "  identify friction from logs of carriage motion; --boost-sweep\n"
            "  tune     relay auto-tune of the pressure loop, then the tension loop\n"
            "  trend    tension and pressure of a running controller's last seconds, plotted\n"
            "Each takes --help.\n");
}

static void sim_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl sim [--scenario roll-change|hold|step] [--preset NAME]\n"
            "                    [--config FILE] [--set name=value]... [--csv FILE]\n"
            "                    [--plot FILE.png] [--summary-json FILE] [--realtime] [--quiet]\n"
            "                    [--events FILE] [--socket PATH [--hmi]] [--bus tcp|rtu] [--rt]\n"
            "                    [--replay FILE]\n"
            "\n"
            "Runs the scenario against the simulated plant in lock-step on a synthetic clock\n"
            "(as fast as it goes; --realtime paces it to the wall clock), prints a summary and\n"
            "writes the CSV log, the JSON summary and the PNG plot asked for, each into its\n"
            "folder, made with its parents if missing. SIGINT (Ctrl-C) or SIGTERM ends the run\n"
            "at the next tick with all of them written for the part it ran (\"stopped by\"),\n"
            "exit 130 or 143.\n"
            "\n"
            "  --scenario S       roll-change (default): the rewind roll change of Fig. 2;\n"
            "                     hold: constant line speed; step: tension set-point step\n"
            "                     while the carriage rises steadily\n"
            "  --preset NAME      start from a preset instead of the defaults:\n");
    config_list_presets(out);
    fprintf(out, "  --config FILE      INI file: 'name = value' lines, [section] for dotted names\n"
                 "  --set name=value   override one parameter (repeatable)\n"
                 "  --csv FILE         CSV log (every log.decimation-th tick)\n"
                 "  --plot FILE.png    tension, pressure, carriage and line speeds against time\n"
                 "  --summary-json F   summary as JSON\n"
                 "  --replay FILE      the line's history: the line speeds and the drives'\n"
                 "                     references of a recorded log (the flight recorder's or\n"
                 "                     sim --csv's) drive the plant, from the log's first\n"
                 "                     carriage position and pressure, for the log's span\n"
                 "  --realtime         pace the simulation to the wall clock\n"
                 "  --rt               with --realtime: accumctl run's real-time set-up (rt.*):\n"
                 "                     the loop SCHED_FIFO on rt.cpu, memory locked, the other\n"
                 "                     threads ordinary, off the loop's CPU\n"
                 "  --quiet            no printed summary\n"
                 "  --events FILE      append the supervisor's events (faults, states) to FILE\n"
                 "                     (sim.fault, sim.fault_at, sim.fault_for inject a fault)\n"
                 "  --socket PATH      serve the command socket there (accumctl status, get,\n"
                 "                     set, ack, mode, log --socket PATH), with --realtime; a\n"
                 "                     file there that is not a socket, or a socket another\n"
                 "                     accumctl serves, is refused (exit 1); SIGHUP reloads\n"
                 "  --hmi              with --socket (refused without it, exit 2): the HMI tags\n"
                 "                     on Modbus TCP too (hmi.*)\n"
                 "  --bus tcp|rtu      the loop over the real protocol stacks, in lock-step: the\n"
                 "                     signals enabled on Modbus (modbus.<signal>.*) read by the\n"
                 "                     controller's Modbus client from a simulated device over\n"
                 "                     loopback TCP or a pseudo-terminal (RTU), the valve driven\n"
                 "                     by its CiA 408 master over a socketpair; the same bytes\n"
                 "                     on every run\n");
}

/* sim's options beside the common ones: its outputs, the scenario and the bus. */
struct sim_cli {
    struct cli common;
    struct sim_outputs out;
    int quiet;
};

static int sim_option(void *ctx, int argc, char **argv, int *i)
{
    struct sim_cli *c = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--scenario") || !strcmp(a, "--csv") || !strcmp(a, "--plot") ||
        !strcmp(a, "--summary-json") || !strcmp(a, "--events") || !strcmp(a, "--socket") ||
        !strcmp(a, "--bus") || !strcmp(a, "--replay")) {
        if (cli_need_arg(argc, argv, *i))
            return 2;
        const char *v = argv[++*i];
        if (!strcmp(a, "--scenario"))
            c->common.scenario = v;
        else if (!strcmp(a, "--csv"))
            c->out.csv_path = v;
        else if (!strcmp(a, "--plot"))
            c->out.plot_path = v;
        else if (!strcmp(a, "--events"))
            c->out.events_path = v;
        else if (!strcmp(a, "--socket"))
            c->out.socket_path = v;
        else if (!strcmp(a, "--replay"))
            c->out.replay_path = v;
        else if (!strcmp(a, "--bus")) {
            c->out.bus = !strcmp(v, "tcp") ? BUSRIG_TCP : !strcmp(v, "rtu") ? BUSRIG_RTU : -1;
            if (c->out.bus < 0) {
                fprintf(stderr, "accumctl: --bus %s: must be tcp or rtu\n", v);
                return 2;
            }
        } else
            c->out.json_path = v;
        return 1;
    }
    if (!strcmp(a, "--hmi"))
        c->out.hmi = true;
    else if (!strcmp(a, "--realtime"))
        c->out.realtime = true;
    else if (!strcmp(a, "--rt"))
        c->out.rt = true;
    else if (!strcmp(a, "--quiet"))
        c->quiet = 1;
    else
        return 0;
    return 1;
}

static int cmd_sim(int argc, char **argv)
{
    /* First: a signal from here on ends (or reloads) the run at a tick boundary, not halfway
     * through setting it up. */
    sim_catch_signals();
    struct sim_cli c;
    memset(&c, 0, sizeof c);
    int rc = cli_parse(argc, argv, &c.common, sim_option, &c, sim_usage);
    if (rc)
        return rc;
    if (c.out.rt && !c.out.realtime) {
        fprintf(stderr, "accumctl: --rt needs --realtime (a real-time loop on the synthetic "
                        "clock would hold a CPU for the whole run)\n");
        return 2;
    }
    static struct accum_config cfg;
    rc = cli_build_config(&c.common, &cfg);
    if (rc)
        return rc;
    char err[512];
    if (sim_check_outputs(&cfg, &c.out, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 2;
    }
    /* The plot's paths go into a gnuplot script between single quotes. */
    const char *quoted = c.out.plot_path && strchr(c.out.plot_path, '\'') ? c.out.plot_path
                         : c.out.plot_path && c.out.csv_path && strchr(c.out.csv_path, '\'')
                             ? c.out.csv_path
                             : NULL;
    if (quoted) {
        fprintf(stderr, "accumctl: %s: a path with a ' cannot be plotted (gnuplot quotes it)\n",
                quoted);
        return 2;
    }
    /* Two options naming one file would overwrite or interleave each other, or the output its
     * own input: refused before anything is written. --plot writes its data beside the image
     * when no --csv is given, and its script always. */
    char plot_csv[4200], plot_gp[4200];
    if (c.out.plot_path) {
        snprintf(plot_csv, sizeof plot_csv, "%s.csv", c.out.plot_path);
        snprintf(plot_gp, sizeof plot_gp, "%s.gp", c.out.plot_path);
    }
    const struct named_path paths[] = {
        {"--config", c.common.config, false},
        {"--replay", c.out.replay_path, false},
        {"--csv", c.out.csv_path, true},
        {"--summary-json", c.out.json_path, true},
        {"--events", c.out.events_path, true},
        {"--plot", c.out.plot_path, true},
        {"--plot's data", c.out.plot_path && !c.out.csv_path ? plot_csv : NULL, true},
        {"--plot's script", c.out.plot_path ? plot_gp : NULL, true},
        {"--socket", c.out.socket_path, true},
    };
    if (cli_refuse_same_files(paths, (int)(sizeof paths / sizeof paths[0]), NULL))
        return 2;
    if (cli_output_folder("--csv", c.out.csv_path) ||
        cli_output_folder("--events", c.out.events_path) ||
        cli_check_output("--plot", c.out.plot_path) ||
        cli_check_output("--summary-json", c.out.json_path))
        return 1;
    /* A command-socket client that hangs up before its answer must not end the controller. */
    if (c.out.socket_path)
        signal(SIGPIPE, SIG_IGN);
    cfg.hal.realtime = c.out.realtime;
    c.common.socket_path = c.out.socket_path;
    cli_reload_from(&c.common);
    c.out.reload = cli_reload;
    struct sim_summary sum;
    if (sim_run(&cfg, &c.out, &sum, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return sum.refused ? 2 : 1;
    }
    if (!c.quiet)
        sim_summary_print(&sum, stdout);
    if (!c.quiet && c.out.csv_path)
        printf("  csv log:      %s\n", c.out.csv_path);
    if (!c.quiet && c.out.json_path)
        printf("  json summary: %s\n", c.out.json_path);
    if (!c.quiet && c.out.plot_path)
        printf("  plot:         %s\n", c.out.plot_path);
    /* Cut short by a signal: everything written, and the shell's status for that signal. */
    return sum.stop_signal ? 128 + sum.stop_signal : 0;
}

static void paper_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl paper [--out DIR] [--preset NAME] [--config FILE]\n"
            "                      [--set name=value]...\n"
            "\n"
            "Recomputes the papers' figures from the configuration (seed 000's ALCOA line, seed\n"
            "001's heave rig), prints them beside the papers' own, runs Table I by simulation\n"
            "and draws the plots, each with its gnuplot script and data beside it.\n"
            "\n"
            "  --out DIR       where the plots go (default out/paper, made with its parents)\n"
            "  --preset NAME   start from a preset (see accumctl sim --help)\n"
            "  --config FILE   INI file: 'name = value' lines, [section] for dotted names\n"
            "  --set name=value  override one parameter (repeatable)\n");
}

static int paper_option(void *ctx, int argc, char **argv, int *i)
{
    if (strcmp(argv[*i], "--out") != 0)
        return 0;
    if (cli_need_arg(argc, argv, *i))
        return 2;
    *(const char **)ctx = argv[++*i];
    return 1;
}

static int cmd_paper(int argc, char **argv)
{
    const char *dir = "out/paper";
    struct cli c;
    static struct accum_config cfg;
    int rc = cli_parse_config(argc, argv, paper_option, &dir, paper_usage, &c, &cfg);
    if (rc)
        return rc;
    char err[512];
    if (paper_run(&cfg, dir, stdout, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 1;
    }
    return 0;
}

static void identify_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl identify [--preset NAME] [--config FILE] [--set name=value]...\n"
            "                         [--col KEY=COLUMN]... [--si] [--write FILE] [--boost-sweep]\n"
            "                         LOG.csv...\n"
            "\n"
            "Fits the carriage friction from the force balance P A - M g - N t - M a, with the\n"
            "geometry of the configuration, and prints each value with its standard error.\n"
            "The logs are accumctl's own (accumctl sim --csv, every tick: --set\n"
            "log.decimation=1) or any CSV with a header; --col names its columns (keys:\n"
            "time, position, velocity, pressure, tension, p_ref), in s, in, in/s, psi, lbf, or\n"
            "in SI with --si. --write FILE writes the comp.* parameters for --config.\n"
            "--boost-sweep: logs of the paper's practice at several boosts; prints the boost\n"
            "that zeroes the load-cell change during the steady rise.\n");
}

struct identify_cli {
    struct id_columns cols;
    const char *write;
    bool sweep;
    const char *files[64];
    int nf;
};

/* --col KEY=COLUMN into the column names. Returns 1, or 2 after printing the error. */
static int identify_col(struct identify_cli *d, const char *v)
{
    const char *eq = strchr(v, '=');
    if (!eq) {
        fprintf(stderr, "accumctl: --col %s: expected KEY=COLUMN\n", v);
        return 2;
    }
    size_t k = (size_t)(eq - v);
    const char **slot = NULL;
    if (k == 4 && !strncmp(v, "time", 4))
        slot = &d->cols.time;
    else if (k == 8 && !strncmp(v, "position", 8))
        slot = &d->cols.position;
    else if (k == 8 && !strncmp(v, "velocity", 8))
        slot = &d->cols.velocity;
    else if (k == 8 && !strncmp(v, "pressure", 8))
        slot = &d->cols.pressure;
    else if (k == 7 && !strncmp(v, "tension", 7))
        slot = &d->cols.tension;
    else if (k == 5 && !strncmp(v, "p_ref", 5))
        slot = &d->cols.p_ref;
    if (!slot) {
        fprintf(stderr,
                "accumctl: --col %s: unknown key (time, position, velocity, pressure, "
                "tension, p_ref)\n",
                v);
        return 2;
    }
    *slot = eq + 1;
    return 1;
}

static int identify_option(void *ctx, int argc, char **argv, int *i)
{
    struct identify_cli *d = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--si")) {
        d->cols.si = true;
    } else if (!strcmp(a, "--boost-sweep")) {
        d->sweep = true;
    } else if (!strcmp(a, "--write") || !strcmp(a, "--col")) {
        if (cli_need_arg(argc, argv, *i))
            return 2;
        const char *v = argv[++*i];
        if (!strcmp(a, "--col"))
            return identify_col(d, v);
        d->write = v;
    } else if (!strcmp(a, "--help") || !strcmp(a, "-h") || a[0] == '-') {
        return 0; /* cli_parse's: the help, or an unknown option */
    } else if (d->nf < 64) {
        d->files[d->nf++] = a;
    } else {
        fprintf(stderr, "accumctl: at most 64 logs\n");
        return 2;
    }
    return 1;
}

/* The fit (or the boost sweep) of the logs read, printed; the comp.* lines written if asked.
 * Returns the exit status. */
static int identify_fit(const struct identify_cli *d, struct id_log *logs,
                        const struct accum_config *cfg)
{
    const char *const *files = d->files;
    const char *write = d->write;
    int nf = d->nf, rc = 0;
    char err[512];
    if (d->sweep) {
        struct boost_sweep bs;
        if (id_boost_sweep(logs, nf, &bs, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            rc = 1;
        } else {
            printf("boost sweep: load-cell change during the steady rise\n");
            for (int i = 0; i < bs.n; i++)
                printf("  %-40s boost %6.1f psi  dT %+7.1f lbf\n", files[i], bs.boost_pa[i] / PSI,
                       bs.dt_n[i] / LBF);
            printf("  slope %.3f lbf/psi; the boost that zeroes dT: %.1f psi\n",
                   bs.slope_n_per_pa * PSI / LBF, bs.zero_boost_pa / PSI);
        }
    } else {
        struct id_result r;
        if (id_friction(logs, nf, cfg, &r, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            rc = 1;
        } else {
            id_print(&r, stdout);
            if (write) {
                if (id_write_config(&r, write, err, sizeof err) != 0) {
                    fprintf(stderr, "accumctl: %s\n", err);
                    rc = 1;
                } else {
                    printf("compensation parameters written to %s (use: --config %s)\n", write,
                           write);
                }
            }
        }
    }
    return rc;
}

static int cmd_identify(int argc, char **argv)
{
    struct identify_cli d;
    memset(&d, 0, sizeof d);
    id_columns_default(&d.cols);
    struct cli c = {0};
    int rc = cli_parse(argc, argv, &c, identify_option, &d, identify_usage);
    if (rc)
        return rc;
    if (d.nf == 0) {
        fprintf(stderr,
                "accumctl: identify needs at least one log (see accumctl identify --help)\n");
        return 2;
    }
    /* --write over a log or the configuration would destroy what the fit is read from (the
     * file would hold the comp.* lines alone): refused, nothing read or written. */
    if (d.write) {
        struct named_path paths[66] = {{"--write", d.write, true}, {"--config", c.config, false}};
        for (int i = 0; i < d.nf; i++)
            paths[2 + i] = (struct named_path){"the log", d.files[i], false};
        if (cli_refuse_same_files(paths, 2 + d.nf, NULL))
            return 2;
    }
    static struct accum_config cfg;
    rc = cli_build_config(&c, &cfg);
    if (rc)
        return rc;
    static struct id_log logs[64];
    char err[512];
    for (int i = 0; i < d.nf; i++) {
        if (id_load_csv(d.files[i], &d.cols, &logs[i], err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            for (int j = 0; j < i; j++)
                id_free(&logs[j]);
            return 2;
        }
    }
    rc = identify_fit(&d, logs, &cfg);
    for (int i = 0; i < d.nf; i++)
        id_free(&logs[i]);
    return rc;
}

static void tune_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl tune [--preset NAME] [--config FILE] [--set name=value]...\n"
            "                     [--loop pressure|both] [--write FILE]\n"
            "\n"
            "Relay auto-tune (Astrom-Hagglund) against the bound backend (here the\n"
            "simulated plant): the pressure loop with the carriage at rest, then the tension\n"
            "loop, through the cascade's own pressure loop, while the carriage rises steadily\n"
            "through the roll change's stroke (the smallest ultimate gain on the way counts).\n"
            "Prints the ultimate gain and period measured, the gains suggested and the step\n"
            "overshoot they promise; --write FILE writes them for --config. Refuses at an\n"
            "end stop or with the pressure outside p_ref_min .. p_ref_max.\n");
}

struct tune_cli {
    const char *write;
    bool tension;
};

static int tune_option(void *ctx, int argc, char **argv, int *i)
{
    struct tune_cli *t = ctx;
    const char *a = argv[*i];
    if (strcmp(a, "--write") && strcmp(a, "--loop"))
        return 0;
    if (cli_need_arg(argc, argv, *i))
        return 2;
    const char *v = argv[++*i];
    if (!strcmp(a, "--write"))
        t->write = v;
    else if (!strcmp(v, "pressure"))
        t->tension = false;
    else if (!strcmp(v, "both"))
        t->tension = true;
    else {
        fprintf(stderr, "accumctl: --loop %s: not one of pressure, both\n", v);
        return 2;
    }
    return 1;
}

static int cmd_tune(int argc, char **argv)
{
    struct tune_cli t = {NULL, true};
    struct cli c = {0};
    int rc = cli_parse(argc, argv, &c, tune_option, &t, tune_usage);
    if (rc)
        return rc;
    const char *write = t.write;
    bool tension = t.tension;
    /* --write writes the gains alone ([pid], [tension]): over the --config file it would
     * replace the configuration with them. Refused before the tuning; the user's file is not
     * rewritten behind their back (its comments, units and layout are theirs). */
    const struct named_path paths[] = {{"--write", write, true}, {"--config", c.config, false}};
    if (cli_refuse_same_files(paths, 2,
                              " (--write writes only the gains, [pid] and [tension]: write them to "
                              "another file and copy its lines into the configuration)"))
        return 2;
    static struct accum_config cfg;
    rc = cli_build_config(&c, &cfg);
    if (rc)
        return rc;
    struct tune_result r;
    char err[512];
    rc = 0;
    if (tune_sim(&cfg, tension, &r, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        rc = r.refused ? 2 : 1;
    }
    if (r.ku > 0.0)
        tune_print(&r, stdout);
    if (rc == 0 && write) {
        if (tune_write_config(&r, write, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            rc = 1;
        } else {
            printf("gains written to %s (use: --config %s)\n", write, write);
        }
    }
    return rc;
}

static int run_command(int argc, char **argv)
{
    const char *cmd = argv[1];
    if (!strcmp(cmd, "sim"))
        return cmd_sim(argc, argv);
    if (!strcmp(cmd, "paper"))
        return cmd_paper(argc, argv);
    if (!strcmp(cmd, "identify"))
        return cmd_identify(argc, argv);
    if (!strcmp(cmd, "tune"))
        return cmd_tune(argc, argv);
    if (!strcmp(cmd, "trend"))
        return trend_cmd(argc, argv);
    if (!strcmp(cmd, "--version") || !strcmp(cmd, "-V")) {
        printf("accumlab %s (git %s)\n", accum_version, accum_revision);
        return 0;
    }
    if (!strcmp(cmd, "help") || !strcmp(cmd, "--help") || !strcmp(cmd, "-h")) {
        lab_usage(stdout);
        return 0;
    }
    fprintf(stderr, "accumlab: unknown command '%s'\n\n", cmd);
    lab_usage(stderr);
    return 2;
}

int main(int argc, char **argv)
{
    return cli_main(argc, argv, run_command, lab_usage);
}
