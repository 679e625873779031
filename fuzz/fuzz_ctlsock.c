/* fuzz_ctlsock.c - the command socket's protocol: each line of the input is one command, as the
 * server takes it from a connection (at most 511 bytes, cut at the first newline). Every reply
 * ends with a line that starts "ok" or "error: "; a refused set leaves the server's config as it
 * was. Each input starts from the same configuration, supervisor and event log. */
#include "fuzz.h"

#include <pthread.h>
#include <stdatomic.h>
#include <string.h>
#include <unistd.h>

#include "ctlsock.h"

static struct accum_config base;
static struct supervisor sup;
static struct ctlsock cs;
static char events[64];

/* The loop's side: takes each staged change at once, so that a set does not wait for it. */
static void *loop_thread(void *arg)
{
    (void)arg;
    for (;;) {
        atomic_store(&cs.pending, false);
        usleep(50);
    }
    return NULL;
}

static void remove_events(void)
{
    unlink(events);
}

static void setup(void)
{
    char err[256];
    config_defaults(&base);
    FUZZ_CHECK(config_finalize(&base, err, sizeof err) == 0);
    snprintf(events, sizeof events, "/tmp/fuzz_ctlsock_events.XXXXXX");
    int fd = mkstemp(events);
    FUZZ_CHECK(fd >= 0);
    static const char lines[] = "0.000 accumctl sim: start\n"
                                "0.010 STATE STANDBY -> RUN\n"
                                "1.234 FAULT load_cell.stale (pressure-only)\n";
    FUZZ_CHECK(write(fd, lines, sizeof lines - 1) == (ssize_t)(sizeof lines - 1));
    close(fd);
    atexit(remove_events);
    sup_init(&sup, &base.sup, &base.ctl.model);
    FUZZ_CHECK(ctlsock_init(&cs, &base, &sup, events, err, sizeof err) == 0);
    pthread_t th;
    FUZZ_CHECK(pthread_create(&th, NULL, loop_thread, NULL) == 0);
    pthread_detach(th);
}

static bool last_line_ok(const char *reply)
{
    size_t n = strlen(reply);
    if (n == 0 || reply[n - 1] != '\n')
        return false;
    size_t start = n - 1;
    while (start > 0 && reply[start - 1] != '\n')
        start--;
    return !strncmp(reply + start, "ok", 2) || !strncmp(reply + start, "error: ", 7);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!cs.cfg)
        setup();
    *cs.cfg = base;
    sup_init(&sup, &base.sup, &base.ctl.model);
    static struct accum_config before;
    static char reply[16384];
    size_t pos = 0;
    for (int lines = 0; pos < size && lines < 16; lines++) {
        char line[512];
        size_t n = 0;
        while (pos < size && data[pos] != '\n' && n < sizeof line - 1)
            line[n++] = (char)data[pos++];
        line[n] = '\0'; /* a NUL in the input ends the line early, as in serve() */
        while (pos < size && data[pos] != '\n')
            pos++;
        pos++;
        before = *cs.cfg;
        ctlsock_command(&cs, line, reply, sizeof reply);
        FUZZ_CHECK(last_line_ok(reply));
        if (!strncmp(reply, "error: ", 7)) {
            FUZZ_CHECK(!memcmp(cs.cfg, &before, sizeof before));
        } else if (!strncmp(reply, "ok ", 3) && strncmp(line, "mode", 4) &&
                   strncmp(line, "ack", 3)) {
            /* a set changes its own parameter and no other */
            const char *name = reply + 3;
            size_t nlen = strcspn(name, " ");
            for (size_t i = 0; i < param_count; i++) {
                const struct param_def *p = &param_table[i];
                if (strlen(p->name) == nlen && !strncmp(p->name, name, nlen))
                    continue;
                char was[300], now[300];
                param_format(&before, p, was, sizeof was);
                param_format(cs.cfg, p, now, sizeof now);
                FUZZ_CHECK(!strcmp(was, now));
            }
        }
    }
    return 0;
}
