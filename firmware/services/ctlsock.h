/* ctlsock.h - live tuning and operation: the command socket and its hand-over to the loop.
 *
 * A Unix domain socket (mode 0660, owner and group from sock.owner / sock.group) takes one
 * command per connection, a line of text, and answers with lines whose last is "ok ..." or
 * "error: ...":
 *   status              state, mode, faults, measurements, reference, spool, ticks, overruns
 *   get NAME            a parameter's value in its display unit
 *   set NAME VALUE      a live parameter (accumctl params says which), checked against the
 *                       parameter table and the cross-parameter limits; restart-only ones are
 *                       refused. Applied at a tick boundary, bumplessly (ctl_retune).
 *   ack                 acknowledge the latched faults
 *   mode run|standby
 *   log [N]             the event log's last N lines (20)
 *   record [S]          the flight recorder's last S seconds as CSV (recorder.h)
 *   dump [FROM]         the configuration as INI text (params_ini_chunk) from position FROM
 *                       (0), as much as one reply holds, then "ok dump NEXT COUNT GEN"
 *   recipe list         the recipes: recipe.dir's NAME.ini files
 *   recipe load NAME    recipe.dir/NAME.ini read over the running configuration, its live
 *                       parameters set as a reload sets them, all or nothing
 * The server thread owns its own copy of the configuration; the loop sees a change only
 * through ctlsock_tick(), which takes the staged coefficients with one atomic flag: the loop
 * never locks, waits or allocates for it.
 *
 * The server waits on every connected client at once (poll): each has CTLSOCK_LINE_S from its
 * connection for its whole line, and a client that says nothing delays no other. At most
 * CTLSOCK_MAX_CLIENTS wait at a time; one more drops the one that has waited longest, with an
 * error line, so a crowd of silent connections cannot lock an operator out. Commands run one
 * at a time, each to its end (a set waits for the loop to take it: a tick).
 *
 * The socket's path is the server's only if nothing else is there: a file that is not a socket
 * is refused, and so is a socket that a server answers; only a socket nobody answers (a run that
 * ended without removing it) is removed for the new one. At the end the server removes its
 * socket, and only its own (the same inode). */
#ifndef CTLSOCK_H
#define CTLSOCK_H

#include <stddef.h>
#include <pthread.h>
#include <sys/types.h>
#include <stdatomic.h>
#include <stdbool.h>

#include "params.h"
#include "runner.h"
#include "supervisor.h"

#define CTLSOCK_MAX_CLIENTS 64  /* clients waiting on the server at once */
#define CTLSOCK_LINE_S      1   /* a client's time for its whole line, from its connection */
#define CTLSOCK_LINE_MAX    510 /* a command line's characters, without its newline */
/* The client's wait for the answer, unless told otherwise (accumctl status --timeout S): a set
 * waits up to 3 s for the loop to take it, a reload holds the server for its sets. */
#define CTLSOCK_CLIENT_TIMEOUT_S 10.0

/* What the loop publishes each tick for `status`. */
struct ctl_status {
    double t_s, t_meas_n, p_meas_pa, p_ref_pa, spool_cmd;
    int state, mode;
    unsigned faults; /* bit f: fault f latched */
    bool t_ok, p_ok;
    unsigned long ticks, overruns;
    double lat_mean_ns, lat_max_ns, exec_mean_ns, exec_max_ns, period_max_ns;
};

/* Its publication: a seqlock over atomic words (the loop never waits, and no access is a data
 * race: the words are copied with relaxed atomic loads and stores). */
#define CTL_STATUS_WORDS ((sizeof(struct ctl_status) + 7) / 8)
struct ctl_status_pub {
    atomic_uint seq;
    _Atomic uint64_t w[CTL_STATUS_WORDS];
};

/* The most parameters one change names in the event log (a reload's; the live parameters are
 * fewer). */
#define CTLSOCK_STAGED_MAX 128
struct ctl_client;   /* one connection the server is reading (ctlsock.c) */
struct ctlsock_work; /* the server's working storage (ctlsock.c) */

struct ctlsock {
    /* loop side */
    struct ctl_coef coef[2];
    int active;
    struct ctl_coef coef_staged;
    struct sup_cfg sup_staged;
    struct runner_limits lim_staged;
    int staged_n;                            /* the parameters it changes, for the events: */
    int staged_param[CTLSOCK_STAGED_MAX];    /* their indices in param_table */
    double staged_value[CTLSOCK_STAGED_MAX]; /* their values, SI */
    char staged_source[SUP_SOURCE_MAX];      /* who asked for it, for the SET events */
    atomic_bool pending;
    atomic_ulong applied_tick;
    struct ctl_status_pub st;
    /* server side */
    struct accum_config *cfg; /* the server's copy */
    struct supervisor *sup;
    const char *events_path;
    const char *opt; /* how the path was given, for the messages: "sock.path" (or "--socket") */
    char path[108];
    int fd;
    dev_t sock_dev; /* the socket bound at path: removed at the end only if it is still there */
    ino_t sock_ino;
    struct ctl_client *clients; /* room for CTLSOCK_MAX_CLIENTS, in the order they connected */
    int n_clients;              /* the server thread's, both */
    pthread_t thread;
    bool running;
    atomic_bool stop;
    unsigned long commands, sets;
    struct ctlsock_work *work;   /* allocated by ctlsock_init, freed by ctlsock_close */
    pthread_mutex_t cmd_lock;    /* one command at a time (the socket's and the HMI's threads) */
    char source[SUP_SOURCE_MAX]; /* the running command's source (under cmd_lock) */
    /* SIGHUP: builds the configuration again from its sources (preset, file, --set); the server
     * thread then sets every live parameter that changed, all together at one tick boundary or
     * none (the new values are checked together, as `set` checks one), and reports the
     * restart-only ones that changed, which wait for a restart. */
    int (*reload)(struct accum_config *out);
    atomic_bool reload_req;
    unsigned long reloads;
    /* A command another module answers itself, straight on the connection (the recorder's
     * record: more rows than the reply buffer holds). NULL, or called with each whole command
     * line first; returns 1 if it answered it. */
    int (*stream)(void *user, const char *line, int fd);
    void *stream_user;
};

/* Takes the configuration the loop starts with; the loop's coefficients are ctlsock_coef(). */
int ctlsock_init(struct ctlsock *cs, const struct accum_config *cfg, struct supervisor *sup,
                 const char *events_path, char *err, size_t errlen);
const struct ctl_coef *ctlsock_coef(const struct ctlsock *cs);

/* 0 if path fits a Unix socket's address (sun_path, 107 characters), else -1 with err naming
 * what (the option), the path, its length and the limit. */
int ctlsock_path_fits(const char *what, const char *path, char *err, size_t errlen);

/* Binds the socket (cfg's sock.path, sock.owner, sock.group) and starts its thread. Refuses a
 * path that is not a socket, or a socket a server answers (see above). */
int ctlsock_listen(struct ctlsock *cs, char *err, size_t errlen);
void ctlsock_close(struct ctlsock *cs); /* stops the thread, removes the socket, frees */

/* Loop side, at a tick boundary: takes a staged change (bumplessly). */
void ctlsock_tick(struct ctlsock *cs, struct runner *r, struct supervisor *sup);
/* Loop side, from the hook: publishes the status. */
void ctlsock_publish(struct ctlsock *cs, const struct runner_record *rec, const struct runner *r);

/* The server's work for one command line (exposed for tests): writes the reply to out. The
 * change's source in the event log: "socket". */
void ctlsock_command(struct ctlsock *cs, const char *line, char *out, size_t outlen);
/* ... from source (the event log's "SET pid.kp = 0.003 1/psi (SOURCE)"): "socket, user alice
 * uid 1000", "HMI 10.0.0.5:50123"; a recipe's sets name the recipe, then this. */
void ctlsock_command_from(struct ctlsock *cs, const char *source, const char *line, char *out,
                          size_t outlen);
/* A socket client's source: "socket, user NAME uid N" from its SO_PEERCRED ("socket, uid N" if
 * the uid has no name, "socket" if the kernel does not say). */
void ctlsock_peer_source(int fd, char *out, size_t len);

/* Asks the server thread to reload (async-signal-safe: an atomic store). */
void ctlsock_request_reload(struct ctlsock *cs);
/* The reload itself, in the calling thread (source "SIGHUP reload"); the report to out. Returns the
 * number of live parameters set, or -1 if the configuration did not load or was refused (nothing
 * changed). */
int ctlsock_reload(struct ctlsock *cs, char *out, size_t outlen);

/* The latest status the loop published (any thread). */
void ctlsock_status(struct ctlsock *cs, struct ctl_status *out);

/* The operator's signals, caught from the start of a run, before anything they could cut short:
 * SIGTERM and SIGINT call on_stop, SIGHUP on_hup (the run stops, or reloads, at its next tick
 * boundary; one that comes before the run is ready waits for it). SA_RESTART, so a read or a
 * write in progress is not failed by them. A SIGINT ignored on entry stays ignored (a
 * background job's). The three are unblocked, so that a mask inherited from the parent cannot
 * leave them pending. The handlers run in whichever thread the kernel picks: they may touch
 * lock-free atomics only. */
void ctlsock_catch_signals(void (*on_stop)(int), void (*on_hup)(int));

/* Client (sockclient.h's): sends one command to the socket at path, prints the reply; 0 ok, 1
 * error (an error reply, or no whole answer within timeout_s: the message names the socket and
 * the time), 2 no server. */
int ctlsock_client(const char *path, const char *line, double timeout_s);

#endif
