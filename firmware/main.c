/* main.c - accumctl: the controller (run) and the operator's commands on it and its
 * configuration. The lab's commands (sim, paper, identify, tune, trend) are accumlab's, run from
 * here by exec, so that the program that runs the line links no simulator, no paper and no
 * plotting. Exit status: 0 ok, 1 runtime failure, 2 bad usage or a bad parameter (the message
 * names the parameter and its limit). */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "ctlsock.h"
#include "fsutil.h"
#include "hal_modbus.h"
#include "hmi.h"
#include "live.h"
#include "paramio.h"
#include "params.h"
#include "units.h"
#include "version.h"
#include "watch.h"

/* The lab's program beside this one (the build tree and an installation put both in one
 * folder), run in this process's place with the same arguments. Returns only on failure: 1
 * after saying why. */
static int run_lab(char **argv)
{
    char self[4096], lab[4200];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0) {
        fprintf(stderr, "accumctl: %s: cannot find accumlab: /proc/self/exe: %s\n", argv[1],
                strerror(errno));
        return 1;
    }
    self[n] = '\0';
    char *slash = strrchr(self, '/');
    *slash = '\0';
    snprintf(lab, sizeof lab, "%s/accumlab", self);
    fflush(stdout);
    execv(lab, argv);
    fprintf(stderr, "accumctl: %s is the lab's command, run by %s: %s\n", argv[1], lab,
            strerror(errno));
    return 1;
}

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

static void params_usage(FILE *out)
{
    fprintf(out,
            "usage: accumctl params [--ini | --markdown | --modbus-map [--format text|csv|json] |\n"
            "                       --can-budget]\n"
            "                       [--preset NAME] [--config FILE] [--set name=value]...\n"
            "\n"
            "Prints every parameter of the configuration (the defaults, then --preset, then\n"
            "--config, then each --set): name, value in its display unit, range, live or\n"
            "restart, what it sets (line, model, sim) and its help.\n"
            "\n"
            "  --ini           the configuration as an INI file instead: every parameter, each\n"
            "                  value with the digits it takes to read back exactly, so that\n"
            "                  --config of it gives the same configuration, bit for bit\n"
            "  --markdown      the parameter table as Markdown instead (docs/parameters.md is\n"
            "                  this, with no other option)\n"
            "  --modbus-map    the HMI's Modbus TCP tags (hmi.*) instead; --format csv or json\n"
            "                  for a panel builder's tools (text, the default, to read)\n"
            "  --can-budget    the CAN bus's worst-case load, frame by frame, against\n"
            "                  can.max_load instead\n"
            "  --preset NAME   start from a preset (see accumctl sim --help)\n"
            "  --config FILE   INI file: 'name = value' lines, [section] for dotted names\n"
            "  --set name=value  override one parameter (repeatable)\n");
}

struct params_cli {
    bool map, budget, ini, markdown;
    const char *format;
};

static int params_option(void *ctx, int argc, char **argv, int *i)
{
    struct params_cli *p = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--format")) {
        if (cli_need_arg(argc, argv, *i))
            return 2;
        p->format = argv[++*i];
    } else if (!strcmp(a, "--modbus-map"))
        p->map = true;
    else if (!strcmp(a, "--can-budget"))
        p->budget = true;
    else if (!strcmp(a, "--ini"))
        p->ini = true;
    else if (!strcmp(a, "--markdown"))
        p->markdown = true;
    else
        return 0;
    return 1;
}

static int cmd_params(int argc, char **argv)
{
    struct params_cli p = {0};
    struct cli c;
    static struct accum_config cfg;
    int rc = cli_parse_config(argc, argv, params_option, &p, params_usage, &c, &cfg);
    if (rc)
        return rc;
    if (p.map + p.budget + p.ini + p.markdown > 1) {
        fprintf(stderr, "accumctl: params takes one of --ini, --markdown, --modbus-map and "
                        "--can-budget\n");
        return 2;
    }
    int fmt = p.format ? hmi_map_format(p.format) : HMI_MAP_TEXT;
    if (p.format && (fmt < 0 || !p.map)) {
        if (fmt < 0)
            fprintf(stderr, "accumctl: params --format %s: not one of " HMI_MAP_FORMATS "\n",
                    p.format);
        else
            fprintf(stderr, "accumctl: params --format %s: only with --modbus-map\n", p.format);
        return 2;
    }
    char err[512];
    if (p.ini && params_write_ini(&cfg, stdout, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: params --ini: %s\n", err);
        return 2;
    }
    if (p.budget && config_print_can_budget(&cfg, stdout, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 2;
    }
    if (p.markdown)
        params_write_markdown(&cfg, stdout);
    else if (p.map)
        hmi_print_map(&cfg, fmt, stdout);
    else if (!p.ini && !p.budget)
        params_print(&cfg, stdout);
    return 0;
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
/* A socket command's arguments: --socket PATH and --help for every one, the rest to WORD
 * (argv[*i]: 1 taken, *i moved past any value; 2 after printing what is wrong). Returns -1 to
 * go on, or the exit status (0 after the help). */
static int socket_args(int argc, char **argv, const char **path,
                       int (*word)(void *ctx, int argc, char **argv, int *i), void *ctx)
{
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            socket_usage(argv[1], stdout);
            return 0;
        }
        if (!strcmp(argv[i], "--socket")) {
            if (cli_need_arg(argc, argv, i))
                return 2;
            *path = argv[++i];
            continue;
        }
        int took = word(ctx, argc, argv, &i);
        if (took != 1)
            return took;
    }
    return -1;
}

/* status, get, set, ack, mode, log: the command line the server takes, and --timeout. */
struct socket_cmd {
    double timeout_s;
    char line[512];
    int words;
};

static int socket_word(void *ctx, int argc, char **argv, int *i)
{
    struct socket_cmd *c = ctx;
    if (!strcmp(argv[*i], "--timeout")) {
        if (cli_need_arg(argc, argv, *i))
            return 2;
        if (cli_parse_secs(argv[++*i], 0.0, false, 3600.0, &c->timeout_s) != 0) {
            fprintf(stderr, "accumctl: --timeout %s: must be a number of seconds in 0 .. 3600\n",
                    argv[*i]);
            return 2;
        }
        return 1;
    }
    size_t n = strlen(c->line);
    /* the server takes a line of at most 510 characters and its newline */
    if (n + 1 + strlen(argv[*i]) > sizeof c->line - 2) {
        fprintf(stderr, "accumctl: %s: the command is longer than %zu characters\n", argv[1],
                sizeof c->line - 2);
        return 2;
    }
    if (strpbrk(argv[*i], "\r\n")) {
        fprintf(stderr, "accumctl: %s: a line break in '%s' (one command is one line)\n", argv[1],
                argv[*i]);
        return 2;
    }
    snprintf(c->line + n, sizeof c->line - n, " %s", argv[*i]);
    c->words++;
    return 1;
}

static int cmd_socket(int argc, char **argv)
{
    const char *path = watch_default_socket();
    struct socket_cmd c = {.timeout_s = CTLSOCK_CLIENT_TIMEOUT_S};
    snprintf(c.line, sizeof c.line, "%s", argv[1]);
    int rc = socket_args(argc, argv, &path, socket_word, &c);
    if (rc >= 0)
        return rc;
    int words = c.words;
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
    return ctlsock_client(path, c.line, c.timeout_s);
}

static void run_usage(FILE *out)
{
    fprintf(out, "usage: accumctl run [--can IFNAME] [--node N] [--seconds S] [--config FILE]\n"
                 "                    [--set name=value]... [--csv FILE] [--forever]\n"
                 "       accumctl run --check-rt [--seconds S] [--config FILE] [--set ...]\n\n"
                 "Runs the controller on real devices for S seconds (60 by default): the\n"
                 "sensors from the Modbus backend (modbus.<signal>.*) or, for the load cell\n"
                 "and the pressure, CiA 404 sensors on the valve's bus (can.<signal>.node),\n"
                 "the valve a CiA 408\n"
                 "amplifier on SocketCAN interface IFNAME at node N (can.interface and\n"
                 "can.valve.node, 5 by default; --can and --node override them, after every\n"
                 "--config and --set), the loop on the wall clock at loop.period, under the\n"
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
                 "  --csv FILE   the run's log, every log.decimation-th tick: what the\n"
                 "               loop measured and commanded (kept in memory, written at\n"
                 "               the end)\n");
}

struct run_cli {
    struct live_opts o;
    const char *can_if, *node;
    bool check_rt, seconds_given;
};

static int run_option(void *ctx, int argc, char **argv, int *i)
{
    struct run_cli *r = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--check-rt")) {
        r->check_rt = true;
        return 1;
    }
    if (!strcmp(a, "--forever")) {
        r->o.forever = true;
        return 1;
    }
    if (strcmp(a, "--seconds") && strcmp(a, "--can") && strcmp(a, "--node") && strcmp(a, "--csv"))
        return 0;
    if (cli_need_arg(argc, argv, *i))
        return 2;
    const char *v = argv[++*i];
    char *end;
    if (!strcmp(a, "--can")) {
        r->can_if = v;
    } else if (!strcmp(a, "--csv")) {
        r->o.csv = v;
    } else if (!strcmp(a, "--node")) {
        long id = strtol(v, &end, 10);
        if (*end || end == v || id < 1 || id > 127) {
            fprintf(stderr, "accumctl: --node %s: a CANopen node id is 1 .. 127\n", v);
            return 2;
        }
        r->node = v;
    } else {
        r->seconds_given = true;
        if (cli_parse_secs(v, 0.0, false, 86400.0, &r->o.seconds) != 0) {
            fprintf(stderr, "accumctl: --seconds %s: must be a number in 0 .. 86400\n", v);
            return 2;
        }
    }
    return 1;
}

/* --can and --node are the last settings, so they override the configuration, are checked
 * with it (the node ids, the bus load) and stay over a SIGHUP's reload. Returns 0, or 2 after
 * printing the error. */
static int run_can_sets(const struct run_cli *r, struct cli *src)
{
    static char set_if[64], set_node[32];
    if (r->can_if) {
        static struct accum_config scratch;
        char err[512];
        config_defaults(&scratch);
        if (param_set(&scratch, "can.interface", r->can_if, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: --can %s: %s\n", r->can_if, err);
            return 2;
        }
        snprintf(set_if, sizeof set_if, "can.interface=%s", r->can_if);
    }
    if (r->node)
        snprintf(set_node, sizeof set_node, "can.valve.node=%s", r->node);
    const char *extra[2] = {r->can_if ? set_if : NULL, r->node ? set_node : NULL};
    for (int k = 0; k < 2; k++) {
        if (!extra[k])
            continue;
        if (src->n_sets >= CLI_MAX_SETS) {
            fprintf(stderr, "accumctl: too many options\n");
            return 2;
        }
        src->sets[src->n_sets++] = extra[k];
    }
    return 0;
}

static int cmd_run(int argc, char **argv)
{
    live_catch_signals(); /* before anything a signal could cut short */
    struct run_cli r = {.o = {.seconds = 60.0}};
    struct cli src = {0};
    int rc = cli_parse(argc, argv, &src, run_option, &r, run_usage);
    if (rc)
        return rc;
    struct live_opts o = r.o;
    if (r.check_rt) {
        static struct accum_config rcfg;
        rc = cli_build_config(&src, &rcfg);
        if (rc)
            return rc;
        char err[512];
        if (live_check_rt(&rcfg, r.seconds_given ? o.seconds : 10.0, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: %s\n", err);
            return 1;
        }
        return 0;
    }
    rc = run_can_sets(&r, &src);
    if (rc)
        return rc;
    static struct accum_config cfg;
    cli_reload_from(&src);
    rc = cli_build_config(&src, &cfg);
    if (rc)
        return rc;
    if (!config_can_in_use(&cfg)) {
        fprintf(stderr, "accumctl: run needs --can IFNAME or can.interface (the valve's CAN "
                        "interface)\n");
        return 2;
    }
    o.reload = cli_reload;
    if ((!cfg.mb.sig[MBS_PRESSURE].enabled && cfg.can.pressure_node == 0) ||
        (!cfg.mb.sig[MBS_LOAD_CELL].enabled && cfg.can.load_cell_node == 0)) {
        fprintf(stderr, "accumctl: the pressure (modbus.pressure.enabled or can.pressure.node) "
                        "and the load cell (modbus.load_cell.enabled or can.load_cell.node) "
                        "must each have a device: the loops need both\n");
        return 2;
    }
    const struct named_path paths[] = {{"--config", src.config, false},
                                       {"--csv", o.csv, true},
                                       {"log.events", cfg.events_path, true},
                                       {"sock.path", cfg.sock_path, true}};
    if (cli_refuse_same_files(paths, 4, NULL))
        return 2;
    /* The CSV is written at the end: a run of hours must not find out then. */
    if (cli_check_output("--csv", o.csv) || cli_output_folder("log.events", cfg.events_path))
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

static void modbus_read_usage(FILE *out)
{
    fprintf(out, "usage: accumctl modbus-read [--config FILE] [--set name=value]... "
                 "[--seconds S]\n\nStarts the Modbus backend on the configured signals "
                 "(modbus.<signal>.*) and prints\neach one's value, status and age twice a "
                 "second, then each bus's counts.\nExit 0 when every enabled signal is "
                 "delivering fresh values, else 1.\n");
}

static int modbus_read_option(void *ctx, int argc, char **argv, int *i)
{
    if (strcmp(argv[*i], "--seconds") != 0)
        return 0;
    if (cli_need_arg(argc, argv, *i))
        return 2;
    if (cli_parse_secs(argv[++*i], 0.0, false, 3600.0, ctx) != 0) {
        fprintf(stderr, "accumctl: --seconds %s: must be a number in 0 .. 3600\n", argv[*i]);
        return 2;
    }
    return 1;
}

static int cmd_modbus_read(int argc, char **argv)
{
    double seconds = 2.0;
    struct cli c;
    static struct accum_config cfg;
    int rc =
        cli_parse_config(argc, argv, modbus_read_option, &seconds, modbus_read_usage, &c, &cfg);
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
    } else if ((!is_fifo(path) && cli_config_is_file(path, err, sizeof err) != 0) ||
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
            if (cli_need_arg(argc, argv, i))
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
struct recipe_words {
    const char *w[3];
    int n;
};

static int recipe_word(void *ctx, int argc, char **argv, int *i)
{
    (void)argc;
    struct recipe_words *r = ctx;
    if (r->n < 3)
        r->w[r->n] = argv[*i];
    r->n++;
    return 1;
}

static int cmd_recipe(int argc, char **argv)
{
    const char *path = watch_default_socket();
    struct recipe_words r = {{NULL}, 0};
    int rc = socket_args(argc, argv, &path, recipe_word, &r);
    if (rc >= 0)
        return rc;
    const char *const *words = r.w;
    int nw = r.n;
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

static int dump_word(void *ctx, int argc, char **argv, int *i)
{
    (void)ctx;
    (void)argc;
    fprintf(stderr, "accumctl: dump: unexpected '%s' (see accumctl dump --help)\n", argv[*i]);
    return 2;
}

static int cmd_dump(int argc, char **argv)
{
    const char *path = watch_default_socket();
    int rc = socket_args(argc, argv, &path, dump_word, NULL);
    if (rc >= 0)
        return rc;
    char err[512];
    rc = params_dump_client(path, stdout, err, sizeof err);
    if (rc)
        fprintf(stderr, "accumctl: %s\n", err);
    return rc;
}

static int run_command(int argc, char **argv)
{
    const char *cmd = argv[1];
    if (!strcmp(cmd, "sim") || !strcmp(cmd, "paper") || !strcmp(cmd, "identify") ||
        !strcmp(cmd, "tune") || !strcmp(cmd, "trend"))
        return run_lab(argv);
    if (!strcmp(cmd, "params"))
        return cmd_params(argc, argv);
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
    return cli_main(argc, argv, run_command, usage);
}
