/* cli.h - what the command lines of accumctl and accumlab share: the common options (--preset,
 * --config, --set) and the configuration built from them, the checks on the paths a command
 * writes, the reload a SIGHUP asks for, and stdout checked at exit. Exit statuses: 0 ok,
 * 1 runtime failure, 2 bad usage or a bad parameter (the message names it and its limit). */
#ifndef CLI_H
#define CLI_H

#include <stdio.h>

#include "fsutil.h"
#include "params.h"

#define CLI_MAX_SETS 256

struct cli {
    const char *preset;
    const char *config;
    const char *sets[CLI_MAX_SETS];
    int n_sets;
    const char *scenario;    /* sim --scenario, set as sim.scenario */
    const char *socket_path; /* sim --socket: stands for sock.path on a reload */
};

/* A command's own options for cli_parse: 1 when argv[*i] is one (*i moved past its value), 0 when
 * it is not, 2 (the exit status) after printing what is wrong with it. */
typedef int (*cli_opt_fn)(void *ctx, int argc, char **argv, int *i);

/* Parses argv[2..]: the common options, then OWN's (if not NULL); --help prints USAGE and exits
 * 0. Returns 0, or 2 after printing the error. */
int cli_parse(int argc, char **argv, struct cli *c, cli_opt_fn own, void *ctx,
              void (*usage)(FILE *));

/* The configuration is a regular file: a FIFO would block the start (or a SIGHUP's reload)
 * until something writes to it, a device such as /dev/zero would never end. Returns 0, or -1
 * with the message in err. */
int cli_config_is_file(const char *path, char *err, size_t errlen);

/* cli_parse into *C, then cli_build_config into *CFG. Returns 0, or 2 after printing the
 * error. */
int cli_parse_config(int argc, char **argv, cli_opt_fn own, void *ctx, void (*usage)(FILE *),
                     struct cli *c, struct accum_config *cfg);

/* The configuration from the defaults, the preset, the --config file, the scenario and each --set
 * in order, finalized. Returns 0, or 2 after printing the error. */
int cli_build_config(const struct cli *c, struct accum_config *cfg);

/* 1 (with "NAME needs a value" printed) when argv[i] has no value after it, else 0. */
int cli_need_arg(int argc, char **argv, int i);

/* A number of seconds in plain decimal (strtod alone would take 0x10 for 16), finite, in
 * (lo, hi] (lo itself when lo_ok). Returns 0 with *out, or -1. */
int cli_parse_secs(const char *v, double lo, bool lo_ok, double hi, double *out);

/* An output file's folder, made if it is missing (out/ in a fresh clone). Returns 0, or 1 after
 * printing the error. */
int cli_output_folder(const char *opt, const char *path);

/* An output written only at the end of the work: a path that cannot be written is refused
 * before the work. Its folder is made; the file is opened as it will be (its temporary beside
 * it), then dropped, PATH untouched. Returns 0, or 1 after printing the error. */
int cli_check_output(const char *opt, const char *path);

/* 1 after printing the error when two of the paths are one file (see paths_distinct), with HINT
 * after it if not NULL; else 0. */
int cli_refuse_same_files(const struct named_path *p, int n, const char *hint);

/* SIGHUP's reload: the sources C named (copied), read again by cli_reload. */
void cli_reload_from(const struct cli *c);
int cli_reload(struct accum_config *out);

/* main's frame: stdout checked at exit (a full disk, a file-size limit, a closed pipe: exit 1,
 * or the command's own failure status, with "stdout: <reason>"), SIGXFSZ ignored so that a
 * write past the file-size limit fails naming the file, then RUN's status. */
int cli_main(int argc, char **argv, int (*run)(int argc, char **argv), void (*usage)(FILE *));

#endif
