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
 *   dump [FROM]         the configuration as INI text (params_ini_chunk) from position FROM
 *                       (0), as much as one reply holds, then "ok dump NEXT COUNT GEN"
 *   recipe list         the recipes: recipe.dir's NAME.ini files
 *   recipe load NAME    recipe.dir/NAME.ini read over the running configuration, its live
 *                       parameters set as a reload sets them, all or nothing
 * The server thread owns its own copy of the configuration; the loop sees a change only
 * through ctlsock_tick(), which takes the staged coefficients with one atomic flag: the loop
 * never locks, waits or allocates for it. */
#ifndef CTLSOCK_H
#define CTLSOCK_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>

#include "params.h"
#include "runner.h"
#include "supervisor.h"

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
    atomic_bool pending;
    atomic_ulong applied_tick;
    struct ctl_status_pub st;
    /* server side */
    struct accum_config *cfg; /* the server's copy */
    struct supervisor *sup;
    const char *events_path;
    char path[108];
    int fd;
    pthread_t thread;
    bool running;
    atomic_bool stop;
    unsigned long commands, sets;
    pthread_mutex_t cmd_lock; /* one command at a time (the socket's and the HMI's threads) */
    /* SIGHUP: builds the configuration again from its sources (preset, file, --set); the server
     * thread then sets every live parameter that changed, all together at one tick boundary or
     * none (the new values are checked together, as `set` checks one), and reports the
     * restart-only ones that changed, which wait for a restart. */
    int (*reload)(struct accum_config *out);
    atomic_bool reload_req;
    unsigned long reloads;
};

/* Takes the configuration the loop starts with; the loop's coefficients are ctlsock_coef(). */
int ctlsock_init(struct ctlsock *cs, const struct accum_config *cfg, struct supervisor *sup,
                 const char *events_path, char *err, size_t errlen);
const struct ctl_coef *ctlsock_coef(const struct ctlsock *cs);

/* Binds the socket (cfg's sock.path, sock.owner, sock.group) and starts its thread. */
int ctlsock_listen(struct ctlsock *cs, char *err, size_t errlen);
void ctlsock_close(struct ctlsock *cs); /* stops the thread, removes the socket, frees */

/* Loop side, at a tick boundary: takes a staged change (bumplessly). */
void ctlsock_tick(struct ctlsock *cs, struct runner *r, struct supervisor *sup);
/* Loop side, from the hook: publishes the status. */
void ctlsock_publish(struct ctlsock *cs, const struct runner_record *rec, const struct runner *r);

/* The server's work for one command line (exposed for tests): writes the reply to out. */
void ctlsock_command(struct ctlsock *cs, const char *line, char *out, size_t outlen);

/* Asks the server thread to reload (async-signal-safe: an atomic store). */
void ctlsock_request_reload(struct ctlsock *cs);
/* The reload itself, in the calling thread; the report to out. Returns the number of live
 * parameters set, or -1 if the configuration did not load or was refused (nothing changed). */
int ctlsock_reload(struct ctlsock *cs, char *out, size_t outlen);

/* The latest status the loop published (any thread). */
void ctlsock_status(struct ctlsock *cs, struct ctl_status *out);

/* Client: sends one command to the socket at path, prints the reply; 0 ok, 1 error, 2 no
 * server. */
int ctlsock_client(const char *path, const char *line);

#endif
