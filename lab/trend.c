/* trend.c - see trend.h. */
#include "trend.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include "cli.h"
#include "fsutil.h"
#include "plot.h"
#include "watch.h"

struct trend {
    const char *path, *png;
    double seconds;
    char dir[4096], csv[4200], gp[4200];
    char last[512]; /* the recorder's "ok ..." line, for the title */
};

struct csv_sink {
    FILE *f;
    unsigned long rows;
};

static int sink_csv(void *user, const char *line)
{
    struct csv_sink *c = user;
    c->rows++;
    return fputs(line, c->f) < 0 || fputc('\n', c->f) == EOF ? -1 : 0;
}

/* The options into T. Returns -1 to go on, else the exit status (0 after --help). */
static int trend_args(int argc, char **argv, struct trend *t)
{
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            printf("usage: accumctl trend [--socket PATH] [--seconds S] [--png FILE]\n\n"
                   "Plots the tension and the pressure (with its reference) of the last S\n"
                   "seconds (10) from the flight recorder of a running accumctl run or sim\n"
                   "--socket, with gnuplot: in the terminal (its dumb terminal, the terminal's\n"
                   "size), or as a PNG to FILE.\n");
            return 0;
        }
        if (!strcmp(a, "--socket") || !strcmp(a, "--seconds") || !strcmp(a, "--png")) {
            if (cli_need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--socket"))
                t->path = v;
            else if (!strcmp(a, "--png"))
                t->png = v;
            else if (cli_parse_secs(v, 0.0, false, 3660.0, &t->seconds) != 0) {
                fprintf(stderr, "accumctl: --seconds %s: must be a number above 0, at most 3660\n",
                        v);
                return 2;
            }
        } else {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl trend --help)\n", a);
            return 2;
        }
    }
    return -1;
}

/* The PNG's path: plottable, not the socket, its folder made. Returns -1 to go on, else the
 * exit status. */
static int trend_check_png(const struct trend *t)
{
    char err[8400];
    if (strchr(t->png, '\'')) {
        fprintf(stderr, "accumctl: %s: a path with a ' cannot be plotted (gnuplot quotes it)\n",
                t->png);
        return 2;
    }
    const struct named_path paths[] = {{"--socket", t->path, false}, {"--png", t->png, true}};
    if (paths_distinct(paths, 2, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 2;
    }
    if (mkdir_parent(t->png, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: --png %s\n", err);
        return 1;
    }
    return -1;
}

/* The recorder's last seconds into T's CSV. Returns -1 to go on, else the exit status. */
static int trend_fetch(struct trend *t)
{
    char err[8400], cmd[64];
    struct outfile out;
    struct csv_sink cs = {NULL, 0};
    snprintf(cmd, sizeof cmd, "record %.6g", t->seconds);
    cs.f = outfile_open(&out, t->csv, OUT_REPLACE, err, sizeof err);
    if (!cs.f) {
        fprintf(stderr, "accumctl: trend: %s\n", err);
        return 1;
    }
    int q = watch_request(t->path, cmd, sink_csv, &cs, t->last, sizeof t->last, err, sizeof err);
    if (q != 0) {
        outfile_abort(&out);
        fprintf(stderr, "accumctl: trend: %s%s\n", err, q == 2 ? " (is accumctl run going?)" : "");
        return q;
    }
    if (outfile_close(&out, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: trend: %s\n", err);
        return 1;
    }
    if (cs.rows < 3) {
        fprintf(stderr, "accumctl: trend: %lu rows: nothing to plot yet\n",
                cs.rows ? cs.rows - 1 : 0);
        return 1;
    }
    return -1;
}

/* The gnuplot script for T's CSV, sized to the terminal or for the PNG. Returns 0, or 1 after
 * printing the error. */
static int trend_script(const struct trend *t)
{
    char err[8400];
    struct outfile out;
    int cols = 100, lines = 40;
    struct winsize ws;
    if (!t->png && isatty(STDOUT_FILENO) && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 &&
        ws.ws_col >= 40 && ws.ws_row >= 16) {
        cols = ws.ws_col;
        lines = ws.ws_row - 1;
    }
    FILE *g = outfile_open(&out, t->gp, OUT_REPLACE, err, sizeof err);
    if (!g) {
        fprintf(stderr, "accumctl: trend: %s\n", err);
        return 1;
    }
    if (t->png)
        fprintf(g, "set terminal pngcairo size 1000,800 font 'Sans,10'\nset output '%s'\n", t->png);
    else
        fprintf(g, "set terminal dumb size %d,%d\n", cols, lines);
    fprintf(g,
            "set datafile separator ','\n"
            "set grid\nset autoscale xfix\nset key below\n"
            "set multiplot layout 2,1 title 'accumctl trend: %s'\n"
            "set ylabel 'tension (lbf)'\n"
            "plot '%s' using 1:10 with lines lw 2 title 'tension, measured'\n"
            "set ylabel 'pressure (psi)'\nset xlabel 'time (s)'\n"
            "plot '%s' using 1:17 with lines lw 2 title 'pressure, measured', "
            "'' using 1:8 with lines title 'reference'\n"
            "unset multiplot\n",
            watch_ok_text(t->last), t->csv, t->csv);
    if (outfile_close(&out, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: trend: %s\n", err);
        return 1;
    }
    return 0;
}

int trend_cmd(int argc, char **argv)
{
    struct trend t;
    memset(&t, 0, sizeof t);
    t.path = watch_default_socket();
    t.seconds = 10.0;
    int rc = trend_args(argc, argv, &t);
    if (rc >= 0)
        return rc;
    if (t.png && (rc = trend_check_png(&t)) >= 0)
        return rc;
    /* The rows and the script in a folder of their own, removed at the end. */
    const char *tmpdir = getenv("TMPDIR");
    snprintf(t.dir, sizeof t.dir, "%s/accumctl-trend-XXXXXX",
             tmpdir && tmpdir[0] ? tmpdir : "/tmp");
    if (!mkdtemp(t.dir)) {
        fprintf(stderr, "accumctl: trend: %s: %s\n", t.dir, strerror(errno));
        return 1;
    }
    snprintf(t.csv, sizeof t.csv, "%s/rows.csv", t.dir);
    snprintf(t.gp, sizeof t.gp, "%s/trend.gp", t.dir);
    rc = trend_fetch(&t);
    if (rc < 0)
        rc = trend_script(&t);
    if (rc == 0) {
        char err[8400];
        fflush(stdout); /* gnuplot's dumb plot comes after what is printed here */
        const char *pngs[] = {t.png};
        if (gnuplot_run(t.gp, pngs, t.png ? 1 : 0, false, err, sizeof err) != 0) {
            fprintf(stderr, "accumctl: trend: %s\n", err);
            rc = 1;
        } else if (t.png)
            printf("trend: %s -> %s\n", watch_ok_text(t.last), t.png);
    }
    unlink(t.csv);
    unlink(t.gp);
    rmdir(t.dir);
    return rc;
}
