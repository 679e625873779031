/* eventlog.h - the supervisor's events to an append-only file. Each event is one line,
 * "<wall time UTC> <loop time s> <event>", written with write(2) as soon as it is drained (so a
 * killed process loses nothing the kernel has been given), and the file is fdatasync'ed after
 * every FAULT line. The drain runs in the logger's own thread (live runs) or between ticks (sim
 * runs), never in the loop's cycle. */
#ifndef EVENTLOG_H
#define EVENTLOG_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>

#include "supervisor.h"

struct eventlog {
    int fd;
    struct supervisor *sup;
    unsigned long lines, faults, write_errors;
    pthread_t thread;
    bool threaded;
    atomic_bool stop;
};

/* Opens (creates, mode 0640) or appends to path. 0, or -1 with err naming the file. */
int eventlog_open(struct eventlog *l, const char *path, struct supervisor *s, char *err,
                  size_t errlen);
/* Writes every pending event; returns how many. */
int eventlog_drain(struct eventlog *l);
/* A line of the program's own (start, stop), with the wall time. */
void eventlog_note(struct eventlog *l, const char *text);
/* Drains from a thread of its own every 5 ms until eventlog_close. */
int eventlog_start_thread(struct eventlog *l, char *err, size_t errlen);
/* Stops the thread, drains what is left, writes last_note (if not NULL), closes. */
void eventlog_close(struct eventlog *l, const char *last_note);

#endif
