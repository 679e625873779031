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

/* events.journal: each event also to the systemd journal (sd-journal), the file log kept.
 * auto: when the journal's socket is there. */
enum eventlog_journal { EVENTLOG_JOURNAL_AUTO, EVENTLOG_JOURNAL_ON, EVENTLOG_JOURNAL_OFF };
#define EVENTLOG_JOURNAL_SOCKET "/run/systemd/journal/socket"

/* One event as an operator reads it: its kind, what it names, its value in the display unit of
 * its parameter or signal, the source of a change, its journal priority and its log text. */
struct eventlog_fields {
    const char *event; /* "FAULT", "CLEAR", "STATE", "ACK", "MODE", "SET", "LOST", "NOTE" */
    char code[64];     /* "pressure.stale", "RUN", "pid.kp"; "" none */
    char value[64];    /* "938.8", "hold", "on"; "" none */
    const char *unit;  /* "psi", "ms"; "" none */
    char source[SUP_SOURCE_MAX];
    int priority;   /* syslog's: LOG_ERR a fault, LOG_NOTICE a state change, else LOG_INFO */
    char text[256]; /* the log line, without the wall time */
};

#define EVENTLOG_JOURNAL_FIELDS 8 /* at most, each < EVENTLOG_FIELD_MAX characters */
#define EVENTLOG_FIELD_MAX      320

struct eventlog {
    int fd;
    const char *path;
    struct supervisor *sup;
    unsigned long lines, faults, write_errors;
    int first_errno; /* the first write's, sync's or close's failure; 0 */
    pthread_t thread;
    bool threaded;
    atomic_bool stop;
    bool journal; /* each line also to the journal (eventlog_set_journal) */
    unsigned long journal_errors;
};

/* A fault's value (SI, as the supervisor raised it) in its signal's display unit: a stale
 * fault's age in ms, the load cell's reading in sup.load_cell.min's unit, the pressure's in
 * sup.pressure.min's. Writes the number to num and points *unit at the unit; returns false if
 * the fault has no value to show (none, or not a number where one is expected). */
bool eventlog_fault_value(int fault, double si, char *num, size_t len, const char **unit);
/* An event of the supervisor's described (eventlog_fields). */
void eventlog_describe(const struct sup_event *e, struct eventlog_fields *f);
/* The journal's fields of one event: "MESSAGE=...", "PRIORITY=N", "SYSLOG_IDENTIFIER=accumctl",
 * "ACCUM_EVENT=...", then those it has of ACCUM_CODE, ACCUM_VALUE, ACCUM_UNIT, ACCUM_SOURCE.
 * Returns how many (at most EVENTLOG_JOURNAL_FIELDS). */
int eventlog_journal_fields(const struct eventlog_fields *f,
                            char out[EVENTLOG_JOURNAL_FIELDS][EVENTLOG_FIELD_MAX]);
/* Whether events.journal (enum eventlog_journal) sends to the journal, whose socket is at
 * socket_path. */
bool eventlog_journal_wanted(int mode, const char *socket_path);
/* Sends to the journal from now on if mode says so (and the build has libsystemd). */
void eventlog_set_journal(struct eventlog *l, int mode);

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
