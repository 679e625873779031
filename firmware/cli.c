/* cli.c - see cli.h. */
#include "cli.h"

#include <errno.h>
#include <signal.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int cli_config_is_file(const char *path, char *err, size_t errlen)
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

int cli_build_config(const struct cli *c, struct accum_config *cfg)
{
    char err[512];
    config_defaults(cfg);
    if (c->preset && config_apply_preset(cfg, c->preset, err, sizeof err) != 0)
        goto bad;
    if (c->config && (cli_config_is_file(c->config, err, sizeof err) != 0 ||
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

int cli_output_folder(const char *opt, const char *path)
{
    char err[4400];
    if (!path || mkdir_parent(path, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "accumctl: %s %s\n", opt, err);
    return 1;
}

int cli_check_output(const char *opt, const char *path)
{
    if (!path)
        return 0;
    if (cli_output_folder(opt, path))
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

int cli_refuse_same_files(const struct named_path *p, int n, const char *hint)
{
    char err[8400];
    if (paths_distinct(p, n, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "accumctl: %s%s\n", err, hint ? hint : "");
    return 1;
}

int cli_parse_secs(const char *v, double lo, bool lo_ok, double hi, double *out)
{
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    if (end == v || *end || errno || strspn(v, "0123456789.eE+-") != strlen(v))
        return -1;
    if (!(x > lo || (lo_ok && x == lo)) || !(x <= hi))
        return -1;
    *out = x;
    return 0;
}

int cli_need_arg(int argc, char **argv, int i)
{
    if (i + 1 >= argc) {
        fprintf(stderr, "accumctl: %s needs a value\n", argv[i]);
        return 1;
    }
    return 0;
}

int cli_parse(int argc, char **argv, struct cli *c, cli_opt_fn own, void *ctx,
              void (*usage)(FILE *))
{
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--preset") || !strcmp(a, "--config") || !strcmp(a, "--set")) {
            if (cli_need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--preset"))
                c->preset = v;
            else if (!strcmp(a, "--config"))
                c->config = v;
            else if (c->n_sets >= CLI_MAX_SETS) {
                fprintf(stderr, "accumctl: more than %d --set options\n", CLI_MAX_SETS);
                return 2;
            } else
                c->sets[c->n_sets++] = v;
            continue;
        }
        int took = own ? own(ctx, argc, argv, &i) : 0;
        if (took == 1)
            continue;
        if (took != 0)
            return took;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            exit(0);
        }
        fprintf(stderr, "accumctl: unknown option '%s' (see accumctl %s --help)\n", a, argv[1]);
        return 2;
    }
    return 0;
}

int cli_parse_config(int argc, char **argv, cli_opt_fn own, void *ctx, void (*usage)(FILE *),
                     struct cli *c, struct accum_config *cfg)
{
    memset(c, 0, sizeof *c);
    int rc = cli_parse(argc, argv, c, own, ctx, usage);
    return rc ? rc : cli_build_config(c, cfg);
}

/* The sources a SIGHUP reads again: set once by the command at its start, read by the loop's
 * reload callback, which takes no context of its own. */
static struct cli reload_src;

void cli_reload_from(const struct cli *c)
{
    reload_src = *c;
}

int cli_reload(struct accum_config *out)
{
    int rc = cli_build_config(&reload_src, out);
    if (rc == 0 && reload_src.socket_path)
        snprintf(out->sock_path, sizeof out->sock_path, "%s", reload_src.socket_path);
    return rc;
}

/* The status main returns, for check_stdout. */
static int exit_status;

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

int cli_main(int argc, char **argv, int (*run)(int argc, char **argv), void (*usage)(FILE *))
{
    atexit(check_stdout);
    /* Past a file-size limit a write fails with EFBIG, which names the file, rather than the
     * signal ending the program with nothing said (gnuplot inherits this too). */
    signal(SIGXFSZ, SIG_IGN);
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    exit_status = run(argc, argv);
    return exit_status;
}
