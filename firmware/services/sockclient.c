/* sockclient.c - see sockclient.h. */
#include "sockclient.h"
#include "ctlsock.h"
#include "hal_clock.h"

#include <errno.h>
#include <poll.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#define NEVER UINT64_MAX

/* Ends the request: its kind and its message. Returns the request's return value. */
static int fail(struct sockclient_reply *r, enum sockclient_end end, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int fail(struct sockclient_reply *r, enum sockclient_end end, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err, sizeof r->err, fmt, ap);
    va_end(ap);
    r->end = end;
    r->rest = r->buf + r->off;
    return 2;
}

/* The time after now that idle_s allows (NEVER without it). */
static uint64_t idle_end(const struct sockclient_req *q, uint64_t now)
{
    return q->idle_s > 0 ? now + (uint64_t)(q->idle_s * 1e9) : NEVER;
}

/* poll's wait until the nearer of end and the idle limit: -1 for ever. */
static int wait_ms(const struct sockclient_req *q, uint64_t end, uint64_t now)
{
    uint64_t until = idle_end(q, now);
    if (end < until)
        until = end;
    if (until == NEVER)
        return -1;
    uint64_t ms = until > now ? (until - now) / 1000000ULL + 1 : 0;
    return ms > INT32_MAX ? INT32_MAX : (int)ms;
}

/* Connected to the socket at q->path, non-blocking; -1 with r ended. A full backlog (EAGAIN: a
 * Unix socket's connect does not wait when non-blocking) is asked again until conn_end. */
static int connect_to(const struct sockclient_req *q, struct sockclient_reply *r, uint64_t end,
                      uint64_t conn_end)
{
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", q->path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd < 0) {
        fail(r, SOCKCLIENT_FAILED, "--socket %s: %s", q->path, strerror(errno));
        return -1;
    }
    while (connect(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        int e = errno;
        if (e == EINTR)
            continue;
        if (e == EAGAIN && hal_mono_ns() < conn_end) {
            struct timespec ts = {0, 10000000L};
            nanosleep(&ts, NULL);
            continue;
        }
        if (e == EAGAIN)
            fail(r, SOCKCLIENT_BUSY,
                 "--socket %s: the server took no connection within %g s (busy or hung%s%s)",
                 q->path, conn_end == end ? q->deadline_s : q->idle_s, q->hint ? "; " : "",
                 q->hint ? q->hint : "");
        else
            fail(r, SOCKCLIENT_NO_SERVER, "--socket %s: %s", q->path, strerror(e));
        close(fd);
        return -1;
    }
    return fd;
}

/* The reply ended before its last line: closed (e 0), or a failure, errno e. */
static int ended(const struct sockclient_req *q, struct sockclient_reply *r, int e)
{
    return fail(r, SOCKCLIENT_ENDED, "--socket %s: the reply ended before its last line%s%s",
                q->path, e ? ": " : "", e ? strerror(e) : "");
}

/* A wait that ran out: the deadline's (SLOW) or the idle time's (ENDED, as a read that timed
 * out). */
static int ran_out(const struct sockclient_req *q, struct sockclient_reply *r, uint64_t end,
                   bool any)
{
    if (hal_mono_ns() < end)
        return ended(q, r, EAGAIN);
    return fail(r, SOCKCLIENT_SLOW, "--socket %s: %s within %g s%s%s%s", q->path,
                any ? "the answer did not end" : "no answer", q->deadline_s, q->hint ? " (" : "",
                q->hint ? q->hint : "", q->hint ? ")" : "");
}

/* Waits until fd is ready for events (POLLOUT, POLLIN), within the limits: 1 (or a poll that
 * failed: the call after it says why), 0 to ask again (a signal), -1 with r ended. any: whether
 * any of the answer came. */
static int await(const struct sockclient_req *q, struct sockclient_reply *r, int fd, short events,
                 uint64_t end, bool any)
{
    uint64_t now = hal_mono_ns();
    struct pollfd p = {fd, events, 0};
    int k = now < end ? poll(&p, 1, wait_ms(q, end, now)) : 0;
    if (k < 0 && errno == EINTR)
        return 0;
    if (k == 0) {
        ran_out(q, r, end, any);
        return -1;
    }
    return 1;
}

/* Sends the line and its newline. 0, or r's return value. */
static int send_line(const struct sockclient_req *q, struct sockclient_reply *r, int fd,
                     uint64_t end)
{
    char msg[CTLSOCK_LINE_MAX + 2];
    size_t len = strlen(q->line);
    if (len > CTLSOCK_LINE_MAX)
        return fail(r, SOCKCLIENT_FAILED, "--socket %s: the command is longer than %d characters",
                    q->path, CTLSOCK_LINE_MAX);
    memcpy(msg, q->line, len);
    msg[len++] = '\n';
    size_t off = 0;
    while (off < len) {
        int k = await(q, r, fd, POLLOUT, end, false);
        if (k < 0)
            return 2;
        if (k == 0)
            continue;
        ssize_t w = send(fd, msg + off, len - off, MSG_NOSIGNAL);
        if (w < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (w < 0)
            return fail(r, SOCKCLIENT_FAILED, "--socket %s: %s", q->path, strerror(errno));
        off += (size_t)w;
    }
    return 0;
}

/* The next whole line in r->buf, its newline dropped; NULL if there is none yet (what is left
 * moved to the buffer's start). */
static char *take_line(struct sockclient_reply *r)
{
    char *s = r->buf + r->off;
    char *nl = memchr(s, '\n', r->n - r->off);
    if (nl) {
        *nl = '\0';
        r->off = (size_t)(nl - r->buf) + 1;
        return s;
    }
    memmove(r->buf, s, r->n - r->off);
    r->n -= r->off;
    r->off = 0;
    r->buf[r->n] = '\0';
    return NULL;
}

/* Reads the reply, each line to the sink, up to its last line. */
static int read_reply(const struct sockclient_req *q, struct sockclient_reply *r, int fd,
                      uint64_t end)
{
    bool eof = false, any = false;
    for (;;) {
        char *s = take_line(r);
        if (s) {
            if (!strncmp(s, "ok", 2) && (s[2] == '\0' || s[2] == ' ')) {
                r->end = SOCKCLIENT_OK;
                r->last = s;
                return 0;
            }
            if (!strncmp(s, "error:", 6)) {
                r->end = SOCKCLIENT_REFUSED;
                r->last = s;
                return 1;
            }
            if (q->sink && q->sink(q->user, s) != 0) {
                fail(r, SOCKCLIENT_SINK, "%s", "the output failed");
                return 1;
            }
            continue;
        }
        if (eof)
            return ended(q, r, 0);
        if (r->n == sizeof r->buf - 1)
            return ended(q, r, EMSGSIZE);
        int k = await(q, r, fd, POLLIN, end, any);
        if (k < 0)
            return 2;
        if (k == 0)
            continue;
        ssize_t got = recv(fd, r->buf + r->n, sizeof r->buf - 1 - r->n, 0);
        if (got < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (got < 0)
            return ended(q, r, errno);
        eof = got == 0;
        any = any || got > 0;
        r->n += (size_t)got;
        r->buf[r->n] = '\0';
    }
}

int sockclient_request(const struct sockclient_req *q, struct sockclient_reply *r)
{
    r->last = NULL;
    r->err[0] = '\0';
    r->n = r->off = 0;
    r->buf[0] = '\0';
    if (ctlsock_path_fits("--socket", q->path, r->err, sizeof r->err) != 0) {
        r->end = SOCKCLIENT_FAILED;
        r->rest = r->buf;
        return 2;
    }
    uint64_t t0 = hal_mono_ns();
    uint64_t end = q->deadline_s > 0 ? t0 + (uint64_t)(q->deadline_s * 1e9) : NEVER;
    uint64_t conn_end = idle_end(q, t0);
    if (end <= conn_end)
        conn_end = end;
    int fd = connect_to(q, r, end, conn_end);
    if (fd < 0)
        return 2;
    int rc = send_line(q, r, fd, end);
    if (rc == 0)
        rc = read_reply(q, r, fd, end);
    close(fd);
    return rc;
}
