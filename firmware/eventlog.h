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
    const char *path;
    struct supervisor *sup;
    unsigned long lines, faults, write_errors;
    int first_errno; /* the first write's, sync's or close's failure; 0 */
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
/* Stops the thread, drains what is left, writes last_note (if not NULL), syncs, closes. */
void eventlog_close(struct eventlog *l, const char *last_note);
/* The log is where the faults are kept: 0 while every line has been written (and synced, and
 * the file closed), else -1 with ERR "event log PATH: <first reason> (N writes failed)". A
 * failing line is counted and the run goes on (the loop is not stopped for its log); the
 * caller asks after the start note (and refuses to start) and after eventlog_close. */
int eventlog_error(const struct eventlog *l, char *err, size_t errlen);

#endif
