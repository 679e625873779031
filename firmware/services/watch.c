/* watch.c - see watch.h. */
#include "watch.h"

#include <poll.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "fsutil.h"
#include "params.h"
#include "sockclient.h"

/* ---- the socket ---- */

int watch_request(const char *path, const char *cmd, int (*sink)(void *, const char *), void *user,
                  char *last, size_t lastlen, char *err, size_t errlen)
{
    /* A hung controller is a lost one; a stream of rows may take minutes, but never stops
     * for long. */
    const struct sockclient_req q = {
        .path = path, .line = cmd, .idle_s = WATCH_IO_TIMEOUT_S, .sink = sink, .user = user};
    static struct sockclient_reply r;
    int rc = sockclient_request(&q, &r);
    if (r.last) {
        snprintf(last, lastlen, "%s", r.last);
        if (r.end == SOCKCLIENT_REFUSED)
            snprintf(err, errlen, "%s", r.last + (r.last[6] == ' ' ? 7 : 6));
    } else {
        snprintf(err, errlen, "%s", r.err);
    }
    return rc;
}

/* What an "ok ..." line says after its ok. */
const char *watch_ok_text(const char *last)
{
    return strlen(last) > 3 ? last + 3 : "";
}

const char *watch_default_socket(void)
{
    static struct accum_config d;
    config_defaults(&d);
    return d.sock_path;
}

/* ---- record ---- */

static int sink_file(void *user, const char *line)
{
    FILE *f = user;
    return fputs(line, f) < 0 || fputc('\n', f) == EOF ? -1 : 0;
}

int watch_cmd_record(int argc, char **argv)
{
    const char *path = watch_default_socket(), *file = NULL;
    double seconds = -1.0;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            printf("usage: accumctl record [--seconds S] [--socket PATH] FILE\n\n"
                   "Writes the flight recorder's last S seconds (all it keeps,\n"
                   "recorder.seconds + recorder.after, without --seconds) of a running accumctl\n"
                   "run or sim --socket to FILE, in the format of accumctl sim --csv, every\n"
                   "tick. The controller streams the rows; this command writes FILE (whole, or\n"
                   "not at all: a failure leaves it as it was).\n");
            return 0;
        }
        if (!strcmp(a, "--socket") || !strcmp(a, "--seconds")) {
            if (cli_need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--socket"))
                path = v;
            else if (cli_parse_secs(v, 0.0, false, 3660.0, &seconds) != 0) {
                fprintf(stderr, "accumctl: --seconds %s: must be a number above 0, at most 3660\n",
                        v);
                return 2;
            }
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl record --help)\n", a);
            return 2;
        } else if (file) {
            fprintf(stderr, "accumctl: record takes one FILE, got '%s' and '%s'\n", file, a);
            return 2;
        } else {
            file = a;
        }
    }
    if (!file) {
        fprintf(stderr, "accumctl: record needs a FILE (see accumctl record --help)\n");
        return 2;
    }
    char err[8400];
    const struct named_path paths[] = {{"--socket", path, false}, {"FILE", file, true}};
    if (paths_distinct(paths, 2, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: %s\n", err);
        return 2;
    }
    if (mkdir_parent(file, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: record %s\n", err);
        return 1;
    }
    struct outfile out;
    FILE *f = outfile_open(&out, file, OUT_REPLACE, err, sizeof err);
    if (!f) {
        fprintf(stderr, "accumctl: record %s\n", err);
        return 1;
    }
    char cmd[64] = "record", last[512];
    if (seconds >= 0.0)
        snprintf(cmd, sizeof cmd, "record %.6g", seconds);
    int rc = watch_request(path, cmd, sink_file, f, last, sizeof last, err, sizeof err);
    if (rc != 0) {
        outfile_abort(&out);
        fprintf(stderr, "accumctl: record: %s%s\n", err,
                rc == 2 ? " (is accumctl run going?)" : "");
        return rc;
    }
    if (outfile_close(&out, err, sizeof err) != 0) {
        fprintf(stderr, "accumctl: record %s\n", err);
        return 1;
    }
    printf("record: %s -> %s\n", watch_ok_text(last), file);
    return 0;
}

/* ---- watch ---- */

static volatile sig_atomic_t quit_sig;
static void on_quit(int s)
{
    quit_sig = s;
}

/* What watch shows, from status and the recorder's newest row. */
struct view {
    char state[64], mode[64], faults[256], tension[64], pressure[64], p_ref[64], spool[64],
        ticks[64], overruns[64], loop_time[64], carriage[96];
};

static void take(char *dst, size_t len, const char *line, const char *key)
{
    size_t k = strlen(key);
    if (!strncmp(line, key, k) && line[k] == ' ')
        snprintf(dst, len, "%s", line + k + 1);
}

static int sink_status(void *user, const char *line)
{
    struct view *v = user;
    if (!strncmp(line, "pressure reference ", 19)) {
        take(v->p_ref, sizeof v->p_ref, line, "pressure reference");
        return 0;
    }
    take(v->state, sizeof v->state, line, "state");
    take(v->mode, sizeof v->mode, line, "mode");
    take(v->faults, sizeof v->faults, line, "faults");
    take(v->tension, sizeof v->tension, line, "tension");
    take(v->pressure, sizeof v->pressure, line, "pressure");
    take(v->spool, sizeof v->spool, line, "spool");
    take(v->ticks, sizeof v->ticks, line, "ticks");
    take(v->overruns, sizeof v->overruns, line, "overruns");
    take(v->loop_time, sizeof v->loop_time, line, "loop time");
    return 0;
}

/* The CSV's header, then its newest row: the carriage's columns by name. */
struct row_pick {
    int x_col, v_col, n;
    double x, v;
};

static int sink_row(void *user, const char *line)
{
    struct row_pick *p = user;
    int col = 0;
    for (const char *s = line; s; col++) {
        const char *comma = strchr(s, ',');
        size_t k = comma ? (size_t)(comma - s) : strlen(s);
        if (p->n == 0) {
            if (k == strlen("x_meas_in") && !strncmp(s, "x_meas_in", k))
                p->x_col = col;
            if (k == strlen("v_c_ins") && !strncmp(s, "v_c_ins", k))
                p->v_col = col;
        } else if (col == p->x_col) {
            p->x = strtod(s, NULL);
        } else if (col == p->v_col) {
            p->v = strtod(s, NULL);
        }
        s = comma ? comma + 1 : NULL;
    }
    p->n++;
    return 0;
}

/* One look at the controller: 0, or request's 1 / 2 for status. */
static int look(const char *path, struct view *v, char *err, size_t errlen)
{
    memset(v, 0, sizeof *v);
    char last[512];
    int rc = watch_request(path, "status", sink_status, v, last, sizeof last, err, errlen);
    if (rc != 0)
        return rc;
    struct row_pick p = {.x_col = 17, .v_col = 5};
    char e2[512];
    if (watch_request(path, "record 0", sink_row, &p, last, sizeof last, e2, sizeof e2) == 0 &&
        p.n >= 2)
        snprintf(v->carriage, sizeof v->carriage, "%.2f in  %+.2f in/s", p.x, p.v);
    else
        snprintf(v->carriage, sizeof v->carriage, "- (no recorder)");
    return 0;
}

static struct termios saved_tio;
static bool tio_saved, screen_on;

static void terminal_restore(void)
{
    if (screen_on) {
        fputs("\033[?25h\n", stdout);
        fflush(stdout);
        screen_on = false;
    }
    if (tio_saved) {
        tcsetattr(STDIN_FILENO, TCSANOW, &saved_tio);
        tio_saved = false;
    }
}

static void draw(const char *path, double interval, const struct view *v, bool tty)
{
    char clock[16];
    time_t now = time(NULL);
    struct tm tm;
    localtime_r(&now, &tm);
    strftime(clock, sizeof clock, "%H:%M:%S", &tm);
    if (!tty) {
        printf("%s state %s mode %s faults %s tension %s pressure %s reference %s carriage %s "
               "loop time %s\n",
               clock, v->state, v->mode, v->faults, v->tension, v->pressure, v->p_ref, v->carriage,
               v->loop_time);
        fflush(stdout);
        return;
    }
    /* home, clear: the whole view drawn again in place */
    printf("\033[H\033[2J");
    printf("accumctl watch  %s  every %g s  %s   (q or Ctrl-C quits)\n\n", path, interval, clock);
    printf("  state      %-16s mode      %s\n", v->state, v->mode);
    printf("  faults     %s\n", v->faults);
    printf("  tension    %s\n", v->tension);
    printf("  pressure   %-16s reference %s\n", v->pressure, v->p_ref);
    printf("  carriage   %s\n", v->carriage);
    printf("  spool      %s\n", v->spool);
    printf("  loop time  %-16s ticks     %s   overruns %s\n", v->loop_time, v->ticks, v->overruns);
    fflush(stdout);
}

int watch_cmd_watch(int argc, char **argv)
{
    const char *path = watch_default_socket();
    double interval = 1.0;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            printf("usage: accumctl watch [--socket PATH] [--interval S]\n\n"
                   "The live values of a running accumctl run or sim --socket (state, mode,\n"
                   "faults, tension, pressure and its reference, the carriage's position and\n"
                   "speed, the spool, the loop's time), refreshed in place every S seconds (1);\n"
                   "q or Ctrl-C quits. With stdout not a terminal: one line per refresh. Exits 1\n"
                   "with a message when the socket is lost.\n");
            return 0;
        }
        if (!strcmp(a, "--socket") || !strcmp(a, "--interval")) {
            if (cli_need_arg(argc, argv, i))
                return 2;
            const char *v = argv[++i];
            if (!strcmp(a, "--socket"))
                path = v;
            else if (cli_parse_secs(v, 0.0, false, 3600.0, &interval) != 0 || interval < 0.01) {
                fprintf(stderr, "accumctl: --interval %s: must be a number in 0.01 .. 3600\n", v);
                return 2;
            }
        } else {
            fprintf(stderr, "accumctl: unknown option '%s' (see accumctl watch --help)\n", a);
            return 2;
        }
    }
    struct view v;
    char err[600];
    int rc = look(path, &v, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, "accumctl: watch: %s%s\n", err, rc == 2 ? " (is accumctl run going?)" : "");
        return rc;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_quit; /* no SA_RESTART: the wait ends at once */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGHUP, &sa, NULL);
    bool tty = isatty(STDOUT_FILENO);
    bool keys = true; /* stdin still open: a q there quits */
    if (isatty(STDIN_FILENO) && tcgetattr(STDIN_FILENO, &saved_tio) == 0) {
        /* One key at a time, not echoed; Ctrl-C still a signal. */
        struct termios raw = saved_tio;
        raw.c_lflag &= ~(tcflag_t)(ICANON | ECHO);
        raw.c_cc[VMIN] = 1;
        raw.c_cc[VTIME] = 0;
        tio_saved = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
    }
    if (tty) {
        fputs("\033[?25l", stdout); /* the cursor hidden while the view is drawn */
        screen_on = true;
    }
    rc = 0;
    for (;;) {
        draw(path, interval, &v, tty);
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        bool quit = false;
        for (;;) {
            clock_gettime(CLOCK_MONOTONIC, &t1);
            double left = interval - ((double)(t1.tv_sec - t0.tv_sec) +
                                      1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
            if (quit_sig || left <= 0)
                break;
            struct pollfd p = {keys ? STDIN_FILENO : -1, POLLIN, 0};
            if (poll(&p, 1, (int)(left * 1000.0) + 1) > 0 && (p.revents & (POLLIN | POLLHUP))) {
                char c;
                ssize_t n = read(STDIN_FILENO, &c, 1);
                if (n <= 0)
                    keys = false; /* its end: only the signals quit now */
                else if (c == 'q' || c == 'Q')
                    quit = true;
            }
            if (quit)
                break;
        }
        if (quit || quit_sig)
            break;
        rc = look(path, &v, err, sizeof err);
        if (quit_sig)
            break;
        if (rc != 0) {
            terminal_restore();
            fprintf(stderr, "accumctl: watch: the controller's socket is lost: %s\n", err);
            return 1;
        }
    }
    terminal_restore();
    return 0;
}
