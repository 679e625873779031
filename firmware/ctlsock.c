/* ctlsock.c - see ctlsock.h. */
#include "ctlsock.h"
#include "paramio.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <grp.h>
#include <poll.h>
#include <stdarg.h>
#include <pwd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

int ctlsock_init(struct ctlsock *cs, const struct accum_config *cfg, struct supervisor *sup,
                 const char *events_path, char *err, size_t errlen)
{
    memset(cs, 0, sizeof *cs);
    cs->cfg = malloc(sizeof *cs->cfg);
    if (!cs->cfg) {
        snprintf(err, errlen, "command socket: out of memory");
        return -1;
    }
    *cs->cfg = *cfg;
    cs->coef[0] = cfg->ctl;
    cs->active = 0;
    cs->sup = sup;
    cs->events_path = events_path;
    cs->fd = -1;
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
            sup_note(sup, r->next_ns, SUPE_SET, cs->staged_param[i], cs->staged_value[i]);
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
    static struct accum_config scratch; /* the server thread's alone */
    scratch = *cs->cfg;
    char err[256];
    if (param_set(&scratch, name, value, err, sizeof err) != 0 ||
        config_finalize(&scratch, err, sizeof err) != 0) {
        add(out, len, "error: %s\n", err);
        return;
    }
    int idx = (int)(p - param_table);
    unsigned long tick = 0;
    int rc = stage(cs, &scratch, &idx, 1, &tick);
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
    static char lines[64][200];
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

void ctlsock_command(struct ctlsock *cs, const char *line, char *out, size_t len)
{
    pthread_mutex_lock(&cs->cmd_lock);
    command(cs, line, out, len);
    pthread_mutex_unlock(&cs->cmd_lock);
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
        const double lbf = 4.4482216152605, psi = 6894.757293168;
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

static void serve(struct ctlsock *cs, int c)
{
    char line[512];
    size_t n = 0;
    struct pollfd p = {c, POLLIN, 0};
    /* One second for the whole line, not per read: a client trickling a byte at a time must not
     * hold the server (and the other operators, and SIGHUP's reload) for minutes. */
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    while (n < sizeof line - 1) {
        clock_gettime(CLOCK_MONOTONIC, &t1);
        long left_ms =
            1000 - (long)((t1.tv_sec - t0.tv_sec) * 1000 + (t1.tv_nsec - t0.tv_nsec) / 1000000);
        if (left_ms <= 0 || poll(&p, 1, (int)left_ms) <= 0)
            break;
        ssize_t r = read(c, line + n, sizeof line - 1 - n);
        if (r <= 0)
            break;
        n += (size_t)r;
        if (memchr(line, '\n', n))
            break;
    }
    line[n] = '\0';
    char *nl = memchr(line, '\n', n);
    static char reply[16384];
    /* Only a whole line is a command: a line cut by its length, by a client that stopped
     * writing (1 s) or hung up mid-line could be a different one ("set pid.kp 0.00" of
     * "set pid.kp 0.003"). */
    if (nl && memchr(line, '\0', (size_t)(nl - line))) {
        /* a NUL would end the command early: "set pid.kp 0.00\0" "3" */
        snprintf(reply, sizeof reply, "error: a NUL byte in the command\n");
    } else if (nl) {
        *nl = '\0';
        ctlsock_command(cs, line, reply, sizeof reply);
    } else if (n == sizeof line - 1) {
        snprintf(reply, sizeof reply, "error: command longer than %zu characters\n",
                 sizeof line - 2);
    } else if (n > 0) {
        snprintf(reply, sizeof reply, "error: incomplete command (no newline): '%.60s'\n", line);
    } else {
        snprintf(reply, sizeof reply, "error: empty command\n");
    }
    size_t len = strlen(reply), off = 0;
    while (off < len) {
        /* not write(): a client gone before its answer would raise SIGPIPE in the controller */
        ssize_t w = send(c, reply + off, len - off, MSG_NOSIGNAL);
        if (w <= 0)
            break;
        off += (size_t)w;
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
    static struct accum_config next; /* the server thread's alone */
    /* All or nothing: the new configuration checked whole, then its live changes together. */
    char err[512];
    int n = config_finalize(fresh, err, sizeof err) == 0
                ? config_reload_merge(cs->cfg, fresh, &next, err, sizeof err)
                : -1;
    static int changed[CTLSOCK_STAGED_MAX];
    static char lines[8192]; /* each live change, reported once it is applied */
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
        add(lines, sizeof lines, "%s: %s %s -> %s\n", what, p->name, was, now);
        add(names, sizeof names, "%s%s", n_live ? ", " : " (", p->name);
        if (n_live < CTLSOCK_STAGED_MAX)
            changed[n_live++] = (int)i;
    }
    unsigned long tick = 0;
    int rc = n > 0 ? stage(cs, &next, changed, n_live, &tick) : 1;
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
    static struct accum_config fresh; /* the server thread's alone */
    if (cs->reload(&fresh) != 0) {
        add(out, len, "reload: the configuration did not load; nothing changed\n");
        return -1;
    }
    pthread_mutex_lock(&cs->cmd_lock);
    cs->reloads++;
    int n = apply_fresh(cs, &fresh, "reload", "at the next start", out, len);
    pthread_mutex_unlock(&cs->cmd_lock);
    return n;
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
    static char names[256][72];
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
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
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
    snprintf(path, sizeof path, "%s/%s.ini", cs->cfg->recipe_dir, name);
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
    static struct accum_config fresh; /* the server thread's alone */
    fresh = *cs->cfg;
    if (config_load_ini(&fresh, path, err, sizeof err) != 0) {
        add(out, len, "error: recipe %s: refused, nothing changed: %s\n", name, err);
        return;
    }
    char what[80];
    snprintf(what, sizeof what, "recipe %s", name);
    static char report[8192];
    report[0] = '\0';
    /* a recipe is no source of the configuration: a restart does not read it */
    int n = apply_fresh(cs, &fresh, what, "not set (a recipe sets live parameters only)", report,
                        sizeof report);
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
    while (!atomic_load(&cs->stop)) {
        if (atomic_exchange(&cs->reload_req, false)) {
            static char report[8192];
            ctlsock_reload(cs, report, sizeof report);
            fputs(report, stdout);
            fflush(stdout);
        }
        struct pollfd p = {cs->fd, POLLIN, 0};
        if (poll(&p, 1, 100) <= 0)
            continue;
        int c = accept(cs->fd, NULL, NULL);
        if (c < 0)
            continue;
        serve(cs, c);
        close(c);
    }
    return NULL;
}

int ctlsock_listen(struct ctlsock *cs, char *err, size_t errlen)
{
    const struct accum_config *cfg = cs->cfg;
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    if (strlen(cfg->sock_path) >= sizeof sa.sun_path) {
        snprintf(err, errlen, "sock.path %s: longer than %zu characters", cfg->sock_path,
                 sizeof sa.sun_path - 1);
        return -1;
    }
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", cfg->sock_path);
    snprintf(cs->path, sizeof cs->path, "%s", cfg->sock_path);
    cs->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (cs->fd < 0) {
        snprintf(err, errlen, "command socket: %s", strerror(errno));
        return -1;
    }
    unlink(sa.sun_path); /* a stale socket of an earlier run */
    if (bind(cs->fd, (struct sockaddr *)&sa, sizeof sa) != 0 || listen(cs->fd, 4) != 0) {
        snprintf(err, errlen, "sock.path %s: %s", sa.sun_path, strerror(errno));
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
        snprintf(err, errlen, "sock.path %s: %s", sa.sun_path, strerror(errno));
        goto fail;
    }
    int rc = pthread_create(&cs->thread, NULL, server, cs);
    if (rc != 0) {
        snprintf(err, errlen, "command socket thread: %s", strerror(rc));
        goto fail;
    }
    cs->running = true;
    return 0;
fail:
    close(cs->fd);
    cs->fd = -1;
    unlink(sa.sun_path);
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
        unlink(cs->path);
    }
    free(cs->cfg);
    cs->cfg = NULL;
}

int ctlsock_client(const char *path, const char *line)
{
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    if (strlen(path) >= sizeof sa.sun_path) {
        fprintf(stderr, "accumctl: --socket %s: longer than %zu characters\n", path,
                sizeof sa.sun_path - 1);
        return 2;
    }
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0 || connect(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        fprintf(stderr, "accumctl: --socket %s: %s (is accumctl run going?)\n", path,
                strerror(errno));
        if (fd >= 0)
            close(fd);
        return 2;
    }
    size_t len = strlen(line);
    if (write(fd, line, len) != (ssize_t)len || write(fd, "\n", 1) != 1) {
        fprintf(stderr, "accumctl: --socket %s: %s\n", path, strerror(errno));
        close(fd);
        return 2;
    }
    static char buf[16384];
    size_t n = 0;
    for (;;) {
        ssize_t r = read(fd, buf + n, sizeof buf - 1 - n);
        if (r <= 0)
            break;
        n += (size_t)r;
        if (n == sizeof buf - 1)
            break;
    }
    close(fd);
    buf[n] = '\0';
    fputs(buf, stdout);
    /* The last line says. */
    char *last = buf;
    for (char *p = buf; *p; p++)
        if (*p == '\n' && p[1])
            last = p + 1;
    return strncmp(last, "ok", 2) == 0 ? 0 : 1;
}
