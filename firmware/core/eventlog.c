/* eventlog.c - see eventlog.h. */
#include "eventlog.h"

#include "params.h"
#include "rt.h"
#include "unit_parse.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <syslog.h>
#include <time.h>
#include <unistd.h>
#ifdef ACCUM_HAVE_SYSTEMD
#include <systemd/sd-journal.h>
#endif

static void failed(struct eventlog *l, int e)
{
    l->write_errors++;
    if (!l->first_errno)
        l->first_errno = e;
}

/* A FAULT line is on the disk before the next one is written. EINVAL: a file that cannot be
 * synced (/dev/null, a pipe), nothing to sync. */
static void sync_log(struct eventlog *l)
{
    if (fdatasync(l->fd) != 0 && errno != EINVAL)
        failed(l, errno);
}

static void put(struct eventlog *l, const char *text, bool sync)
{
    char line[320], stamp[32];
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    struct tm tm;
    gmtime_r(&ts.tv_sec, &tm);
    strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &tm);
    int n = snprintf(line, sizeof line, "%s.%03ldZ %s\n", stamp, ts.tv_nsec / 1000000, text);
    if (n < 0)
        return;
    if ((size_t)n >= sizeof line)
        n = sizeof line - 1;
    const char *p = line;
    while (n > 0) {
        ssize_t w = write(l->fd, p, (size_t)n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            failed(l, w < 0 ? errno : EIO);
            return;
        }
        p += w;
        n -= (int)w;
    }
    l->lines++;
    if (sync)
        sync_log(l);
}

int eventlog_open(struct eventlog *l, const char *path, struct supervisor *s, char *err,
                  size_t errlen)
{
    memset(l, 0, sizeof *l);
    l->sup = s;
    atomic_init(&l->stop, false);
    l->path = path;
    l->fd = open(path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
    if (l->fd < 0) {
        snprintf(err, errlen, "event log %s: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

/* The display unit of a parameter, by name ("" if there is none such). */
static const char *param_unit(const char *name)
{
    const struct param_def *p = param_find(name);
    return p && p->unit ? p->unit : "";
}

bool eventlog_fault_value(int fault, double si, char *num, size_t len, const char **unit)
{
    const struct quantity *q;
    const char *u;
    switch (fault) {
    case SUPF_LOAD_CELL_STALE:
    case SUPF_PRESSURE_STALE:
        q = &Q_TIME, u = "ms";
        break;
    case SUPF_LOAD_CELL_NAN:
    case SUPF_LOAD_CELL_RANGE:
    case SUPF_LOAD_CELL_RATE:
    case SUPF_LOAD_CELL_FROZEN:
        q = &Q_FORCE, u = param_unit("sup.load_cell.min");
        break;
    case SUPF_PRESSURE_NAN:
    case SUPF_PRESSURE_RANGE:
    case SUPF_PRESSURE_RATE:
    case SUPF_PRESSURE_FROZEN:
        q = &Q_PRESSURE, u = param_unit("sup.pressure.min");
        break;
    default: /* valve, overrun, shutdown: no reading */
        return false;
    }
    if (!isfinite(si)) {
        /* a NaN fault's reading is what it is; elsewhere not a value */
        if (fault != SUPF_LOAD_CELL_NAN && fault != SUPF_PRESSURE_NAN)
            return false;
        snprintf(num, len, "%g", si);
        *unit = "";
        return true;
    }
    double scale = unit_scale(q, u);
    if (scale == 0.0)
        scale = 1.0, u = q->units[0].sym; /* not one of its units: SI */
    double v = si / scale;
    /* four figures, but no exponent for a large reading: 938.8 psi, 22481 lbf */
    if (fabs(v) >= 1e4 && fabs(v) < 1e12)
        snprintf(num, len, "%.0f", v);
    else
        snprintf(num, len, "%.4g", v);
    *unit = u;
    return true;
}

void eventlog_describe(const struct sup_event *e, struct eventlog_fields *f)
{
    memset(f, 0, sizeof *f);
    f->unit = "";
    f->priority = LOG_INFO;
    double t = (double)e->t_ns * 1e-9;
    snprintf(f->source, sizeof f->source, "%s", e->source);
    switch (e->kind) {
    case SUPE_RAISE: {
        f->event = "FAULT";
        f->priority = LOG_ERR;
        snprintf(f->code, sizeof f->code, "%s", sup_fault_name(e->code));
        int k = snprintf(f->text, sizeof f->text, "%.3f FAULT %s", t, f->code);
        if (eventlog_fault_value(e->code, e->value, f->value, sizeof f->value, &f->unit))
            k += snprintf(f->text + k, sizeof f->text - (size_t)k, " (value %s%s%s)", f->value,
                          f->unit[0] ? " " : "", f->unit);
        snprintf(f->text + k, sizeof f->text - (size_t)k, " -> %s", sup_reaction_name(e->reaction));
        return;
    }
    case SUPE_CLEAR:
        f->event = "CLEAR";
        snprintf(f->code, sizeof f->code, "%s", sup_fault_name(e->code));
        break;
    case SUPE_STATE:
        f->event = "STATE";
        f->priority = LOG_NOTICE;
        snprintf(f->code, sizeof f->code, "%s", sup_state_name(e->code));
        break;
    case SUPE_ACK:
        f->event = "ACK";
        break;
    case SUPE_MODE:
        f->event = "MODE";
        snprintf(f->code, sizeof f->code, "%s", e->code ? "run" : "standby");
        break;
    case SUPE_SET:
        f->event = "SET";
        if (e->code >= 0 && (size_t)e->code < param_count) {
            /* The parameter by name, in its display unit. */
            const struct param_def *p = &param_table[e->code];
            snprintf(f->code, sizeof f->code, "%s", p->name);
            if (p->type == PT_REAL) {
                snprintf(f->value, sizeof f->value, "%.6g", e->value / unit_scale(p->q, p->unit));
                f->unit = p->unit;
            } else if (p->type == PT_ENUM) {
                snprintf(f->value, sizeof f->value, "%s", p->enum_names[(int)e->value]);
            } else if (p->type == PT_BOOL) {
                snprintf(f->value, sizeof f->value, "%s", e->value != 0.0 ? "on" : "off");
            } else {
                snprintf(f->value, sizeof f->value, "%g", e->value);
            }
            snprintf(f->text, sizeof f->text, "%.3f SET %s = %s%s%s (%s)", t, p->name, f->value,
                     f->unit[0] ? " " : "", f->unit, f->source[0] ? f->source : "operator");
            return;
        }
        snprintf(f->value, sizeof f->value, "%g", e->value);
        break;
    default:
        f->event = "?";
        break;
    }
    sup_event_format(e, f->text, sizeof f->text);
}

int eventlog_journal_fields(const struct eventlog_fields *f,
                            char out[EVENTLOG_JOURNAL_FIELDS][EVENTLOG_FIELD_MAX])
{
    int n = 0;
    snprintf(out[n++], EVENTLOG_FIELD_MAX, "MESSAGE=%s", f->text);
    snprintf(out[n++], EVENTLOG_FIELD_MAX, "PRIORITY=%d", f->priority);
    snprintf(out[n++], EVENTLOG_FIELD_MAX, "SYSLOG_IDENTIFIER=accumctl");
    snprintf(out[n++], EVENTLOG_FIELD_MAX, "ACCUM_EVENT=%s", f->event ? f->event : "?");
    if (f->code[0])
        snprintf(out[n++], EVENTLOG_FIELD_MAX, "ACCUM_CODE=%s", f->code);
    if (f->value[0])
        snprintf(out[n++], EVENTLOG_FIELD_MAX, "ACCUM_VALUE=%s", f->value);
    if (f->unit && f->unit[0])
        snprintf(out[n++], EVENTLOG_FIELD_MAX, "ACCUM_UNIT=%s", f->unit);
    if (f->source[0])
        snprintf(out[n++], EVENTLOG_FIELD_MAX, "ACCUM_SOURCE=%s", f->source);
    return n;
}

bool eventlog_journal_wanted(int mode, const char *socket_path)
{
    if (mode == EVENTLOG_JOURNAL_ON)
        return true;
    if (mode != EVENTLOG_JOURNAL_AUTO)
        return false;
    struct stat st;
    return stat(socket_path, &st) == 0 && S_ISSOCK(st.st_mode);
}

void eventlog_set_journal(struct eventlog *l, int mode)
{
#ifdef ACCUM_HAVE_SYSTEMD
    l->journal = eventlog_journal_wanted(mode, EVENTLOG_JOURNAL_SOCKET);
#else
    (void)mode;
    l->journal = false;
#endif
}

/* One event to the journal (the logger's thread, never the loop's). */
static void journal(struct eventlog *l, const struct eventlog_fields *f)
{
    if (!l->journal)
        return;
#ifdef ACCUM_HAVE_SYSTEMD
    char fields[EVENTLOG_JOURNAL_FIELDS][EVENTLOG_FIELD_MAX];
    struct iovec iov[EVENTLOG_JOURNAL_FIELDS];
    int n = eventlog_journal_fields(f, fields);
    for (int i = 0; i < n; i++)
        iov[i] = (struct iovec){fields[i], strlen(fields[i])};
    if (sd_journal_sendv(iov, n) < 0)
        l->journal_errors++; /* the file log is the record; the journal a copy */
#else
    (void)f;
#endif
}

int eventlog_drain(struct eventlog *l)
{
    struct sup_event e;
    int n = 0;
    struct eventlog_fields f;
    while (sup_next_event(l->sup, &e)) {
        eventlog_describe(&e, &f);
        bool fault = e.kind == SUPE_RAISE || (e.kind == SUPE_STATE && e.code == SUP_FAULT);
        if (e.kind == SUPE_RAISE)
            l->faults++;
        put(l, f.text, fault);
        journal(l, &f);
        n++;
    }
    unsigned long lost = atomic_exchange(&l->sup->ev_lost, 0);
    if (lost) {
        memset(&f, 0, sizeof f);
        f.event = "LOST";
        f.unit = "";
        f.priority = LOG_WARNING;
        snprintf(f.value, sizeof f.value, "%lu", lost);
        snprintf(f.text, sizeof f.text, "%lu events lost (the ring was full)", lost);
        put(l, f.text, true);
        journal(l, &f);
    }
    return n;
}

void eventlog_note(struct eventlog *l, const char *text)
{
    put(l, text, true);
    struct eventlog_fields f = {.event = "NOTE", .unit = "", .priority = LOG_INFO};
    snprintf(f.text, sizeof f.text, "%s", text);
    journal(l, &f);
}

static void *logger(void *arg)
{
    struct eventlog *l = arg;
    while (!atomic_load(&l->stop)) {
        eventlog_drain(l);
        struct timespec ts = {0, 5000000};
        nanosleep(&ts, NULL);
    }
    return NULL;
}

int eventlog_start_thread(struct eventlog *l, char *err, size_t errlen)
{
    int rc = rt_thread_create(&l->thread, "accum-log", logger, l);
    if (rc != 0) {
        snprintf(err, errlen, "event log thread: %s", strerror(rc));
        return -1;
    }
    l->threaded = true;
    return 0;
}

void eventlog_close(struct eventlog *l, const char *last_note)
{
    if (l->threaded) {
        atomic_store(&l->stop, true);
        pthread_join(l->thread, NULL);
        l->threaded = false;
    }
    if (l->fd >= 0) {
        eventlog_drain(l);
        if (last_note)
            put(l, last_note, false);
        sync_log(l);
        if (close(l->fd) != 0)
            failed(l, errno);
        l->fd = -1;
    }
}

int eventlog_error(const struct eventlog *l, char *err, size_t errlen)
{
    if (!l->first_errno)
        return 0;
    snprintf(err, errlen, "event log %s: %s (%lu write%s failed)", l->path,
             strerror(l->first_errno), l->write_errors, l->write_errors == 1 ? "" : "s");
    return -1;
}
