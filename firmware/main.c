/* main.c - accumctl: one program, subcommands. Exit status: 0 ok, 1 runtime failure,
 * 2 bad usage or a bad parameter (the message names the parameter and its limit). */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "params.h"
#include "units.h"
#include "paramio.h"
#include "version.h"
#include "fsutil.h"
#include "identify.h"
#include "ctlsock.h"
#include "hmi.h"
#include "live.h"
#include "hal_modbus.h"
#include "hal_sim.h"
#include "paper.h"
#include "pid.h"
#include "tune.h"
#include "sim.h"
#include "busrig.h"
#include "watch.h"

#define MAX_SETS 256

static void usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl COMMAND [options]\n"
            "\n"
            "Tension and pressure controller for a hydraulic strip accumulator.\n"
            "\n"
            "commands:\n"
            "  sim      run a scenario closed loop against the simulated plant\n"
            "  params   print every parameter: value, range, live/restart, help;\n"
            "           --ini: as an INI file that --config reads back exactly;\n"
            "           --modbus-map [--format text|csv|json]: the HMI tags; --can-budget:\n"
            "           the CAN bus load\n"
            "  diff A.ini B.ini  the parameters two configurations set differently\n"
            "  paper    the papers' figures recomputed from the presets, beside the papers'\n"
            "           own; Table I by simulation; plots into --out DIR (default out/paper,\n"
            "           made with its parents if missing)\n"
            "  identify friction (Coulomb, viscous, breakaway, up and down) from logs of carriage\n"
            "           motion; --boost-sweep: the boost that zeroes the load-cell change\n"
            "  tune     relay auto-tune of the pressure loop, then the tension loop\n"
            "  modbus-read  read the configured Modbus signals for a while: values, status, age,\n"
            "           error counts (commissioning)\n"
            "  run      the controller on real devices: Modbus sensors, the valve on SocketCAN,\n"
            "           the wall clock (--can IFNAME; see accumctl run --help)\n"
            "  status | get NAME | set NAME VALUE | ack | mode run|standby | log [N]\n"
            "           [--socket PATH] [--timeout S]: operate a running accumctl run (or sim\n"
            "           --socket) over its command socket (default: sock.path, accumctl.sock);\n"
            "           no whole answer within S seconds (10) is an error, exit 1\n"
            "  record [--seconds S] FILE   the flight recorder's last S seconds (recorder.*)\n"
            "           to FILE, as sim --csv writes, every tick   [--socket PATH]\n"
            "  watch [--interval S]   the live values, refreshed in the terminal   [--socket]\n"
            "  trend [--seconds S] [--png FILE]   tension and pressure of the last S seconds\n"
            "           plotted by gnuplot, in the terminal or to FILE   [--socket PATH]\n"
            "  dump [--socket PATH]  the running controller's parameters, as params --ini\n"
            "  recipe list | load NAME [--socket PATH]\n"
            "           the named recipes (recipe.dir); load sets one's live parameters,\n"
            "           all or nothing, as SIGHUP's reload does\n"
            "  help [COMMAND]  this text, or COMMAND's own (as accumctl COMMAND --help)\n"
            "  --version, -V   the version and the git revision it was built from\n"
            "\n"
            "Parameters come from the preset, then --config FILE, then each --set name=value\n"
            "in order. Values take units: 780psi, 5.4MPa, 561ft/min, 16134lbf; a bare number\n"
            "is in the unit 'accumctl params' shows.\n");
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
                 "  --csv FILE         CSV log (every sim.csv_decimation-th tick)\n"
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

struct cli {
    const char *preset;
    const char *config;
    const char *sets[MAX_SETS];
    int n_sets;
    const char *scenario;
    struct sim_outputs out;
    int quiet;
};

/* The configuration is a regular file: a FIFO would block the start (or a SIGHUP's reload)
 * until something writes to it, a device such as /dev/zero would never end. Returns 0, or -1
 * with the message in err. */
static int config_is_file(const char *path, char *err, size_t errlen)
{
    struct stat st;
    if (stat(path, &st) != 0 || S_ISREG(st.st_mode) || S_ISDIR(st.st_mode))
        return 0; /* opening it says what is wrong, if anything */
    snprintf(err, errlen, "%s: cannot read config: not a regular file (%s)", path,
             S_ISFIFO(st.st_mode)   ? "a FIFO"
             : S_ISSOCK(st.st_mode) ? "a socket"
             : S_ISCHR(st.st_mode)  ? "a character device"
             : S_ISBLK(st.st_mode)  ? "a block device"
                                    : "not a file");
    return -1;
}

/* Returns 0, or 2 after printing the error. */
static int build_config(const struct cli *c, struct accum_config *cfg)
{
    char err[512];
    config_defaults(cfg);
    if (c->preset && config_apply_preset(cfg, c->preset, err, sizeof err) != 0)
        goto bad;
    if (c->config && (config_is_file(c->config, err, sizeof err) != 0 ||
                      config_load_ini(cfg, c->config, err, sizeof err) != 0))
        goto bad;
    if (c->scenario && param_set(cfg, "sim.scenario", c->scenario, err, sizeof err) != 0) {
        snprintf(err, sizeof err, "--scenario %s: not one of roll-change, hold, step", c->scenario);
        goto bad;
    }
    for (int i = 0; i < c->n_sets; i++)
        if (param_set_assignment(cfg, c->sets[i], err, sizeof err) != 0)
            goto bad;
    if (config_finalize(cfg, err, sizeof err) != 0)
        goto bad;
    return 0;
bad:
    fprintf(stderr, "accumctl: %s\n", err);
    return 2;
}

/* An output file's folder, made if it is missing (out/ in a fresh clone), so that a run is not
 * refused for a folder it could make. Returns 0, or 1 after printing the error. */
static int output_folder(const char *opt, const char *path)
{
    char err[4400];
    if (!path || mkdir_parent(path, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "accumctl: %s %s\n", opt, err);
    return 1;
}

/* An output written only at the end of the work (the run's CSV, the plot, the JSON summary):
 * a path that cannot be written is refused before the work, not after it. Its folder is made;
 * the file is opened as it will be (its temporary beside it), then dropped, PATH untouched.
 * Returns 0, or 1 after printing the error. */
static int check_output(const char *opt, const char *path)
{
    if (!path)
        return 0;
    if (output_folder(opt, path))
        return 1;
    struct outfile o;
    char err[4400];
    if (!outfile_open(&o, path, OUT_REPLACE, err, sizeof err)) {
        fprintf(stderr, "accumctl: %s %s\n", opt, err);
        return 1;
    }
    outfile_abort(&o);
    return 0;
}

/* The configuration file the common options name (the last --config, as parse_common takes
 * it), or NULL. */
static const char *config_arg(int argc, char **argv)
{
    const char *c = NULL;
    for (int i = 2; i + 1 < argc; i++)
        if (!strcmp(argv[i], "--config") || !strcmp(argv[i], "--preset") ||
            !strcmp(argv[i], "--set")) {
            if (!strcmp(argv[i], "--config"))
                c = argv[i + 1];
            i++;
        }
    return c;
}

/* Returns 1 after printing the error when two of the paths are one file (see paths_distinct),
 * with HINT after it if not NULL; else 0. */
static int refuse_same_files(const struct named_path *p, int n, const char *hint)
{
    char err[8400];
    if (paths_distinct(p, n, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "accumctl: %s%s\n", err, hint ? hint : "");
    return 1;
}

/* A number of seconds: plain decimal (strtod alone would take 0x10 for 16), finite, in
 * (0, max]. Returns 0 with *out, or -1. */
static int parse_seconds(const char *v, double max, double *out)
{
    char *end;
    double x = strtod(v, &end);
    if (end == v || *end || !(x > 0.0 && x <= max))
        return -1;
    for (const char *c = v; *c; c++)
        if (!strchr("0123456789.eE+-", *c))
            return -1;
    *out = x;
    return 0;
}

static int need_arg(int argc, char **argv, int i)
{
    if (i + 1 >= argc) {
        fprintf(stderr, "accumctl: %s needs a value\n", argv[i]);
        return 0;
    }
    return 1;
}

static int parse_common(int argc, char **argv, struct cli *c, int sim_opts)
{
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--preset") || !strcmp(a, "--config") || !strcmp(a, "--set") ||
            (sim_opts &&
             (!strcmp(a, "--scenario") || !strcmp(a, "--csv") || !strcmp(a, "--plot") ||
              !strcmp(a, "--summary-json") || !strcmp(a, "--events") || !strcmp(a, "--socket") ||
              !strcmp(a, "--bus") || !strcmp(a, "--replay")))) {
            if (!need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--preset"))
                c->preset = v;
            else if (!strcmp(a, "--config"))
                c->config = v;
            else if (!strcmp(a, "--set")) {
                if (c->n_sets >= MAX_SETS) {
                    fprintf(stderr, "accumctl: more than %d --set options\n", MAX_SETS);
                    return 2;
                }
                c->sets[c->n_sets++] = v;
            } else if (!strcmp(a, "--scenario"))
                c->scenario = v;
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
        } else if (sim_opts && !strcmp(a, "--hmi")) {
            c->out.hmi = true;
        } else if (sim_opts && !strcmp(a, "--realtime")) {
            c->out.realtime = true;
        } else if (sim_opts && !strcmp(a, "--rt")) {
            c->out.rt = true;
        } else if (sim_opts && !strcmp(a, "--quiet")) {
            c->quiet = 1;
        } else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            if (sim_opts)
                sim_usage(stdout);
            else
                usage(stdout);
            exit(0);
        } else {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl %s --help)\n", a, argv[1]);
            return 2;
        }
    }
    return 0;
}

/* The common options (preset, config, set) of a command that takes no sim options, and the
 * configuration built from them. Returns 0, or 2 after printing the error. */
static int config_from(int argc, char **argv, struct accum_config *cfg)
{
    struct cli c;
    memset(&c, 0, sizeof c);
    int rc = parse_common(argc, argv, &c, 0);
    if (rc)
        return rc;
    return build_config(&c, cfg);
}

/* SIGHUP's reload: the same sources again (preset, --config file, each --set). */
static struct cli reload_cli;
static int reload_config(struct accum_config *out)
{
    int rc = build_config(&reload_cli, out);
    if (rc == 0 && reload_cli.out.socket_path) /* sim --socket's path stands for sock.path */
        snprintf(out->sock_path, sizeof out->sock_path, "%s", reload_cli.out.socket_path);
    return rc;
}

static int cmd_sim(int argc, char **argv)
{
    /* First: a signal from here on ends (or reloads) the run at a tick boundary, not halfway
     * through setting it up. */
    sim_catch_signals();
    struct cli c;
    memset(&c, 0, sizeof c);
    int rc = parse_common(argc, argv, &c, 1);
    if (rc)
        return rc;
    if (c.out.rt && !c.out.realtime) {
        fprintf(stderr, "accumctl: --rt needs --realtime (a real-time loop on the synthetic "
                        "clock would hold a CPU for the whole run)\n");
        return 2;
    }
    static struct accum_config cfg;
    rc = build_config(&c, &cfg);
    if (rc)
        return rc;
    char err[512];
    rc = sim_check_outputs(&cfg, &c.out, err, sizeof err);
    if (rc) {
        fprintf(stderr, "accumctl: %s\n", err);
        return rc;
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
        {"--config", c.config, false},
        {"--replay", c.out.replay_path, false},
        {"--csv", c.out.csv_path, true},
        {"--summary-json", c.out.json_path, true},
        {"--events", c.out.events_path, true},
        {"--plot", c.out.plot_path, true},
        {"--plot's data", c.out.plot_path && !c.out.csv_path ? plot_csv : NULL, true},
        {"--plot's script", c.out.plot_path ? plot_gp : NULL, true},
        {"--socket", c.out.socket_path, true},
    };
    if (refuse_same_files(paths, (int)(sizeof paths / sizeof paths[0]), NULL))
        return 2;
    if (output_folder("--csv", c.out.csv_path) || output_folder("--events", c.out.events_path) ||
        check_output("--plot", c.out.plot_path) || check_output("--summary-json", c.out.json_path))
        return 1;
    /* A command-socket client that hangs up before its answer must not end the controller. */
    if (c.out.socket_path)
        signal(SIGPIPE, SIG_IGN);
    cfg.hal.realtime = c.out.realtime;
    reload_cli = c;
    c.out.reload = reload_config;
    struct sim_summary sum;
    rc = sim_run(&cfg, &c.out, &sum, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return rc;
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

static void params_usage(FILE *out)
{
    fprintf(
        out,
        "usage: accumctl params [--ini | --modbus-map [--format text|csv|json] | --can-budget]\n"
        "                       [--preset NAME] [--config FILE] [--set name=value]...\n"
        "\n"
        "Prints every parameter of the configuration (the defaults, then --preset, then\n"
        "--config, then each --set): name, value in its display unit, range, live or\n"
        "restart, what it sets (line, model, sim) and its help.\n"
        "\n"
        "  --ini           the configuration as an INI file instead: every parameter, each\n"
        "                  value with the digits it takes to read back exactly, so that\n"
        "                  --config of it gives the same configuration, bit for bit\n"
        "  --modbus-map    the HMI's Modbus TCP tags (hmi.*) instead; --format csv or json\n"
        "                  for a panel builder's tools (text, the default, to read)\n"
        "  --can-budget    the CAN bus's worst-case load, frame by frame, against\n"
        "                  can.max_load instead\n"
        "  --preset NAME   start from a preset (see accumctl sim --help)\n"
        "  --config FILE   INI file: 'name = value' lines, [section] for dotted names\n"
        "  --set name=value  override one parameter (repeatable)\n");
}

static int cmd_params(int argc, char **argv)
{
    char *rest[MAX_SETS * 2 + 4];
    int n = 0;
    bool map = false, budget = false, ini = false;
    const char *format = NULL;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        if (i >= 2 && !strcmp(argv[i], "--modbus-map")) {
            map = true;
            continue;
        }
        if (i >= 2 && !strcmp(argv[i], "--format")) {
            if (!need_arg(argc, argv, i))
                return 2;
            format = argv[++i];
            continue;
        }
        if (i >= 2 && !strcmp(argv[i], "--can-budget")) {
            budget = true;
            continue;
        }
        if (i >= 2 && !strcmp(argv[i], "--ini")) {
            ini = true;
            continue;
        }
        if (i >= 2 && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) {
            params_usage(stdout);
            return 0;
        }
        rest[n++] = argv[i];
    }
    static struct accum_config cfg;
    int rc = config_from(n, rest, &cfg);
    if (rc)
        return rc;
    if (map + budget + ini > 1) {
        fprintf(stderr, "accumctl: params takes one of --ini, --modbus-map and --can-budget\n");
        return 2;
    }
    int fmt = format ? hmi_map_format(format) : HMI_MAP_TEXT;
    if (format && (fmt < 0 || !map)) {
        if (fmt < 0)
            fprintf(stderr, "accumctl: params --format %s: not one of " HMI_MAP_FORMATS "\n",
                    format);
        else
            fprintf(stderr, "accumctl: params --format %s: only with --modbus-map\n", format);
        return 2;
    }
    if (ini) {
        char err[512];
        if (params_write_ini(&cfg, stdout, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: params --ini: %s\n", err);
            return 2;
        }
    } else if (budget) {
        char err[512];
        if (config_print_can_budget(&cfg, stdout, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            return 2;
        }
    } else if (map)
        hmi_print_map(&cfg, fmt, stdout);
    else
        params_print(&cfg, stdout);
    return 0;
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

static int cmd_paper(int argc, char **argv)
{
    const char *dir = "out/paper";
    /* --out DIR is this command's own; the rest are the common options. */
    char *rest[MAX_SETS * 2 + 4];
    int n = 0;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        if (i >= 2 && !strcmp(argv[i], "--out")) {
            if (!need_arg(argc, argv, i))
                return 2;
            dir = argv[++i];
            continue;
        }
        if (i >= 2 && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) {
            paper_usage(stdout);
            return 0;
        }
        rest[n++] = argv[i];
    }
    static struct accum_config cfg;
    int rc = config_from(n, rest, &cfg);
    if (rc)
        return rc;
    char err[512];
    rc = paper_run(&cfg, dir, stdout, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return rc;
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
            "sim.csv_decimation=1) or any CSV with a header; --col names its columns (keys:\n"
            "time, position, velocity, pressure, tension, p_ref), in s, in, in/s, psi, lbf, or\n"
            "in SI with --si. --write FILE writes the comp.* parameters for --config.\n"
            "--boost-sweep: logs of the paper's practice at several boosts; prints the boost\n"
            "that zeroes the load-cell change during the steady rise.\n");
}

static int cmd_identify(int argc, char **argv)
{
    struct id_columns cols;
    id_columns_default(&cols);
    const char *write = NULL;
    bool sweep = false;
    const char *files[64];
    int nf = 0;
    char *rest[MAX_SETS * 2 + 4];
    int n = 0;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        const char *a = argv[i];
        if (i < 2) {
            rest[n++] = argv[i];
        } else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            identify_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--si")) {
            cols.si = true;
        } else if (!strcmp(a, "--boost-sweep")) {
            sweep = true;
        } else if (!strcmp(a, "--write") || !strcmp(a, "--col")) {
            if (!need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--write")) {
                write = v;
                continue;
            }
            const char *eq = strchr(v, '=');
            if (!eq) {
                fprintf(stderr, "accumctl: --col %s: expected KEY=COLUMN\n", v);
                return 2;
            }
            size_t k = (size_t)(eq - v);
            const char **slot = NULL;
            if (k == 4 && !strncmp(v, "time", 4))
                slot = &cols.time;
            else if (k == 8 && !strncmp(v, "position", 8))
                slot = &cols.position;
            else if (k == 8 && !strncmp(v, "velocity", 8))
                slot = &cols.velocity;
            else if (k == 8 && !strncmp(v, "pressure", 8))
                slot = &cols.pressure;
            else if (k == 7 && !strncmp(v, "tension", 7))
                slot = &cols.tension;
            else if (k == 5 && !strncmp(v, "p_ref", 5))
                slot = &cols.p_ref;
            if (!slot) {
                fprintf(stderr,
                        "accumctl: --col %s: unknown key (time, position, velocity, pressure, "
                        "tension, p_ref)\n",
                        v);
                return 2;
            }
            *slot = eq + 1;
        } else if (!strcmp(a, "--preset") || !strcmp(a, "--config") || !strcmp(a, "--set")) {
            if (!need_arg(argc, argv, i))
                return 2;
            rest[n++] = argv[i];
            rest[n++] = argv[++i];
        } else if (a[0] == '-') {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl identify --help)\n", a);
            return 2;
        } else if (nf < 64) {
            files[nf++] = a;
        } else {
            fprintf(stderr, "accumctl: at most 64 logs\n");
            return 2;
        }
    }
    if (nf == 0) {
        fprintf(stderr,
                "accumctl: identify needs at least one log (see accumctl identify --help)\n");
        return 2;
    }
    /* --write over a log or the configuration would destroy what the fit is read from (the
     * file would hold the comp.* lines alone): refused, nothing read or written. */
    if (write) {
        struct named_path paths[66] = {{"--write", write, true},
                                       {"--config", config_arg(n, rest), false}};
        for (int i = 0; i < nf; i++)
            paths[2 + i] = (struct named_path){"the log", files[i], false};
        if (refuse_same_files(paths, 2 + nf, NULL))
            return 2;
    }
    static struct accum_config cfg;
    int rc = config_from(n, rest, &cfg);
    if (rc)
        return rc;
    static struct id_log logs[64];
    char err[512];
    for (int i = 0; i < nf; i++) {
        if (id_load_csv(files[i], &cols, &logs[i], err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            for (int j = 0; j < i; j++)
                id_free(&logs[j]);
            return 2;
        }
    }
    rc = 0;
    if (sweep) {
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
        if (id_friction(logs, nf, &cfg, &r, err, sizeof err) != 0) {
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
    for (int i = 0; i < nf; i++)
        id_free(&logs[i]);
    return rc;
}

static int cmd_tune(int argc, char **argv)
{
    const char *write = NULL;
    bool tension = true;
    char *rest[MAX_SETS * 2 + 4];
    int n = 0;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        const char *a = argv[i];
        if (i >= 2 && (!strcmp(a, "--help") || !strcmp(a, "-h"))) {
            printf(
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
            return 0;
        }
        if (i >= 2 && (!strcmp(a, "--write") || !strcmp(a, "--loop"))) {
            if (!need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--write"))
                write = v;
            else if (!strcmp(v, "pressure"))
                tension = false;
            else if (!strcmp(v, "both"))
                tension = true;
            else {
                fprintf(stderr, "accumctl: --loop %s: not one of pressure, both\n", v);
                return 2;
            }
            continue;
        }
        rest[n++] = argv[i];
    }
    /* --write writes the gains alone ([pid], [tension]): over the --config file it would
     * replace the configuration with them. Refused before the tuning; the user's file is not
     * rewritten behind their back (its comments, units and layout are theirs). */
    const struct named_path paths[] = {{"--write", write, true},
                                       {"--config", config_arg(n, rest), false}};
    if (refuse_same_files(paths, 2,
                          " (--write writes only the gains, [pid] and [tension]: write them to "
                          "another file and copy its lines into the configuration)"))
        return 2;
    static struct accum_config cfg;
    int rc = config_from(n, rest, &cfg);
    if (rc)
        return rc;
    struct tune_result r;
    char err[512];
    rc = tune_sim(&cfg, tension, &r, err, sizeof err);
    if (rc != 0)
        fprintf(stderr, "accumctl: %s\n", err);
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

/* The usage of an operator's command (status, get, set, ack, mode, log, dump). */
static void socket_usage(const char *cmd, FILE *out)
{
    static const struct {
        const char *cmd, *args, *text;
    } u[] = {
        {"status", "",
         "Prints the running controller's state, mode, latched faults, tension, pressure and\n"
         "its reference, spool, ticks, overruns and the loop's timing.\n"},
        {"get", " NAME", "Prints parameter NAME's running value in its display unit.\n"},
        {"set", " NAME VALUE",
         "Sets live parameter NAME to VALUE (a unit may follow: set p_ref 5.4 MPa), checked\n"
         "against its range and the cross-parameter limits and applied at a tick boundary,\n"
         "bumplessly; a restart-only parameter is refused ('accumctl params' says which).\n"},
        {"ack", "", "Acknowledges the latched faults; those whose cause is gone clear.\n"},
        {"mode", " run|standby", "Asks the supervisor for mode run or standby.\n"},
        {"log", " [N]", "Prints the event log's last N lines (20; 1 .. 64).\n"},
        {"recipe", " list | load NAME",
         "list: the recipes, the NAME.ini files in the controller's recipe.dir.\n"
         "load NAME: reads recipe.dir/NAME.ini over the running configuration and sets every\n"
         "live parameter it changes, as a SIGHUP reload does: checked together against the\n"
         "cross-parameter limits and applied at one tick boundary, or refused whole with\n"
         "nothing changed. A restart-only parameter the recipe changes is reported, not\n"
         "set. A later reload (SIGHUP) reads the configuration's own sources again.\n"},
        {"dump", "",
         "Prints the running controller's parameters as an INI file, as accumctl params --ini\n"
         "prints a configuration: every value read back exactly by --config. The values are\n"
         "the configuration the controller runs, with each set and reload since its start.\n"},
    };
    for (size_t i = 0; i < sizeof u / sizeof u[0]; i++) {
        if (strcmp(u[i].cmd, cmd) != 0)
            continue;
        fprintf(out,
                "usage: accumctl %s%s [--socket PATH]\n\n%s\n"
                "  --socket PATH   the running controller's command socket (accumctl run's\n"
                "                  sock.path, sim --socket's PATH; default accumctl.sock)\n\n"
                "Exit status: 0 ok, 1 the controller refused (its error printed), 2 bad usage or\n"
                "no controller at PATH.\n",
                u[i].cmd, u[i].args, u[i].text);
        return;
    }
    usage(out);
}

/* The operator's commands, over the command socket of a running controller. */
static int cmd_socket(int argc, char **argv)
{
    static struct accum_config d;
    config_defaults(&d);
    const char *path = d.sock_path;
    double timeout_s = CTLSOCK_CLIENT_TIMEOUT_S;
    char line[512];
    snprintf(line, sizeof line, "%s", argv[1]);
    int words = 0;
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--socket")) {
            if (!need_arg(argc, argv, i))
                return 2;
            path = argv[++i];
            continue;
        }
        if (!strcmp(argv[i], "--timeout")) {
            if (!need_arg(argc, argv, i))
                return 2;
            if (parse_seconds(argv[++i], 3600.0, &timeout_s) != 0) {
                fprintf(stderr,
                        "accumctl: --timeout %s: must be a number of seconds in 0 .. 3600\n",
                        argv[i]);
                return 2;
            }
            continue;
        }
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            socket_usage(argv[1], stdout);
            return 0;
        }
        size_t n = strlen(line);
        /* the server takes a line of at most 510 characters and its newline */
        if (n + 1 + strlen(argv[i]) > sizeof line - 2) {
            fprintf(stderr, "accumctl: %s: the command is longer than %zu characters\n", argv[1],
                    sizeof line - 2);
            return 2;
        }
        if (strpbrk(argv[i], "\r\n")) {
            fprintf(stderr, "accumctl: %s: a line break in '%s' (one command is one line)\n",
                    argv[1], argv[i]);
            return 2;
        }
        snprintf(line + n, sizeof line - n, " %s", argv[i]);
        words++;
    }
    const char *cmd = argv[1];
    int need = !strcmp(cmd, "get") || !strcmp(cmd, "mode") ? 1 : !strcmp(cmd, "set") ? 2 : 0;
    /* set's value may be written with a space before its unit: set p_ref 5.4 MPa */
    int most = !strcmp(cmd, "log") ? 1 : !strcmp(cmd, "set") ? 3 : need;
    if (words < need || words > most) {
        if (!strcmp(cmd, "set"))
            fprintf(stderr,
                    "accumctl: set takes 2 arguments, NAME VALUE (the value may be followed by "
                    "its unit: set p_ref 5.4 MPa), got %d\n",
                    words);
        else
            fprintf(stderr, "accumctl: %s takes %d argument%s, got %d (see accumctl --help)\n", cmd,
                    most, most == 1 ? "" : "s", words);
        return 2;
    }
    return ctlsock_client(path, line, timeout_s);
}

static int cmd_run(int argc, char **argv)
{
    live_catch_signals(); /* before anything a signal could cut short */
    char *rest[2 + 2 * MAX_SETS + 8];
    int n = 0;
    struct live_opts o = {.seconds = 60.0};
    const char *can_if = NULL, *node = NULL;
    bool check_rt = false, seconds_given = false;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        if (i >= 2 && !strcmp(argv[i], "--check-rt")) {
            check_rt = true;
            continue;
        }
        if (i >= 2 && !strcmp(argv[i], "--forever")) {
            o.forever = true;
            continue;
        }
        if (i >= 2 && (!strcmp(argv[i], "--seconds") || !strcmp(argv[i], "--can") ||
                       !strcmp(argv[i], "--node") || !strcmp(argv[i], "--csv"))) {
            if (!need_arg(argc, argv, i))
                return 2;
            const char *a = argv[i], *v = argv[++i];
            char *end;
            if (!strcmp(a, "--can")) {
                can_if = v;
            } else if (!strcmp(a, "--csv")) {
                o.csv = v;
            } else if (!strcmp(a, "--node")) {
                long id = strtol(v, &end, 10);
                if (*end || end == v || id < 1 || id > 127) {
                    fprintf(stderr, "accumctl: --node %s: a CANopen node id is 1 .. 127\n", v);
                    return 2;
                }
                node = v;
            } else {
                seconds_given = true;
                if (parse_seconds(v, 86400.0, &o.seconds) != 0) {
                    fprintf(stderr, "accumctl: --seconds %s: must be a number in 0 .. 86400\n", v);
                    return 2;
                }
            }
            continue;
        }
        if (i >= 2 && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) {
            printf("usage: accumctl run [--can IFNAME] [--node N] [--seconds S] [--config FILE]\n"
                   "                    [--set name=value]... [--csv FILE] [--forever]\n"
                   "       accumctl run --check-rt [--seconds S] [--config FILE] [--set ...]\n\n"
                   "Runs the controller on real devices for S seconds (60 by default): the\n"
                   "sensors from the Modbus backend (modbus.<signal>.*) or, for the load cell\n"
                   "and the pressure, CiA 404 sensors on the valve's bus (can.<signal>.node),\n"
                   "the valve a CiA 408\n"
                   "amplifier on SocketCAN interface IFNAME at node N (can.interface and\n"
                   "can.valve.node, 5 by default; --can and --node override them, after every\n"
                   "--config and --set), the loop on the wall clock at sim.tick, under the\n"
                   "supervisor (its events appended to log.events), operated through the\n"
                   "command socket sock.path (accumctl status, get, set, ack, mode, log).\n"
                   "SIGTERM or SIGINT ramps to the safe pressure, then it stops; SIGHUP reloads\n"
                   "the configuration (the live parameters that changed are set, the\n"
                   "restart-only ones reported). The loop runs SCHED_FIFO with its memory locked\n"
                   "(rt.*). Prints a summary at the end. A configuration whose worst-case CAN\n"
                   "bus load is above can.max_load is refused (accumctl params --can-budget\n"
                   "prints the budget).\n"
                   "  --forever    run until SIGTERM (the daemon; under systemd it sends READY,\n"
                   "               WATCHDOG while the loop cycles, STATUS)\n"
                   "  --check-rt   the real-time set-up (rt.*), then the bare loop, no devices,\n"
                   "               for S seconds (10) after 1 s of warm-up: wake-up latency,\n"
                   "               period and execution time (min, mean, p99, max), the\n"
                   "               latency histogram, page faults\n"
                   "  --csv FILE   the run's log, every sim.csv_decimation-th tick: what the\n"
                   "               loop measured and commanded (kept in memory, written at\n"
                   "               the end)\n");
            return 0;
        }
        rest[n++] = argv[i];
    }
    if (check_rt) {
        static struct accum_config rcfg;
        int rc = config_from(n, rest, &rcfg);
        if (rc)
            return rc;
        char err[512];
        if (live_check_rt(&rcfg, seconds_given ? o.seconds : 10.0, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            return 1;
        }
        return 0;
    }
    /* --can and --node are the last settings, so they override the configuration, are checked
     * with it (the node ids, the bus load) and stay over a SIGHUP's reload. */
    static char set_if[64], set_node[32];
    if (can_if) {
        static struct accum_config scratch;
        char err[512];
        config_defaults(&scratch);
        if (param_set(&scratch, "can.interface", can_if, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: --can %s: %s\n", can_if, err);
            return 2;
        }
        snprintf(set_if, sizeof set_if, "can.interface=%s", can_if);
    }
    if (node)
        snprintf(set_node, sizeof set_node, "can.valve.node=%s", node);
    char *extra[2] = {can_if ? set_if : NULL, node ? set_node : NULL};
    for (int k = 0; k < 2; k++) {
        if (!extra[k])
            continue;
        if (n + 2 > (int)(sizeof rest / sizeof rest[0])) {
            fprintf(stderr, "accumctl: too many options\n");
            return 2;
        }
        static char set_opt[] = "--set";
        rest[n++] = set_opt;
        rest[n++] = extra[k];
    }
    static struct accum_config cfg;
    memset(&reload_cli, 0, sizeof reload_cli);
    int rc = parse_common(n, rest, &reload_cli, 0);
    if (rc)
        return rc;
    rc = build_config(&reload_cli, &cfg);
    if (rc)
        return rc;
    if (!config_can_in_use(&cfg)) {
        fprintf(stderr, "accumctl: run needs --can IFNAME or can.interface (the valve's CAN "
                        "interface)\n");
        return 2;
    }
    o.reload = reload_config;
    if ((!cfg.mb.sig[MBS_PRESSURE].enabled && cfg.can.pressure_node == 0) ||
        (!cfg.mb.sig[MBS_LOAD_CELL].enabled && cfg.can.load_cell_node == 0)) {
        fprintf(stderr, "accumctl: the pressure (modbus.pressure.enabled or can.pressure.node) "
                        "and the load cell (modbus.load_cell.enabled or can.load_cell.node) "
                        "must each have a device: the loops need both\n");
        return 2;
    }
    const struct named_path paths[] = {{"--config", reload_cli.config, false},
                                       {"--csv", o.csv, true},
                                       {"log.events", cfg.events_path, true},
                                       {"sock.path", cfg.sock_path, true}};
    if (refuse_same_files(paths, 4, NULL))
        return 2;
    /* The CSV is written at the end: a run of hours must not find out then. */
    if (check_output("--csv", o.csv) || output_folder("log.events", cfg.events_path))
        return 1;
    /* A command-socket client that hangs up before its answer must not end the controller. */
    signal(SIGPIPE, SIG_IGN);
    char err[512];
    if (live_run(&cfg, &o, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 1;
    }
    return 0;
}

static int cmd_modbus_read(int argc, char **argv)
{
    double seconds = 2.0;
    char *rest[MAX_SETS * 2 + 4];
    int n = 0;
    for (int i = 0; i < argc && n < (int)(sizeof rest / sizeof rest[0]); i++) {
        if (i >= 2 && !strcmp(argv[i], "--seconds")) {
            if (!need_arg(argc, argv, i))
                return 2;
            if (parse_seconds(argv[++i], 3600.0, &seconds) != 0) {
                fprintf(stderr, "accumctl: --seconds %s: must be a number in 0 .. 3600\n", argv[i]);
                return 2;
            }
            continue;
        }
        if (i >= 2 && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) {
            printf("usage: accumctl modbus-read [--config FILE] [--set name=value]... "
                   "[--seconds S]\n\nStarts the Modbus backend on the configured signals "
                   "(modbus.<signal>.*) and prints\neach one's value, status and age twice a "
                   "second, then each bus's counts.\nExit 0 when every enabled signal is "
                   "delivering fresh values, else 1.\n");
            return 0;
        }
        rest[n++] = argv[i];
    }
    static struct accum_config cfg;
    int rc = config_from(n, rest, &cfg);
    if (rc)
        return rc;
    int n_on = 0;
    for (int i = 0; i < MBS_COUNT; i++)
        n_on += cfg.mb.sig[i].enabled;
    if (n_on == 0) {
        fprintf(stderr, "accumctl: no Modbus signal enabled (set modbus.<signal>.enabled)\n");
        return 2;
    }
    static struct hal_modbus m;
    char err[512];
    if (hal_modbus_start(&m, &cfg.mb, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 1;
    }
    static const double disp[MBS_COUNT] = {LBF, PSI, INCH, FTMIN, FTMIN, FTMIN, FTMIN};
    static const char *const unit[MBS_COUNT] = {"lbf",    "psi",    "in",    "ft/min",
                                                "ft/min", "ft/min", "ft/min"};
    int fresh_all = 0;
    for (int round = 0; round < (int)(seconds * 2.0 + 0.5); round++) {
        struct timespec ts = {0, 500000000L};
        nanosleep(&ts, NULL);
        fresh_all = 1;
        for (int i = 0; i < MBS_COUNT; i++) {
            if (!m.enabled[i])
                continue;
            struct hal_sample x;
            int e, code;
            mb_signal_read_err(&m.sig[i], &x, &e, &code);
            /* The clock is read after the sample: the I/O thread may publish in between. */
            uint64_t now = mb_now_ns();
            double age = x.t_ns ? (double)(now - x.t_ns) * 1e-6 : -1.0;
            bool fresh = x.status == HAL_OK && age >= 0.0 && age < 500.0;
            fresh_all &= fresh;
            /* Why it is not ok: the fault published with it, or for a value that is only old
             * (nothing published since), the last fault of its requests. */
            if (!fresh && (x.status == HAL_OK || e == MBE_NONE)) {
                e = atomic_load(&m.sig[i].st.last_err);
                code = 0;
            }
            char why[64] = "";
            if (e == MBE_EXCEPTION && code)
                snprintf(why, sizeof why, " (exception %d %s)", code, mb_exception_name(code));
            else if (e != MBE_NONE && !fresh)
                snprintf(why, sizeof why, " (%s)", mb_err_name(e));
            printf("  %-10s %12.3f %-6s %-8s%s age %7.1f ms\n", hal_modbus_signal_name(i),
                   x.value / disp[i], unit[i], hal_status_name(x.status), why, age);
        }
        printf("\n");
        fflush(stdout); /* each round as it comes, into a pipe or a file too */
    }
    for (int k = 0; k < m.n_bus; k++) {
        struct mb_bus *b = &m.bus[k];
        char counts[1024];
        mb_stats_format(&b->st, counts, sizeof counts);
        printf("bus %d (%s %s): %s\n", k + 1, b->cfg.type == MB_TCP ? "tcp" : "rtu",
               b->cfg.type == MB_TCP ? b->cfg.host : b->cfg.device, counts);
    }
    hal_modbus_stop(&m);
    return fresh_all ? 0 : 1;
}

static void diff_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl diff [--preset NAME] A.ini B.ini\n"
            "\n"
            "Reads each file as --config reads it, over the defaults (or --preset NAME), and\n"
            "prints each parameter the two set differently, in the table's order:\n"
            "  name: A's value -> B's value\n"
            "with the values in their display units, exactly (a difference in the last digit\n"
            "shows). '-' for one of them reads standard input (accumctl dump | accumctl diff -\n"
            "line.ini). Exit status: 0 the same, 1 different, 2 a file that does not load or\n"
            "whose configuration is refused (the message names the file, line and limit).\n"
            "\n"
            "  --preset NAME   the base both files are read over\n");
}

/* A FIFO is read to its end by diff, which waits for nothing else (diff <(...) <(...)); a
 * daemon's configuration is refused as one (config_is_file). */
static bool is_fifo(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISFIFO(st.st_mode);
}

/* One side of a diff: the defaults or the preset, the file over them, finalized. Returns 0, or
 * 2 after printing the error. */
static int diff_load(const char *preset, const char *path, struct accum_config *cfg)
{
    char err[512];
    config_defaults(cfg);
    if (preset && config_apply_preset(cfg, preset, err, sizeof err) != 0)
        goto bad;
    if (!strcmp(path, "-")) {
        if (config_load_ini_stream(cfg, stdin, "(standard input)", err, sizeof err) != 0)
            goto bad;
    } else if ((!is_fifo(path) && config_is_file(path, err, sizeof err) != 0) ||
               config_load_ini(cfg, path, err, sizeof err) != 0) {
        goto bad;
    }
    if (config_finalize(cfg, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: diff: %s: %s\n", path, err);
        return 2;
    }
    return 0;
bad:
    fprintf(stderr, "accumctl: diff: %s\n", err);
    return 2;
}

static int cmd_diff(int argc, char **argv)
{
    const char *preset = NULL, *files[2];
    int nf = 0;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            diff_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--preset")) {
            if (!need_arg(argc, argv, i))
                return 2;
            preset = argv[++i];
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl diff --help)\n", a);
            return 2;
        } else if (nf < 2) {
            files[nf++] = a;
        } else {
            fprintf(stderr, "accumctl: diff takes two files, got a third: '%s'\n", a);
            return 2;
        }
    }
    if (nf < 2) {
        fprintf(stderr, "accumctl: diff takes two files, A.ini B.ini (see accumctl diff --help)\n");
        return 2;
    }
    if (!strcmp(files[0], "-") && !strcmp(files[1], "-")) {
        fprintf(stderr, "accumctl: diff: '-' (standard input) for one file only\n");
        return 2;
    }
    static struct accum_config a, b;
    int rc = diff_load(preset, files[0], &a);
    if (rc == 0)
        rc = diff_load(preset, files[1], &b);
    if (rc)
        return rc;
    char err[512];
    int n = params_print_diff(&a, &b, stdout, err, sizeof err);
    if (n < 0) {
        fprintf(stderr, "accumctl: diff: %s\n", err);
        return 2;
    }
    return n > 0;
}

/* recipe list | recipe load NAME, over the command socket. */
static int cmd_recipe(int argc, char **argv)
{
    static struct accum_config d;
    config_defaults(&d);
    const char *path = d.sock_path, *words[3];
    int nw = 0;
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--socket")) {
            if (!need_arg(argc, argv, i))
                return 2;
            path = argv[++i];
        } else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            socket_usage("recipe", stdout);
            return 0;
        } else if (nw < 3) {
            words[nw++] = argv[i];
        } else {
            nw++;
        }
    }
    bool list = nw == 1 && !strcmp(words[0], "list");
    bool load = nw == 2 && !strcmp(words[0], "load");
    if (!list && !load) {
        fprintf(stderr, "accumctl: recipe takes 'list' or 'load NAME' (see accumctl recipe "
                        "--help)\n");
        return 2;
    }
    char line[160];
    if (load && (strlen(words[1]) > 64 || strpbrk(words[1], " \t\r\n"))) {
        fprintf(stderr,
                "accumctl: recipe load '%.64s': a name is one word of at most 64 "
                "characters\n",
                words[1]);
        return 2;
    }
    snprintf(line, sizeof line, "recipe %s%s%s", words[0], load ? " " : "", load ? words[1] : "");
    return ctlsock_client(path, line, CTLSOCK_CLIENT_TIMEOUT_S);
}

static int cmd_dump(int argc, char **argv)
{
    static struct accum_config d;
    config_defaults(&d);
    const char *path = d.sock_path;
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--socket")) {
            if (!need_arg(argc, argv, i))
                return 2;
            path = argv[++i];
        } else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            socket_usage("dump", stdout);
            return 0;
        } else {
            fprintf(stderr, "accumctl: dump: unexpected '%s' (see accumctl dump --help)\n",
                    argv[i]);
            return 2;
        }
    }
    char err[512];
    int rc = params_dump_client(path, stdout, err, sizeof err);
    if (rc)
        fprintf(stderr, "accumctl: %s\n", err);
    return rc;
}

/* The status main returns, for check_stdout. */
static int exit_status;

/* At exit, whichever way the command ended: what was printed must have reached stdout (a full
 * disk, a file-size limit, a closed pipe with SIGPIPE ignored). A failure exits 1 (or the
 * command's own failure status) with "stdout: <reason>". */
static void check_stdout(void)
{
    errno = 0;
    bool bad = fflush(stdout) != 0 || ferror(stdout);
    int e = errno;
    if (fclose(stdout) != 0 && !bad) {
        bad = true;
        e = errno;
    }
    if (!bad)
        return;
    fprintf(stderr, "accumctl: stdout: %s\n", strerror(e ? e : EIO));
    _exit(exit_status ? exit_status : 1);
}

static int run_command(int argc, char **argv)
{
    const char *cmd = argv[1];
    if (!strcmp(cmd, "sim"))
        return cmd_sim(argc, argv);
    if (!strcmp(cmd, "params"))
        return cmd_params(argc, argv);
    if (!strcmp(cmd, "paper"))
        return cmd_paper(argc, argv);
    if (!strcmp(cmd, "identify"))
        return cmd_identify(argc, argv);
    if (!strcmp(cmd, "tune"))
        return cmd_tune(argc, argv);
    if (!strcmp(cmd, "modbus-read"))
        return cmd_modbus_read(argc, argv);
    if (!strcmp(cmd, "status") || !strcmp(cmd, "get") || !strcmp(cmd, "set") ||
        !strcmp(cmd, "ack") || !strcmp(cmd, "mode") || !strcmp(cmd, "log"))
        return cmd_socket(argc, argv);
    if (!strcmp(cmd, "run"))
        return cmd_run(argc, argv);
    if (!strcmp(cmd, "record"))
        return watch_cmd_record(argc, argv);
    if (!strcmp(cmd, "watch"))
        return watch_cmd_watch(argc, argv);
    if (!strcmp(cmd, "trend"))
        return watch_cmd_trend(argc, argv);
    if (!strcmp(cmd, "diff"))
        return cmd_diff(argc, argv);
    if (!strcmp(cmd, "dump"))
        return cmd_dump(argc, argv);
    if (!strcmp(cmd, "recipe"))
        return cmd_recipe(argc, argv);
    if (!strcmp(cmd, "--version") || !strcmp(cmd, "-V")) {
        printf("accumctl %s (git %s)\n", accum_version, accum_revision);
        return 0;
    }
    if (!strcmp(cmd, "help") && argc >= 3 && strcmp(argv[2], "help") != 0) {
        /* help COMMAND is COMMAND --help */
        static char help_opt[] = "--help";
        char *av[] = {argv[0], argv[2], help_opt, NULL};
        return run_command(3, av);
    }
    if (!strcmp(cmd, "help") || !strcmp(cmd, "--help") || !strcmp(cmd, "-h")) {
        usage(stdout);
        return 0;
    }
    fprintf(stderr, "accumctl: unknown command '%s'\n\n", cmd);
    usage(stderr);
    return 2;
}

int main(int argc, char **argv)
{
    atexit(check_stdout);
    /* Past a file-size limit a write fails with EFBIG, which names the file, rather than the
     * signal ending the program with nothing said (gnuplot inherits this too). */
    signal(SIGXFSZ, SIG_IGN);
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    exit_status = run_command(argc, argv);
    return exit_status;
}
