/* ctlsock.c - see ctlsock.h. */
#define _GNU_SOURCE /* accept4 */
#include "ctlsock.h"
#include "units.h"
#include "rt.h"
#include "paramio.h"
#include "sockclient.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <stdarg.h>
#include <pwd.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

/* The server's working storage: configurations and replies too large for a thread's stack,
 * allocated with the server and freed with it. Each buffer is a command's, used under cmd_lock
 * (the socket's and the HMI's threads run commands), unless its comment names the one thread
 * that uses it. */
struct ctlsock_work {
    struct accum_config set_cfg;     /* set: the running configuration with the one change */
    char log_lines[64][200];         /* log: a ring of the event log's last lines */
    struct accum_config merged;      /* a reload's or a recipe's changes over the running one */
    int changed[CTLSOCK_STAGED_MAX]; /* their live parameters, indices in param_table */
    char change_lines[8192];         /* each live change, reported once it is applied */
    struct accum_config reload_cfg;  /* a reload's sources, read before cmd_lock: the thread
                                        that reloads (the server's) */
    struct accum_config recipe_cfg;  /* a recipe read over the running configuration */
    char recipe_report[8192];
    char recipe_names[256][72];
    char reply[16384];        /* the server thread's: a client's answer */
    char reload_report[8192]; /* the server thread's: a SIGHUP reload's report */
};

int ctlsock_init(struct ctlsock *cs, const struct accum_config *cfg, struct supervisor *sup,
                 const char *events_path, char *err, size_t errlen)
{
    memset(cs, 0, sizeof *cs);
    cs->cfg = malloc(sizeof *cs->cfg);
    cs->work = calloc(1, sizeof *cs->work);
    if (!cs->cfg || !cs->work) {
        free(cs->cfg);
        cs->cfg = NULL;
        free(cs->work);
        cs->work = NULL;
        snprintf(err, errlen, "command socket: out of memory");
        return -1;
    }
    *cs->cfg = *cfg;
    cs->coef[0] = cfg->ctl;
    cs->active = 0;
    cs->sup = sup;
    cs->events_path = events_path;
    cs->fd = -1;
    cs->opt = "sock.path";
    atomic_init(&cs->pending, false);
    atomic_init(&cs->applied_tick, 0);
    atomic_init(&cs->stop, false);
    atomic_init(&cs->st.seq, 0);
    pthread_mutex_init(&cs->cmd_lock, NULL);
    atomic_init(&cs->reload_req, false);
    return 0;
}

const struct ctl_coef *ctlsock_coef(const struct ctlsock *cs)
{
    return &cs->coef[cs->active];
}

void ctlsock_tick(struct ctlsock *cs, struct runner *r, struct supervisor *sup)
{
    if (!atomic_load_explicit(&cs->pending, memory_order_acquire))
        return;
    int next = !cs->active;
    cs->coef[next] = cs->coef_staged;
    ctl_retune(&cs->coef[cs->active], &cs->coef[next], &r->st);
    r->coef = &cs->coef[next];
    cs->active = next;
    r->lim = cs->lim_staged;
    if (sup) {
        sup->cfg = cs->sup_staged;
        for (int i = 0; i < cs->staged_n; i++)
            sup_note_from(sup, r->next_ns, SUPE_SET, cs->staged_param[i], cs->staged_value[i],
                          cs->staged_source);
    }
    atomic_store_explicit(&cs->applied_tick, (unsigned long)r->ticks, memory_order_relaxed);
    atomic_store_explicit(&cs->pending, false, memory_order_release);
}

void ctlsock_publish(struct ctlsock *cs, const struct runner_record *rec, const struct runner *r)
{
    struct ctl_status now, *s = &now;
    memset(&now, 0, sizeof now);
    s->t_s = (double)rec->t_ns * 1e-9;
    s->t_meas_n = rec->in.t_meas_n;
    s->p_meas_pa = rec->in.p_meas_pa;
    s->p_ref_pa = rec->out.p_ref_pa;
    s->spool_cmd = rec->out.spool_cmd;
    s->state = rec->sup_state;
    s->mode = rec->out.mode;
    unsigned faults = 0;
    for (int f = 0; r->sup && f < SUPF_COUNT; f++)
        faults |= r->sup->latched[f] ? 1u << f : 0u;
    s->faults = faults;
    s->t_ok = rec->in.t_ok;
    s->p_ok = rec->in.p_ok;
    s->ticks = (unsigned long)r->ticks + 1;
    s->overruns = r->timing.overruns;
    const struct runner_stats *t = &r->stats;
    s->lat_mean_ns = t->latency.n ? t->latency.sum_ns / (double)t->latency.n : 0.0;
    s->lat_max_ns = (double)t->latency.max_ns;
    s->exec_mean_ns = t->exec.n ? t->exec.sum_ns / (double)t->exec.n : 0.0;
    s->exec_max_ns = (double)t->exec.max_ns;
    s->period_max_ns = (double)t->period.max_ns;
    uint64_t w[CTL_STATUS_WORDS] = {0};
    memcpy(w, &now, sizeof now);
    struct ctl_status_pub *pub = &cs->st;
    unsigned q = atomic_load_explicit(&pub->seq, memory_order_relaxed);
    atomic_store_explicit(&pub->seq, q + 1, memory_order_relaxed);
    atomic_thread_fence(memory_order_release);
    for (size_t i = 0; i < CTL_STATUS_WORDS; i++)
        atomic_store_explicit(&pub->w[i], w[i], memory_order_relaxed);
    atomic_store_explicit(&pub->seq, q + 2, memory_order_release);
}

void ctlsock_status(struct ctlsock *cs, struct ctl_status *out)
{
    struct ctl_status_pub *pub = &cs->st;
    uint64_t w[CTL_STATUS_WORDS];
    for (int tries = 0; tries < 1000; tries++) {
        unsigned a = atomic_load_explicit(&pub->seq, memory_order_acquire);
        if (a & 1u)
            continue;
        for (size_t i = 0; i < CTL_STATUS_WORDS; i++)
            w[i] = atomic_load_explicit(&pub->w[i], memory_order_relaxed);
        atomic_thread_fence(memory_order_acquire);
        if (atomic_load_explicit(&pub->seq, memory_order_relaxed) == a) {
            memcpy(out, w, sizeof *out);
            return;
        }
    }
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* Appends printf-style text to out. */
static void add(char *out, size_t len, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void add(char *out, size_t len, const char *fmt, ...)
{
    size_t n = strlen(out);
    if (n >= len)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(out + n, len - n, fmt, ap);
    va_end(ap);
}

/* Hands `next` (finalized) to the loop, which takes it whole at one tick boundary, with a SET
 * event for each of the n parameters params[] names. Waits (here, not in the loop) for the last
 * change to be taken first, then up to 2 s for this one. Returns 1 if the loop took it (at
 * *tick), 0 if it is staged but not yet taken, -1 if nothing was staged (the loop has not taken
 * the last change). */
static int stage(struct ctlsock *cs, const struct accum_config *next, const int *params, int n,
                 unsigned long *tick)
{
    for (int i = 0; i < 1000 && atomic_load(&cs->pending); i++)
        sleep_ms(1);
    if (atomic_load(&cs->pending))
        return -1;
    cs->coef_staged = next->ctl;
    cs->sup_staged = next->sup;
    cs->lim_staged = (struct runner_limits){.max_age_load_cell_s = next->max_age_load_cell_s,
                                            .max_age_pressure_s = next->max_age_pressure_s,
                                            .max_age_speed_s = next->max_age_speed_s,
                                            .overrun_fault_count = next->rt_overrun_count,
                                            .overrun_fault_periods = next->rt_overrun_periods};
    snprintf(cs->staged_source, sizeof cs->staged_source, "%s", cs->source);
    cs->staged_n = n < CTLSOCK_STAGED_MAX ? n : CTLSOCK_STAGED_MAX;
    for (int i = 0; i < cs->staged_n; i++) {
        cs->staged_param[i] = params[i];
        cs->staged_value[i] = param_value_si(next, &param_table[params[i]]);
    }
    atomic_store_explicit(&cs->pending, true, memory_order_release);
    *cs->cfg = *next;
    cs->sets++;
    for (int i = 0; i < 2000 && atomic_load(&cs->pending); i++)
        sleep_ms(1);
    if (atomic_load(&cs->pending))
        return 0;
    *tick = atomic_load(&cs->applied_tick);
    return 1;
}

static void cmd_set(struct ctlsock *cs, const char *name, const char *value, char *out, size_t len)
{
    const struct param_def *p = param_find(name);
    if (!p) {
        add(out, len, "error: %s: unknown parameter ('accumctl params' lists them)\n", name);
        return;
    }
    if (!(p->flags & PF_LIVE)) {
        add(out, len, "error: %s is restart-only: set it in the configuration and restart\n", name);
        return;
    }
    struct accum_config *scratch = &cs->work->set_cfg;
    *scratch = *cs->cfg;
    char err[256];
    if (param_set(scratch, name, value, err, sizeof err) != 0 ||
        config_finalize(scratch, err, sizeof err) != 0) {
        add(out, len, "error: %s\n", err);
        return;
    }
    int idx = (int)(p - param_table);
    unsigned long tick = 0;
    int rc = stage(cs, scratch, &idx, 1, &tick);
    char buf[128];
    param_format(cs->cfg, p, buf, sizeof buf);
    if (rc < 0)
        add(out, len, "error: the loop has not taken the last change (is it running?)\n");
    else if (rc == 0)
        add(out, len, "ok %s = %s (staged; the loop has not taken it yet)\n", name, buf);
    else
        add(out, len, "ok %s = %s (applied at tick %lu)\n", name, buf, tick);
}

static void cmd_log(struct ctlsock *cs, int n, char *out, size_t len)
{
    FILE *f = cs->events_path ? fopen(cs->events_path, "r") : NULL;
    if (!f) {
        add(out, len, "error: no event log (%s)\n", cs->events_path ? strerror(errno) : "none");
        return;
    }
    /* The last n lines, through a ring of line starts. */
    char(*lines)[200] = cs->work->log_lines;
    int count = 0;
    while (fgets(lines[count % 64], sizeof lines[0], f))
        count++;
    fclose(f);
    if (n > 64)
        n = 64;
    int from = count > n ? count - n : 0;
    for (int i = from; i < count; i++)
        add(out, len, "%s", lines[i % 64]);
    add(out, len, "ok %d of %d lines\n", count - from, count);
}

static void command(struct ctlsock *cs, const char *line, char *out, size_t len);
static void cmd_recipe(struct ctlsock *cs, const char *verb, const char *name, char *out,
                       size_t len);

void ctlsock_command_from(struct ctlsock *cs, const char *source, const char *line, char *out,
                          size_t len)
{
    pthread_mutex_lock(&cs->cmd_lock);
    snprintf(cs->source, sizeof cs->source, "%s", source && source[0] ? source : "socket");
    command(cs, line, out, len);
    pthread_mutex_unlock(&cs->cmd_lock);
}

void ctlsock_command(struct ctlsock *cs, const char *line, char *out, size_t len)
{
    ctlsock_command_from(cs, "socket", line, out, len);
}

void ctlsock_peer_source(int fd, char *out, size_t len)
{
    struct ucred cr;
    socklen_t cl = sizeof cr;
    /* no peer (not a connected Unix socket): the kernel's overflow uid, -1 */
    if (getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cr, &cl) != 0 || cl != sizeof cr ||
        cr.uid == (uid_t)-1) {
        snprintf(out, len, "socket");
        return;
    }
    struct passwd pw, *res = NULL;
    char buf[1024];
    if (getpwuid_r(cr.uid, &pw, buf, sizeof buf, &res) == 0 && res)
        snprintf(out, len, "socket, user %s uid %u", res->pw_name, (unsigned)cr.uid);
    else
        snprintf(out, len, "socket, uid %u", (unsigned)cr.uid);
}

/* The next word of *p into buf; false if it does not fit (buf then holds its start). */
static bool next_word(const char **p, char *buf, size_t size)
{
    const char *s = *p;
    while (*s && isspace((unsigned char)*s))
        s++;
    size_t n = 0;
    while (s[n] && !isspace((unsigned char)s[n]))
        n++;
    *p = s + n;
    snprintf(buf, size, "%.*s", (int)(n < size ? n : size - 1), s);
    return n < size;
}

/* Splits a command line into the command, its first argument and the rest (a value may hold a
 * space: "set p_ref 5.4 MPa"). Returns the number of parts present, or -1 with the reply
 * written if a part is too long. */
static int split_command(const char *line, char *cmd, size_t cmd_size, char *a, size_t a_size,
                         char *rest, size_t rest_size, char *out, size_t len)
{
    const char *p = line;
    if (!next_word(&p, cmd, cmd_size)) {
        add(out, len, "error: command '%s...' is longer than %zu characters\n", cmd, cmd_size - 1);
        return -1;
    }
    if (!next_word(&p, a, a_size)) {
        add(out, len, "error: %s: argument '%s...' is longer than %zu characters\n", cmd, a,
            a_size - 1);
        return -1;
    }
    while (*p && isspace((unsigned char)*p))
        p++;
    size_t n = strlen(p);
    while (n > 0 && isspace((unsigned char)p[n - 1]))
        n--;
    if (n >= rest_size) {
        add(out, len, "error: %s %s: value longer than %zu characters\n", cmd, a, rest_size - 1);
        return -1;
    }
    snprintf(rest, rest_size, "%.*s", (int)n, p);
    return !cmd[0] ? 0 : !a[0] ? 1 : !rest[0] ? 2 : 3;
}

static void command(struct ctlsock *cs, const char *line, char *out, size_t len)
{
    char cmd[32] = "", a[128] = "", b[128] = "";
    out[0] = '\0';
    cs->commands++;
    int n = split_command(line, cmd, sizeof cmd, a, sizeof a, b, sizeof b, out, len);
    /* the most parts each command takes */
    int most =
        !strcmp(cmd, "set") || !strcmp(cmd, "recipe") ? 3
        : !strcmp(cmd, "get") || !strcmp(cmd, "mode") || !strcmp(cmd, "log") || !strcmp(cmd, "dump")
            ? 2
            : 1;
    if (n < 0) {
        return;
    } else if (n < 1) {
        add(out, len, "error: empty command\n");
    } else if (n > most && (!strcmp(cmd, "status") || !strcmp(cmd, "ack") || !strcmp(cmd, "get") ||
                            !strcmp(cmd, "mode") || !strcmp(cmd, "log") || !strcmp(cmd, "dump"))) {
        add(out, len, "error: %s: unexpected '%s' (%s takes %d argument%s)\n", cmd,
            most == 1 ? a : b, cmd, most - 1, most == 2 ? "" : "s");
    } else if (!strcmp(cmd, "status")) {
        struct ctl_status s;
        memset(&s, 0, sizeof s);
        s.state = -1;
        ctlsock_status(cs, &s);
        const double lbf = LBF, psi = PSI;
        add(out, len, "state %s\nmode %s\n", sup_state_name(s.state), ctl_mode_name(s.mode));
        char faults[256] = "";
        for (int f = 0; f < SUPF_COUNT; f++)
            if (s.faults & (1u << f))
                add(faults, sizeof faults, "%s%s", faults[0] ? ", " : "", sup_fault_name(f));
        add(out, len, "faults %s\n", faults[0] ? faults : "none");
        add(out, len, "tension %.1f lbf%s\npressure %.1f psi%s\npressure reference %.1f psi\n",
            s.t_meas_n / lbf, s.t_ok ? "" : " (not valid)", s.p_meas_pa / psi,
            s.p_ok ? "" : " (not valid)", s.p_ref_pa / psi);
        add(out, len, "spool %.5f\nticks %lu\noverruns %lu\nloop time %.3f s\n", s.spool_cmd,
            s.ticks, s.overruns, s.t_s);
        add(out, len,
            "wake-up latency mean %.1f us, max %.1f us\nexecution mean %.1f us, max %.1f us\n"
            "period max %.1f us\n",
            s.lat_mean_ns * 1e-3, s.lat_max_ns * 1e-3, s.exec_mean_ns * 1e-3, s.exec_max_ns * 1e-3,
            s.period_max_ns * 1e-3);
        add(out, len, "ok\n");
    } else if (!strcmp(cmd, "get")) {
        const struct param_def *p = n >= 2 ? param_find(a) : NULL;
        if (!p) {
            add(out, len, "error: get %s: unknown parameter ('accumctl params' lists them)\n",
                n >= 2 ? a : "(no name)");
        } else {
            char buf[160];
            param_format(cs->cfg, p, buf, sizeof buf);
            add(out, len, "%s = %s\nok\n", a, buf);
        }
    } else if (!strcmp(cmd, "set")) {
        if (n < 3)
            add(out, len, "error: usage: set NAME VALUE\n");
        else
            cmd_set(cs, a, b, out, len);
    } else if (!strcmp(cmd, "ack")) {
        if (cs->sup)
            sup_ack(cs->sup);
        add(out, len, "ok acknowledged (faults whose cause is gone clear at the next tick)\n");
    } else if (!strcmp(cmd, "mode")) {
        if (n < 2 || (strcmp(a, "run") && strcmp(a, "standby"))) {
            add(out, len, "error: mode %s: must be run or standby\n", n >= 2 ? a : "(none)");
        } else {
            if (cs->sup)
                sup_mode(cs->sup, !strcmp(a, "run"));
            add(out, len, "ok mode %s requested\n", a);
        }
    } else if (!strcmp(cmd, "log")) {
        char *end = NULL;
        errno = 0;
        long k = n >= 2 ? strtol(a, &end, 10) : 20;
        if (n >= 2 && (end == a || *end || errno || k < 1 || k > 64))
            add(out, len, "error: log %s: N must be a whole number 1 .. 64\n", a);
        else
            cmd_log(cs, (int)k, out, len);
    } else if (!strcmp(cmd, "recipe")) {
        cmd_recipe(cs, n >= 2 ? a : "", n >= 3 ? b : "", out, len);
    } else if (!strcmp(cmd, "dump")) {
        /* the generation: each set and reload changes the configuration */
        params_dump_reply(cs->cfg, cs->sets, n >= 2 ? a : "", out, len);
    } else {
        add(out, len,
            "error: unknown command '%s' (status, get, set, ack, mode, log, dump, recipe)\n", cmd);
    }
}

void ctlsock_request_reload(struct ctlsock *cs)
{
    atomic_store(&cs->reload_req, true);
}

/* A new configuration `fresh` (its sources read, not yet checked) applied as a reload applies
 * it, all or nothing: checked whole, then every live parameter that differs from the running
 * one staged together at one tick boundary; the restart-only ones that differ reported. The
 * report's lines begin with `what` ("reload", "recipe NAME"); a restart-only change is
 * followed by `restart_note`. The caller holds cmd_lock.
 * Returns the number of live parameters set, or -1 if refused (nothing changed). */
static int apply_fresh(struct ctlsock *cs, struct accum_config *fresh, const char *what,
                       const char *restart_note, char *out, size_t len)
{
    struct accum_config *next = &cs->work->merged;
    /* All or nothing: the new configuration checked whole, then its live changes together. */
    char err[512];
    int n = config_finalize(fresh, err, sizeof err) == 0
                ? config_reload_merge(cs->cfg, fresh, next, err, sizeof err)
                : -1;
    int *changed = cs->work->changed;
    char *lines = cs->work->change_lines;
    const size_t lines_size = sizeof cs->work->change_lines;
    char names[512] = "";
    int n_live = 0;
    lines[0] = '\0';
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!param_differs(cs->cfg, fresh, p))
            continue;
        char was[160], now[160];
        param_format(cs->cfg, p, was, sizeof was);
        param_format(fresh, p, now, sizeof now);
        if (!param_live(p)) {
            add(out, len, "%s: %s changed (%s -> %s): restart-only, %s\n", what, p->name, was, now,
                restart_note);
            continue;
        }
        add(lines, lines_size, "%s: %s %s -> %s\n", what, p->name, was, now);
        add(names, sizeof names, "%s%s", n_live ? ", " : " (", p->name);
        if (n_live < CTLSOCK_STAGED_MAX)
            changed[n_live++] = (int)i;
    }
    unsigned long tick = 0;
    int rc = n > 0 ? stage(cs, next, changed, n_live, &tick) : 1;
    if (n > 0 && rc < 0) {
        snprintf(err, sizeof err, "the loop has not taken the last change (is it running?)");
        n = -1;
    }
    if (n < 0) {
        add(out, len, "%s: refused, nothing changed%s%s: %s\n", what, names, names[0] ? ")" : "",
            err);
    } else if (n == 0) {
        add(out, len, "%s: 0 live parameters set\n", what);
    } else {
        add(out, len, "%s", lines);
        if (rc == 0)
            add(out, len, "%s: %d live parameter%s set (staged; the loop has not taken them yet)\n",
                what, n, n == 1 ? "" : "s");
        else
            add(out, len, "%s: %d live parameter%s set (applied at tick %lu)\n", what, n,
                n == 1 ? "" : "s", tick);
    }
    return n;
}

int ctlsock_reload(struct ctlsock *cs, char *out, size_t len)
{
    out[0] = '\0';
    if (!cs->reload) {
        add(out, len, "reload: no configuration source\n");
        return -1;
    }
    struct accum_config *fresh = &cs->work->reload_cfg;
    if (cs->reload(fresh) != 0) {
        add(out, len, "reload: the configuration did not load; nothing changed\n");
        return -1;
    }
    pthread_mutex_lock(&cs->cmd_lock);
    snprintf(cs->source, sizeof cs->source, "SIGHUP reload");
    cs->reloads++;
    int n = apply_fresh(cs, fresh, "reload", "at the next start", out, len);
    pthread_mutex_unlock(&cs->cmd_lock);
    return n;
}

static uint64_t mono_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000000ULL + (uint64_t)t.tv_nsec;
}

/* One connection the server is reading: its line so far, and when it connected. */
struct ctl_client {
    int fd; /* -1 once answered */
    size_t n;
    uint64_t t0_ns;
    char line[CTLSOCK_LINE_MAX + 2]; /* the line, its newline and a NUL */
};

/* Reads what the client has sent, without waiting. True once its answer is due: its line is
 * whole, too long for the buffer, or it hung up (or its socket failed). */
static bool client_read(struct ctl_client *c)
{
    for (;;) {
        size_t room = sizeof c->line - 1 - c->n;
        ssize_t r = recv(c->fd, c->line + c->n, room, MSG_DONTWAIT);
        if (r > 0) {
            c->n += (size_t)r;
            if (memchr(c->line + c->n - (size_t)r, '\n', (size_t)r) || c->n == sizeof c->line - 1)
                return true;
            continue;
        }
        if (r == 0)
            return true;
        if (errno == EINTR)
            continue;
        return errno != EAGAIN && errno != EWOULDBLOCK;
    }
}

/* A command another module answers on the connection itself (the flight recorder's `record`,
 * megabytes long): on a blocking socket with a send deadline, so that a client that stops
 * reading costs the server at most that long. Returns 1, the connection closed, if the module
 * took the line. */
static int stream_line(struct ctlsock *cs, struct ctl_client *c, const char *line)
{
    int fl = fcntl(c->fd, F_GETFL);
    struct timeval tv = {.tv_sec = 2};
    if (fl < 0 || fcntl(c->fd, F_SETFL, fl & ~O_NONBLOCK) != 0 ||
        setsockopt(c->fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv) != 0)
        return 0;
    if (!cs->stream(cs->stream_user, line, c->fd)) {
        fcntl(c->fd, F_SETFL, fl);
        return 0;
    }
    close(c->fd);
    c->fd = -1;
    c->n = 0;
    return 1;
}

/* Answers the client and closes its connection: the command's reply if its line is whole,
 * else why not; or, given one, the reply why (it is dropped). */
static void client_answer(struct ctlsock *cs, struct ctl_client *c, const char *why)
{
    char *reply = cs->work->reply;
    const size_t reply_size = sizeof cs->work->reply;
    char *line = c->line;
    size_t n = c->n;
    line[n] = '\0';
    char *nl = memchr(line, '\n', n);
    /* Only a whole line is a command: a line cut by its length, by a client that stopped
     * writing (CTLSOCK_LINE_S) or hung up mid-line could be a different one ("set pid.kp 0.00"
     * of "set pid.kp 0.003"). */
    if (why) {
        snprintf(reply, reply_size, "%s", why);
    } else if (nl && memchr(line, '\0', (size_t)(nl - line))) {
        /* a NUL would end the command early: "set pid.kp 0.00\0" "3" */
        snprintf(reply, reply_size, "error: a NUL byte in the command\n");
    } else if (nl) {
        *nl = '\0';
        if (cs->stream && stream_line(cs, c, line))
            return;
        char source[SUP_SOURCE_MAX];
        ctlsock_peer_source(c->fd, source, sizeof source);
        ctlsock_command_from(cs, source, line, reply, reply_size);
    } else if (n == sizeof c->line - 1) {
        snprintf(reply, reply_size, "error: command longer than %d characters\n", CTLSOCK_LINE_MAX);
    } else if (n > 0) {
        snprintf(reply, reply_size, "error: incomplete command (no newline): '%.60s'\n", line);
    } else {
        snprintf(reply, reply_size, "error: empty command\n");
    }
    size_t len = strlen(reply), off = 0;
    while (off < len) {
        /* MSG_NOSIGNAL: a client gone before its answer would raise SIGPIPE in the controller.
         * MSG_DONTWAIT: a client that does not read must not hold the server; the reply (16 KiB
         * at most) fits the socket's buffer, so only such a client loses any of it. */
        ssize_t w = send(c->fd, reply + off, len - off, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            break;
        off += (size_t)w;
    }
    close(c->fd);
    c->fd = -1;
    c->n = 0;
}

/* Drops the answered clients (fd -1) from the table, keeping the others in their order. */
static void compact(struct ctlsock *cs)
{
    int k = 0;
    for (int i = 0; i < cs->n_clients; i++)
        if (cs->clients[i].fd >= 0)
            cs->clients[k++] = cs->clients[i];
    cs->n_clients = k;
}

/* Takes the connections waiting (at most a table's worth a round, so the clients in the table
 * are read in between), each at the end of the table: it is in the order of connection. A full
 * table drops its first, the client that has waited longest: a real client sends its line as it
 * connects, so that one is the likeliest to be one that never will. */
static void accept_clients(struct ctlsock *cs, uint64_t now)
{
    for (int k = 0; k < CTLSOCK_MAX_CLIENTS; k++) {
        int fd = accept4(cs->fd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0)
            return;
        if (cs->n_clients == CTLSOCK_MAX_CLIENTS) {
            char why[160];
            snprintf(why, sizeof why,
                     "error: too many clients: %d waiting at once, the most; this one, the "
                     "longest waiting without a whole line, is dropped\n",
                     CTLSOCK_MAX_CLIENTS);
            client_answer(cs, &cs->clients[0], why);
            compact(cs);
        }
        cs->clients[cs->n_clients++] = (struct ctl_client){.fd = fd, .n = 0, .t0_ns = now};
    }
}

/* A recipe's name: letters, digits, '_', '-' and '.' (not first), at most 64: a file of
 * recipe.dir and nothing outside it. Returns NULL, or why not. */
static const char *recipe_name_fault(const char *name)
{
    size_t n = strlen(name);
    if (n == 0)
        return "no name";
    if (n > 64)
        return "longer than 64 characters";
    if (name[0] == '.')
        return "it begins with '.'";
    for (size_t i = 0; i < n; i++)
        if (!isalnum((unsigned char)name[i]) && !strchr("_-.", name[i]))
            return "only letters, digits, '_', '-' and '.' are allowed";
    return NULL;
}

static int name_cmp(const void *a, const void *b)
{
    return strcmp((const char *)a, (const char *)b);
}

/* recipe list: the names in recipe.dir, sorted. */
static void recipe_list(struct ctlsock *cs, char *out, size_t len)
{
    const char *dir = cs->cfg->recipe_dir;
    DIR *d = opendir(dir);
    if (!d) {
        add(out, len, "error: recipe list: recipe.dir %s: %s\n", dir, strerror(errno));
        return;
    }
    char(*names)[72] = cs->work->recipe_names;
    int n = 0, more = 0;
    for (struct dirent *e; (e = readdir(d));) {
        size_t k = strlen(e->d_name);
        if (k <= 4 || strcmp(e->d_name + k - 4, ".ini") != 0)
            continue;
        char name[72];
        snprintf(name, sizeof name, "%.*s", (int)(k - 4 < 71 ? k - 4 : 71), e->d_name);
        if (k - 4 > 64 || recipe_name_fault(name))
            continue; /* not one recipe load could name */
        char path[400];
        struct stat st;
        if (snprintf(path, sizeof path, "%s/%s", dir, e->d_name) >= (int)sizeof path)
            continue; /* a path recipe load could not open either */
        if (stat(path, &st) != 0 || !S_ISREG(st.st_mode))
            continue; /* nor one it would read */
        if (n < 256)
            snprintf(names[n++], sizeof names[0], "%s", name);
        else
            more++;
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof names[0], name_cmp);
    for (int i = 0; i < n; i++)
        add(out, len, "%s\n", names[i]);
    add(out, len, "ok %d recipe%s in %s%s\n", n, n == 1 ? "" : "s", dir,
        more ? " (and more not listed)" : "");
}

/* recipe load NAME: recipe.dir/NAME.ini read over the running configuration and applied as a
 * reload applies its sources: every live parameter it changes, all together or none. The
 * caller holds cmd_lock. */
static void recipe_load(struct ctlsock *cs, const char *name, char *out, size_t len)
{
    const char *why = recipe_name_fault(name);
    if (why) {
        add(out, len, "error: recipe load '%s': not a recipe name: %s\n", name, why);
        return;
    }
    char path[400], err[512];
    if (snprintf(path, sizeof path, "%s/%s.ini", cs->cfg->recipe_dir, name) >= (int)sizeof path) {
        add(out, len,
            "error: recipe %s: recipe.dir %s and the name make a path longer than %zu "
            "characters\n",
            name, cs->cfg->recipe_dir, sizeof path - 1);
        return;
    }
    struct stat st;
    if (stat(path, &st) != 0) {
        add(out, len, "error: recipe %s: %s: %s ('recipe list' names them)\n", name, path,
            strerror(errno));
        return;
    }
    if (!S_ISREG(st.st_mode)) {
        /* a FIFO would hold the server until something writes to it */
        add(out, len, "error: recipe %s: %s: not a regular file\n", name, path);
        return;
    }
    struct accum_config *fresh = &cs->work->recipe_cfg;
    *fresh = *cs->cfg;
    if (config_load_ini(fresh, path, err, sizeof err) != 0) {
        add(out, len, "error: recipe %s: refused, nothing changed: %s\n", name, err);
        return;
    }
    char what[80];
    snprintf(what, sizeof what, "recipe %s", name);
    /* its sets' source: the recipe, and who loaded it */
    char by[SUP_SOURCE_MAX];
    snprintf(by, sizeof by, "%s", cs->source);
    int k = snprintf(cs->source, sizeof cs->source, "recipe %s, ", name);
    if (k > 0 && (size_t)k < sizeof cs->source)
        memcpy(cs->source + k, by, strnlen(by, sizeof cs->source - (size_t)k - 1) + 1);
    cs->source[sizeof cs->source - 1] = '\0';
    char *report = cs->work->recipe_report;
    report[0] = '\0';
    /* a recipe is no source of the configuration: a restart does not read it */
    int n = apply_fresh(cs, fresh, what, "not set (a recipe sets live parameters only)", report,
                        sizeof cs->work->recipe_report);
    add(out, len, "%s", report);
    if (n < 0)
        add(out, len, "error: recipe %s: refused\n", name);
    else
        add(out, len, "ok recipe %s loaded\n", name);
}

static void cmd_recipe(struct ctlsock *cs, const char *verb, const char *name, char *out,
                       size_t len)
{
    if (!strcmp(verb, "list") && !name[0])
        recipe_list(cs, out, len);
    else if (!strcmp(verb, "load") && name[0])
        recipe_load(cs, name, out, len);
    else
        add(out, len, "error: usage: recipe list | recipe load NAME\n");
}

static void *server(void *arg)
{
    struct ctlsock *cs = arg;
    struct ctl_client *cl = cs->clients;
    struct pollfd p[1 + CTLSOCK_MAX_CLIENTS];
    const uint64_t line_ns = (uint64_t)CTLSOCK_LINE_S * 1000000000ULL;
    while (!atomic_load(&cs->stop)) {
        if (atomic_exchange(&cs->reload_req, false)) {
            char *report = cs->work->reload_report;
            ctlsock_reload(cs, report, sizeof cs->work->reload_report);
            fputs(report, stdout);
            fflush(stdout);
        }
        /* Every client and the listening socket at once; woken by the first client's time
         * running out, and at least every 100 ms for the stop and a reload. */
        uint64_t now = mono_ns();
        int n = cs->n_clients, wait_ms = 100;
        p[0] = (struct pollfd){cs->fd, POLLIN, 0};
        for (int i = 0; i < n; i++) {
            p[1 + i] = (struct pollfd){cl[i].fd, POLLIN, 0};
            uint64_t end = cl[i].t0_ns + line_ns;
            int left_ms = end > now ? (int)((end - now) / 1000000ULL) + 1 : 0;
            if (left_ms < wait_ms)
                wait_ms = left_ms;
        }
        if (poll(p, (nfds_t)(1 + n), wait_ms) < 0) {
            if (errno != EINTR)
                sleep_ms(10); /* not a spin, whatever went wrong */
            continue;
        }
        /* In the order of connection: a client is answered no later than one after it. */
        now = mono_ns();
        for (int i = 0; i < n; i++) {
            if ((p[1 + i].revents && client_read(&cl[i])) || now - cl[i].t0_ns >= line_ns)
                client_answer(cs, &cl[i], NULL);
        }
        compact(cs);
        if (p[0].revents & POLLIN)
            accept_clients(cs, now);
    }
    for (int i = 0; i < cs->n_clients; i++)
        client_answer(cs, &cl[i], "error: the controller is stopping\n");
    cs->n_clients = 0;
    return NULL;
}

int ctlsock_path_fits(const char *what, const char *path, char *err, size_t errlen)
{
    const size_t most = sizeof(((struct sockaddr_un *)0)->sun_path) - 1;
    size_t n = strlen(path);
    if (n == 0) {
        snprintf(err, errlen, "%s: an empty path", what);
        return -1;
    }
    if (n <= most)
        return 0;
    snprintf(err, errlen,
             "%s %s: %zu characters, longer than the %zu a Unix socket's path can hold (choose "
             "a shorter path)",
             what, path, n, most);
    return -1;
}

static const char *file_kind(mode_t m)
{
    return S_ISREG(m)    ? "a regular file"
           : S_ISDIR(m)  ? "a directory"
           : S_ISLNK(m)  ? "a symbolic link"
           : S_ISFIFO(m) ? "a FIFO"
           : S_ISCHR(m)  ? "a character device"
           : S_ISBLK(m)  ? "a block device"
                         : "not a socket";
}

/* An exclusive lock on the folder that path is in, so that two controllers starting at once
 * cannot both find a stale socket there and the second remove the first's new one. -1 without
 * it (a filesystem without flock, the folder unreadable or missing): then the checks alone
 * guard the path, and bind says what is wrong with the folder. */
static int lock_folder(const char *path)
{
    char d[sizeof(((struct sockaddr_un *)0)->sun_path)];
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(d, sizeof d, ".");
    else if (slash == path)
        snprintf(d, sizeof d, "/");
    else
        snprintf(d, sizeof d, "%.*s", (int)(slash - path), path);
    int fd = open(d, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return -1;
    /* Held for a bind and a listen; 5 s is a holder that is not another accumctl starting. */
    for (int i = 0; i < 500; i++) {
        if (flock(fd, LOCK_EX | LOCK_NB) == 0)
            return fd;
        if (errno != EWOULDBLOCK && errno != EINTR)
            break;
        sleep_ms(10);
    }
    close(fd);
    return -1;
}

/* Makes path free for our socket: nothing there, or a socket nobody answers (removed). Anything
 * else is refused and left as it is: a typo must not delete a file, and a second controller
 * must not take the first's socket over. */
static int claim_path(const char *what, const char *path, char *err, size_t errlen)
{
    struct stat st;
    if (lstat(path, &st) != 0) {
        if (errno == ENOENT)
            return 0;
        snprintf(err, errlen, "%s %s: %s", what, path, strerror(errno));
        return -1;
    }
    if (!S_ISSOCK(st.st_mode)) {
        snprintf(err, errlen,
                 "%s %s: is %s, not a socket; refused, left as it is (remove it or choose "
                 "another path)",
                 what, path, file_kind(st.st_mode));
        return -1;
    }
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd < 0) {
        snprintf(err, errlen, "%s %s: %s", what, path, strerror(errno));
        return -1;
    }
    int rc;
    do
        rc = connect(fd, (struct sockaddr *)&sa, sizeof sa);
    while (rc != 0 && errno == EINTR);
    int e = errno;
    close(fd);
    /* A full backlog (EAGAIN) is a server too: a busy one. */
    if (rc == 0 || e == EAGAIN) {
        snprintf(err, errlen,
                 "%s %s: another accumctl serves it (a server answers there); refused, left as "
                 "it is",
                 what, path);
        return -1;
    }
    if (e != ECONNREFUSED) {
        snprintf(err, errlen,
                 "%s %s: a socket, and connecting to it to see whether a server answers failed: "
                 "%s; refused, left as it is",
                 what, path, strerror(e));
        return -1;
    }
    if (unlink(path) != 0 && errno != ENOENT) {
        snprintf(err, errlen,
                 "%s %s: a stale socket (no server answers), which cannot be removed: %s", what,
                 path, strerror(errno));
        return -1;
    }
    return 0;
}

/* Removes the socket at cs->path if it is still the one we bound. */
static void unlink_own(struct ctlsock *cs)
{
    struct stat st;
    if (lstat(cs->path, &st) == 0 && S_ISSOCK(st.st_mode) && st.st_dev == cs->sock_dev &&
        st.st_ino == cs->sock_ino)
        unlink(cs->path);
}

int ctlsock_listen(struct ctlsock *cs, char *err, size_t errlen)
{
    const struct accum_config *cfg = cs->cfg;
    const char *what = cs->opt ? cs->opt : "sock.path";
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    if (ctlsock_path_fits(what, cfg->sock_path, err, errlen) != 0)
        return -1;
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", cfg->sock_path);
    snprintf(cs->path, sizeof cs->path, "%s", cfg->sock_path);
    cs->clients = malloc(CTLSOCK_MAX_CLIENTS * sizeof *cs->clients);
    if (!cs->clients) {
        snprintf(err, errlen, "command socket: out of memory");
        return -1;
    }
    cs->n_clients = 0;
    cs->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (cs->fd < 0) {
        snprintf(err, errlen, "command socket: %s", strerror(errno));
        return -1;
    }
    /* The check, the removal of a stale socket, the bind and the listen under the folder's
     * lock: a socket bound but not yet listening would look stale to another controller. */
    int lock = lock_folder(sa.sun_path);
    bool bound = false;
    if (claim_path(what, sa.sun_path, err, errlen) != 0) {
        /* err says why */
    } else if (bind(cs->fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        snprintf(err, errlen, "%s %s: %s", what, sa.sun_path, strerror(errno));
    } else {
        bound = true;
        struct stat st;
        if (stat(sa.sun_path, &st) == 0) {
            cs->sock_dev = st.st_dev;
            cs->sock_ino = st.st_ino;
        }
        if (listen(cs->fd, CTLSOCK_MAX_CLIENTS) != 0) {
            snprintf(err, errlen, "%s %s: %s", what, sa.sun_path, strerror(errno));
            unlink_own(cs);
            bound = false;
        }
    }
    if (lock >= 0)
        close(lock); /* and with it the lock */
    if (!bound) {
        close(cs->fd);
        cs->fd = -1;
        return -1;
    }
    uid_t uid = (uid_t)-1;
    gid_t gid = (gid_t)-1;
    if (cfg->sock_owner[0]) {
        struct passwd *pw = getpwnam(cfg->sock_owner);
        if (!pw) {
            snprintf(err, errlen, "sock.owner %s: no such user", cfg->sock_owner);
            goto fail;
        }
        uid = pw->pw_uid;
    }
    if (cfg->sock_group[0]) {
        struct group *gr = getgrnam(cfg->sock_group);
        if (!gr) {
            snprintf(err, errlen, "sock.group %s: no such group", cfg->sock_group);
            goto fail;
        }
        gid = gr->gr_gid;
    }
    if (chmod(sa.sun_path, 0660) != 0 ||
        ((uid != (uid_t)-1 || gid != (gid_t)-1) && chown(sa.sun_path, uid, gid) != 0)) {
        snprintf(err, errlen, "%s %s: %s", what, sa.sun_path, strerror(errno));
        goto fail;
    }
    int rc = rt_thread_create(&cs->thread, "accum-sock", server, cs);
    if (rc != 0) {
        snprintf(err, errlen, "command socket thread: %s", strerror(rc));
        goto fail;
    }
    cs->running = true;
    return 0;
fail:
    close(cs->fd);
    cs->fd = -1;
    unlink_own(cs);
    return -1;
}

void ctlsock_close(struct ctlsock *cs)
{
    if (cs->running) {
        atomic_store(&cs->stop, true);
        pthread_join(cs->thread, NULL);
        cs->running = false;
    }
    if (cs->fd >= 0) {
        close(cs->fd);
        cs->fd = -1;
        unlink_own(cs);
    }
    free(cs->clients);
    cs->clients = NULL;
    free(cs->cfg);
    cs->cfg = NULL;
    free(cs->work);
    cs->work = NULL;
}

static int print_line(void *user, const char *line)
{
    (void)user;
    puts(line);
    return 0;
}

int ctlsock_client(const char *path, const char *line, double timeout_s)
{
    /* One deadline for the connection, the line and the whole answer: a server that accepts
     * and never answers, or never accepts (its backlog full), or answers a byte a minute, must
     * not hang the operator's shell. */
    const struct sockclient_req q = {.path = path,
                                     .line = line,
                                     .deadline_s = timeout_s,
                                     .hint = "--timeout S waits longer",
                                     .sink = print_line};
    static struct sockclient_reply r;
    int rc = sockclient_request(&q, &r);
    if (r.end == SOCKCLIENT_OK || r.end == SOCKCLIENT_REFUSED) {
        puts(r.last);
        return rc;
    }
    if (*r.rest)
        puts(r.rest); /* the answer so far, its line ended */
    fprintf(stderr, "accumctl: %s%s\n", r.err,
            r.end == SOCKCLIENT_NO_SERVER ? " (is accumctl run going?)" : "");
    /* 2: no server to ask; 1: one that did not answer in time, or in whole */
    return r.end == SOCKCLIENT_FAILED || r.end == SOCKCLIENT_NO_SERVER ? 2 : 1;
}

void ctlsock_catch_signals(void (*on_stop)(int), void (*on_hup)(int))
{
    struct sigaction sa, old;
    memset(&sa, 0, sizeof sa);
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    sa.sa_handler = on_hup;
    sigaction(SIGHUP, &sa, NULL);
    sa.sa_handler = on_stop;
    sigaction(SIGTERM, &sa, NULL);
    if (sigaction(SIGINT, NULL, &old) != 0 || old.sa_handler != SIG_IGN)
        sigaction(SIGINT, &sa, NULL);
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGHUP);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    pthread_sigmask(SIG_UNBLOCK, &set, NULL);
}
