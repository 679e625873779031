/* eventlog.c - see eventlog.h. */
#include "eventlog.h"

#include "params.h"
#include "rt.h"
#include "units.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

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
    char line[256], stamp[32];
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

int eventlog_drain(struct eventlog *l)
{
    struct sup_event e;
    int n = 0;
    while (sup_next_event(l->sup, &e)) {
        char text[160];
        sup_event_format(&e, text, sizeof text);
        if (e.kind == SUPE_SET && e.code >= 0 && (size_t)e.code < param_count) {
            /* The parameter by name, in its display unit. */
            const struct param_def *p = &param_table[e.code];
            char val[64];
            if (p->type == PT_REAL)
                snprintf(val, sizeof val, "%.6g %s", e.value / unit_scale(p->q, p->unit), p->unit);
            else if (p->type == PT_ENUM)
                snprintf(val, sizeof val, "%s", p->enum_names[(int)e.value]);
            else if (p->type == PT_BOOL)
                snprintf(val, sizeof val, "%s", e.value != 0.0 ? "on" : "off");
            else
                snprintf(val, sizeof val, "%g", e.value);
            snprintf(text, sizeof text, "%.3f SET %s = %s (operator)", (double)e.t_ns * 1e-9,
                     p->name, val);
        }
        bool fault = e.kind == SUPE_RAISE || (e.kind == SUPE_STATE && e.code == SUP_FAULT);
        if (e.kind == SUPE_RAISE) {
            size_t k = strlen(text);
            snprintf(text + k, sizeof text - k, " -> %s", sup_reaction_name(e.reaction));
            l->faults++;
        }
        put(l, text, fault);
        n++;
    }
    unsigned long lost = atomic_exchange(&l->sup->ev_lost, 0);
    if (lost) {
        char text[80];
        snprintf(text, sizeof text, "%lu events lost (the ring was full)", lost);
        put(l, text, true);
    }
    return n;
}

void eventlog_note(struct eventlog *l, const char *text)
{
    put(l, text, true);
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
