/* recorder.c - see recorder.h. */
#include "recorder.h"
#include "units.h"
#include "rt.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <unistd.h>

#include "ctl.h"
#include "fsutil.h"

/* The most rows a ring holds (320 MB, and as much again for the fault writer's copy). */
#define REC_MAX_ROWS 4000000ULL

int recorder_check(const struct recorder_cfg *cfg, double tick_s, char *err, size_t errlen)
{
    if (!(cfg->seconds_s > 0.0))
        return 0;
    double rows = (cfg->seconds_s + cfg->after_s) / tick_s + fmax(1.0 / tick_s, 16.0);
    if (!(rows <= (double)REC_MAX_ROWS)) {
        snprintf(
            err, errlen,
            "recorder.seconds %g s and recorder.after %g s at loop.period %g ms are %.0f rows: "
            "more than the recorder's %llu; lower recorder.seconds",
            cfg->seconds_s, cfg->after_s, tick_s * 1e3, rows, REC_MAX_ROWS);
        return -1;
    }
    return 0;
}

int recorder_init(struct recorder *r, const struct recorder_cfg *cfg, double tick_s,
                  const struct supervisor *sup, const char *events_path, char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    r->cfg = *cfg;
    r->tick_s = tick_s;
    r->sup = sup;
    atomic_init(&r->claim, 0);
    atomic_init(&r->head, 0);
    atomic_init(&r->armed, false);
    atomic_init(&r->stop, false);
    if (!(cfg->seconds_s > 0.0))
        return 0;
    if (recorder_check(cfg, tick_s, err, errlen) != 0)
        return -1;
    double keep = (cfg->seconds_s + cfg->after_s) / tick_s;
    double margin = fmax(1.0 / tick_s, 16.0);
    r->keep = (uint64_t)llround(keep);
    r->before = (uint64_t)llround(cfg->seconds_s / tick_s);
    if (r->before < 1)
        r->before = 1;
    r->after = (uint64_t)llround(cfg->after_s / tick_s);
    r->cap = r->keep + (uint64_t)llround(margin);
    size_t bytes = (size_t)r->cap * sizeof *r->ring;
    r->ring = aligned_alloc(64, (bytes + 63) / 64 * 64);
    r->snap = malloc((size_t)r->cap * sizeof *r->snap);
    if (!r->ring || !r->snap) {
        snprintf(err, errlen, "recorder: no memory for %llu rows (%zu MB)",
                 (unsigned long long)r->cap, 2 * bytes >> 20);
        free(r->ring);
        free(r->snap);
        r->ring = NULL;
        r->snap = NULL;
        return -1;
    }
    /* Every page touched now: the loop's first minute must not take the page faults. */
    memset((void *)r->ring, 0, bytes);
    memset(r->snap, 0, (size_t)r->cap * sizeof *r->snap);
    if (events_path && events_path[0])
        snprintf(r->events_path, sizeof r->events_path, "%s", events_path);
    /* An event log that is a device or a FIFO (/dev/null) has no folder for files. */
    struct stat st;
    bool log_is_file = r->events_path[0] &&
                       (stat(r->events_path, &st) != 0 ? errno == ENOENT : S_ISREG(st.st_mode));
    if (cfg->dir[0]) {
        snprintf(r->dir, sizeof r->dir, "%s", cfg->dir);
    } else if (log_is_file) {
        const char *slash = strrchr(r->events_path, '/');
        if (!slash)
            snprintf(r->dir, sizeof r->dir, ".");
        else if (slash == r->events_path)
            snprintf(r->dir, sizeof r->dir, "/");
        else
            snprintf(r->dir, sizeof r->dir, "%.*s", (int)(slash - r->events_path), r->events_path);
    }
    return 0;
}

static void *writer_thread(void *arg)
{
    struct recorder *r = arg;
    while (!atomic_load(&r->stop)) {
        recorder_poll(r, false);
        struct timespec ts = {0, 20000000L};
        nanosleep(&ts, NULL);
    }
    return NULL;
}

int recorder_start_thread(struct recorder *r, char *err, size_t errlen)
{
    if (!r->ring)
        return 0;
    /* An I/O thread like the others: ordinary, off the loop's CPU, whenever it starts. */
    int rc = rt_thread_create(&r->thread, "accum-recorder", writer_thread, r);
    if (rc != 0) {
        snprintf(err, errlen, "recorder thread: %s", strerror(rc));
        return -1;
    }
    r->threaded = true;
    return 0;
}

void recorder_close(struct recorder *r)
{
    if (r->threaded) {
        atomic_store(&r->stop, true);
        pthread_join(r->thread, NULL);
        r->threaded = false;
    }
    if (r->ring)
        recorder_poll(r, true);
    free(r->ring);
    free(r->snap);
    r->ring = NULL;
    r->snap = NULL;
}

static void row_common(struct rec_row *row, const struct runner_record *rec)
{
    row->v_p = (float)rec->in.v_p_mps;
    row->v_e = (float)rec->in.v_e_mps;
    row->v_e_ref = (float)rec->in.v_e_ref_mps;
    row->v_p_ref = (float)rec->in.v_p_ref_mps;
    row->pad2 = 0.0f;
    row->p_ref = (float)rec->out.p_ref_pa;
    row->spool_cmd = (float)rec->out.spool_cmd;
    row->t_meas = (float)rec->in.t_meas_n;
    row->fc_up = (float)rec->out.fc_up_est_n;
    row->fc_down = (float)rec->out.fc_down_est_n;
    row->p_meas = (float)rec->in.p_meas_pa;
    row->x_meas = (float)rec->x_c_meas_m;
    row->mode = (uint8_t)rec->out.mode;
    row->state = (int8_t)rec->sup_state;
    row->pad = 0;
    row->faults = 0;
}

void rec_row_loop(struct rec_row *row, const struct runner_record *rec, double t_s)
{
    row_common(row, rec);
    row->t_s = t_s;
    row->x_c = (float)rec->x_c_meas_m;
    row->v_c = (float)rec->out.v_hat_mps;
    row->p_c = (float)rec->in.p_meas_pa;
    row->t_true = NAN;
    row->t_avg = NAN;
    row->friction = NAN;
}

void rec_row_sim(struct rec_row *row, const struct runner_record *rec,
                 const struct hal_sim_truth *tr)
{
    row_common(row, rec);
    row->t_s = tr->time_s;
    row->v_e_ref = (float)tr->v_e_ref_mps;
    row->v_p_ref = (float)tr->v_p_ref_mps;
    row->x_c = (float)tr->x_c_m;
    row->v_c = (float)tr->v_c_mps;
    row->p_c = (float)tr->p_c_pa;
    row->t_true = (float)tr->t_loadcell_n;
    row->t_avg = (float)tr->t_avg_n;
    row->friction = (float)tr->friction_n;
}

void recorder_push(struct recorder *r, struct rec_row *row, uint64_t t_ns)
{
    if (!r->ring)
        return;
    uint32_t faults = 0;
    for (int f = 0; r->sup && f < SUPF_COUNT; f++)
        faults |= r->sup->latched[f] ? 1u << f : 0u;
    row->faults = faults;
    uint64_t h = atomic_load_explicit(&r->head, memory_order_relaxed);
    uint64_t w[REC_WORDS];
    memcpy(w, row, sizeof w);
    /* The slot's old row is gone from here: a reader that copied any of its words sees the
     * claim (the release fence orders it before them). */
    atomic_store_explicit(&r->claim, h + 1, memory_order_relaxed);
    atomic_thread_fence(memory_order_release);
    _Atomic uint64_t *slot = r->ring[h % r->cap];
    for (size_t i = 0; i < REC_WORDS; i++)
        atomic_store_explicit(&slot[i], w[i], memory_order_relaxed);
    atomic_store_explicit(&r->head, h + 1, memory_order_release);
    uint32_t raised = faults & ~r->faults_prev & ~(1u << SUPF_SHUTDOWN);
    r->faults_prev = faults;
    if (raised && !atomic_load_explicit(&r->armed, memory_order_acquire)) {
        r->fault_row = h;
        r->fault_code = __builtin_ctz(raised);
        r->fault_t_ns = t_ns;
        atomic_store_explicit(&r->armed, true, memory_order_release);
    }
}

uint64_t recorder_head(struct recorder *r)
{
    return atomic_load_explicit(&r->head, memory_order_acquire);
}

size_t recorder_copy(struct recorder *r, uint64_t from, uint64_t to, struct rec_row *out,
                     uint64_t *first)
{
    *first = to;
    if (!r->ring || to <= from)
        return 0;
    if (to - from > r->cap)
        from = to - r->cap;
    size_t n = (size_t)(to - from);
    for (size_t k = 0; k < n; k++) {
        _Atomic uint64_t *slot = r->ring[(from + k) % r->cap];
        uint64_t w[REC_WORDS];
        for (size_t i = 0; i < REC_WORDS; i++)
            w[i] = atomic_load_explicit(&slot[i], memory_order_relaxed);
        memcpy(&out[k], w, sizeof w);
    }
    atomic_thread_fence(memory_order_acquire);
    /* Slot of row i is overwritten by row i + cap, claimed as i + cap + 1: rows below
     * claim - cap may be torn. */
    uint64_t c = atomic_load_explicit(&r->claim, memory_order_relaxed);
    uint64_t ok_from = c > r->cap ? c - r->cap : 0;
    size_t drop = ok_from > from ? (size_t)(ok_from - from) : 0;
    if (drop >= n)
        return 0;
    if (drop)
        memmove(out, out + drop, (n - drop) * sizeof *out);
    *first = from + drop;
    return n - drop;
}

int rec_row_format(const struct rec_row *w, char *buf, size_t len)
{
    return snprintf(buf, len,
                    "%.4f,%.4f,%.4f,%.4f,%.5f,%.5f,%.3f,%.3f,%.6f,%.3f,%.3f,%.3f,%.2f,%s,%.1f,%.1f,"
                    "%.3f,%.4f,%.4f\n",
                    w->t_s, w->v_p / FTMIN, w->v_e / FTMIN, w->v_e_ref / FTMIN, w->x_c / INCH,
                    w->v_c / INCH, w->p_c / PSI, w->p_ref / PSI, (double)w->spool_cmd,
                    w->t_meas / LBF, w->t_true / LBF, w->t_avg / LBF, w->friction / LBF,
                    ctl_mode_name(w->mode), w->fc_up / LBF, w->fc_down / LBF, w->p_meas / PSI,
                    w->x_meas / INCH, w->v_p_ref / FTMIN);
}

/* A line of the recorder's in the event log, as the log's own are: "<UTC time> <loop time s>
 * <event>". One write(2) with O_APPEND: the logger's own lines, written the same way from its
 * thread, are never cut into. */
static void event_line(struct recorder *r, double loop_s, const char *text)
{
    if (!r->events_path[0])
        return;
    char line[16640], stamp[32];
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    struct tm tm;
    gmtime_r(&ts.tv_sec, &tm);
    strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &tm);
    int n = snprintf(line, sizeof line, "%s.%03ldZ %.3f RECORDER %s\n", stamp, ts.tv_nsec / 1000000,
                     loop_s, text);
    if (n <= 0)
        return;
    if ((size_t)n >= sizeof line)
        n = (int)sizeof line - 1;
    int fd = open(r->events_path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
    if (fd < 0)
        return;
    ssize_t w;
    do
        w = write(fd, line, (size_t)n);
    while (w < 0 && errno == EINTR);
    close(fd);
}

/* The rows to a file of its own in r->dir, never over another: written whole to a temporary,
 * synced, then linked to the first free name (fault-STAMP-NAME.csv, then -2, -3 ...). Returns
 * 0 with the name in path, or -1 with err. */
static int write_fault_file(struct recorder *r, const struct rec_row *rows, size_t n,
                            const char *stamp, const char *name, char *path, size_t pathlen,
                            char *err, size_t errlen)
{
    char why[4400];
    if (mkdir_p(r->dir, why, sizeof why) != 0) {
        snprintf(err, errlen, "recorder.dir %s", why);
        return -1;
    }
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s/.fault-XXXXXX", r->dir);
    int fd = mkstemp(tmp);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot write: %s", r->dir, strerror(errno));
        return -1;
    }
    fcntl(fd, F_SETFD, FD_CLOEXEC);
    fchmod(fd, 0640);
    FILE *f = fdopen(fd, "w");
    if (!f) {
        snprintf(err, errlen, "%s: %s", tmp, strerror(errno));
        close(fd);
        unlink(tmp);
        return -1;
    }
    fputs(RECORDER_CSV_HEADER, f);
    char line[512];
    for (size_t i = 0; i < n; i++) {
        rec_row_format(&rows[i], line, sizeof line);
        fputs(line, f);
    }
    int e = 0;
    errno = 0;
    if (fflush(f) != 0 || ferror(f))
        e = errno ? errno : EIO;
    if (!e && fsync(fd) != 0 && errno != EINVAL)
        e = errno;
    if (fclose(f) != 0 && !e)
        e = errno;
    if (e) {
        snprintf(err, errlen, "%s: write failed: %s", tmp, strerror(e));
        unlink(tmp);
        return -1;
    }
    for (int k = 1; k < 1000; k++) {
        char suffix[16] = "";
        if (k > 1)
            snprintf(suffix, sizeof suffix, "-%d", k);
        snprintf(path, pathlen, "%s/fault-%s-%s%s.csv", r->dir, stamp, name, suffix);
        if (link(tmp, path) == 0) {
            unlink(tmp);
            return 0;
        }
        if (errno != EEXIST) {
            snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
            unlink(tmp);
            return -1;
        }
    }
    snprintf(err, errlen, "%s: 999 fault files of that second and fault already", path);
    unlink(tmp);
    return -1;
}

int recorder_poll(struct recorder *r, bool final)
{
    if (!r->ring || !atomic_load_explicit(&r->armed, memory_order_acquire))
        return 0;
    uint64_t fr = r->fault_row;
    if (!r->have_noticed || r->noticed_row != fr) {
        r->noticed_row = fr;
        r->noticed_wall = time(NULL);
        r->have_noticed = true;
    }
    uint64_t head = recorder_head(r);
    uint64_t want = fr + 1 + r->after;
    if (head < want && !final)
        return 0;
    int wrote = 0;
    if (r->dir[0]) {
        uint64_t to = head < want ? head : want;
        uint64_t from = fr + 1 > r->before ? fr + 1 - r->before : 0;
        uint64_t first;
        size_t n = recorder_copy(r, from, to, r->snap, &first);
        char stamp[32], text[16384], err[9000];
        struct tm tm;
        gmtime_r(&r->noticed_wall, &tm);
        strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &tm);
        const char *name = sup_fault_name(r->fault_code);
        double loop_s = (double)r->fault_t_ns * 1e-9;
        if (n > 0 && write_fault_file(r, r->snap, n, stamp, name, r->last_file, sizeof r->last_file,
                                      err, sizeof err) == 0) {
            r->files++;
            wrote = 1;
            snprintf(text, sizeof text,
                     "%s: %zu rows, %.3f .. %.3f s, %.3f s before the fault %s and %.3f s after",
                     r->last_file, n, r->snap[0].t_s, r->snap[n - 1].t_s,
                     ((double)(fr + 1) - (double)first) * r->tick_s, name,
                     ((double)(first + n) - (double)(fr + 1)) * r->tick_s);
        } else {
            r->write_errors++;
            if (n == 0)
                snprintf(err, sizeof err, "no rows kept (the writer fell behind the loop)");
            snprintf(r->last_err, sizeof r->last_err, "%s", err);
            snprintf(text, sizeof text, "the fault %s's file was not written: %s", name, err);
        }
        event_line(r, loop_s, text);
    }
    atomic_store_explicit(&r->armed, false, memory_order_release);
    return wrote;
}

/* All of buf to the client; -1 if it is gone or stalled (the socket's send timeout). */
static int send_all(int fd, const char *buf, size_t len)
{
    while (len > 0) {
        ssize_t w = send(fd, buf, len, MSG_NOSIGNAL);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return -1;
        buf += w;
        len -= (size_t)w;
    }
    return 0;
}

static void reply(int fd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void reply(int fd, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n > 0)
        send_all(fd, buf, (size_t)n < sizeof buf ? (size_t)n : sizeof buf - 1);
}

int recorder_serve(void *user, const char *line, int fd)
{
    struct recorder *r = user;
    const char *p = line;
    while (isspace((unsigned char)*p))
        p++;
    if (strncmp(p, "record", 6) != 0 || (p[6] && !isspace((unsigned char)p[6])))
        return 0;
    p += 6;
    while (isspace((unsigned char)*p))
        p++;
    char arg[64] = "";
    size_t k = strcspn(p, " \t\r\n");
    if (k >= sizeof arg) {
        reply(fd, "error: record: argument longer than %zu characters\n", sizeof arg - 1);
        return 1;
    }
    memcpy(arg, p, k);
    arg[k] = '\0';
    p += k;
    while (isspace((unsigned char)*p))
        p++;
    if (*p) {
        reply(fd, "error: record: unexpected '%.60s' (record takes 1 argument, SECONDS)\n", p);
        return 1;
    }
    /* A stalled client must not hold the server (and the other operators) for long. */
    struct timeval tv = {5, 0};
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    if (!r->ring) {
        reply(fd, "error: the recorder is off (recorder.seconds = 0)\n");
        return 1;
    }
    double kept_s = (double)r->keep * r->tick_s;
    uint64_t n = r->keep;
    if (arg[0]) {
        char *end;
        errno = 0;
        double s = strtod(arg, &end);
        bool plain = strspn(arg, "0123456789.eE+-") == strlen(arg);
        if (end == arg || *end || errno || !plain || !(s >= 0.0)) {
            reply(fd, "error: record %s: SECONDS must be a number, 0 or more\n", arg);
            return 1;
        }
        if (s > kept_s + 0.5 * r->tick_s) {
            reply(fd,
                  "error: record %s: more than the recorder keeps, %g s (recorder.seconds + "
                  "recorder.after)\n",
                  arg, kept_s);
            return 1;
        }
        n = s == 0.0 ? 1 : (uint64_t)llround(s / r->tick_s);
        if (n < 1)
            n = 1;
    }
    uint64_t to = recorder_head(r);
    uint64_t from = to > n ? to - n : 0;
    if (send_all(fd, RECORDER_CSV_HEADER, strlen(RECORDER_CSV_HEADER)) != 0)
        return 1;
    enum { CHUNK = 256 };
    struct rec_row rows[CHUNK];
    static char buf[CHUNK * 200]; /* the server thread's alone */
    double t0 = NAN, t1 = NAN;
    uint64_t sent = 0;
    for (uint64_t a = from; a < to; a += CHUNK) {
        uint64_t b = to - a > CHUNK ? a + CHUNK : to, first;
        size_t got = recorder_copy(r, a, b, rows, &first);
        if (got != b - a) {
            reply(fd, "error: record: the loop overwrote rows before they were sent (a client "
                      "reading too slowly, or a lock-step sim outrunning the stream); nothing "
                      "complete\n");
            return 1;
        }
        size_t len = 0;
        for (size_t i = 0; i < got; i++) {
            int m = rec_row_format(&rows[i], buf + len, sizeof buf - len);
            if (m > 0 && (size_t)m < sizeof buf - len)
                len += (size_t)m;
        }
        if (send_all(fd, buf, len) != 0)
            return 1;
        if (sent == 0)
            t0 = rows[0].t_s;
        t1 = rows[got - 1].t_s;
        sent += got;
    }
    reply(fd, "ok %llu rows, %.4f .. %.4f s, every %g ms\n", (unsigned long long)sent, t0, t1,
          r->tick_s * 1e3);
    return 1;
}
