/* recorder.h - the flight recorder: the last recorder.seconds of every signal at the loop's full
 * rate, in a ring allocated (and every page of it touched) at the start, so that the loop's cost
 * is one fixed-size row copied per tick: no allocation, no lock, no I/O.
 *
 * Its rows are the columns of accumctl sim --csv (RECORDER_CSV_HEADER), written:
 *   - on every fault the supervisor raises (a latched fault that was not; the shutdown's own is
 *     not one): recorder.seconds before the fault's tick and recorder.after after it, to
 *     recorder.dir/fault-<UTC time>-<fault>.csv (recorder.dir empty: the event log's folder),
 *     off the loop's thread, with a RECORDER line in the event log naming the file. A fault
 *     raised while one is being gathered is in that file; the file is named for the first.
 *   - on the command socket's `record [S]`: the last S seconds (all the ring keeps without S;
 *     0: the newest row alone) streamed to the client as the CSV, then "ok N rows ...". The
 *     client writes its file: the server may run as another user in another folder, and a path
 *     taken from the socket would let any client in the socket's group write where the
 *     controller can (its configuration, its event log); the client writes with its own rights,
 *     beside its own files, under the same output rules as every other accumctl output.
 *
 * Readers (the fault writer, the socket's server thread) copy the rows they want out of the
 * ring, then drop the oldest of them if the loop overwrote them meanwhile: the loop announces
 * each slot it is about to overwrite (a claim counter) before writing it and publishes it after
 * (the head), both atomics, and every word of a row is a relaxed atomic, so that a reader never
 * keeps a torn row and there is no data race for ThreadSanitizer to find. The ring keeps a
 * second's rows more than it is asked for, the readers' margin. */
#ifndef RECORDER_H
#define RECORDER_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <time.h>

#include "hal_sim.h"
#include "runner.h"
#include "supervisor.h"

/* The recorder's parameters (recorder.*). */
struct recorder_cfg {
    double seconds_s; /* kept before the newest row; 0: the recorder is off */
    double after_s;   /* a fault's file goes on this long after the fault */
    char dir[256];    /* where the fault files go; empty: the event log's folder */
};

/* One tick, in SI (the CSV converts): 88 bytes. */
struct rec_row {
    double t_s;
    float v_p, v_e, v_e_ref; /* m/s */
    float x_c, v_c;          /* m, m/s: the plant's (in accumctl run: the measured position and
                                the controller's speed estimate) */
    float p_c, p_ref;        /* Pa: the plant's (run: the measured), the reference */
    float spool_cmd;
    float t_meas, t_true, t_avg, friction; /* N; the plant's own are NaN in accumctl run */
    float fc_up, fc_down;                  /* N: the controller's friction estimates */
    float p_meas, x_meas;                  /* Pa, m: the readings */
    uint8_t mode;                          /* enum ctl_mode */
    int8_t state;                          /* enum sup_state, -1 without a supervisor */
    uint16_t pad;
    uint32_t faults; /* bit f: fault f latched */
    float v_p_ref;   /* m/s: the process drive's reference (`sim --replay` drives the line by it) */
    float pad2;
};

#define REC_WORDS (sizeof(struct rec_row) / 8)
_Static_assert(sizeof(struct rec_row) % 8 == 0, "a row is whole 64-bit words");

#define RECORDER_CSV_HEADER                                                                        \
    "time_s,v_p_ftmin,v_e_ftmin,v_e_ref_ftmin,x_c_in,v_c_ins,p_c_psi,p_ref_psi,spool_cmd,"         \
    "t_meas_lbf,t_true_lbf,t_avg_lbf,friction_lbf,mode,fc_up_est_lbf,fc_down_est_lbf,p_meas_psi,"  \
    "x_meas_in,v_p_ref_ftmin\n"

struct recorder {
    struct recorder_cfg cfg;
    double tick_s;
    uint64_t cap;           /* rows in the ring: (seconds + after) / tick + the readers' margin */
    uint64_t keep;          /* rows a reader may ask for: (seconds + after) / tick */
    uint64_t before, after; /* a fault file's rows up to and with the fault's tick, and after */
    _Atomic uint64_t (*ring)[REC_WORDS];
    atomic_ullong claim; /* rows whose slot the loop has started writing */
    atomic_ullong head;  /* rows written whole */
    /* loop side */
    const struct supervisor *sup;
    uint32_t faults_prev;
    /* a fault to write, from the loop to the writer: armed (release) after the rest is set,
     * disarmed by the writer once its file is written */
    atomic_bool armed;
    uint64_t fault_row; /* the ring index of the fault's tick */
    int fault_code;
    uint64_t fault_t_ns; /* the loop's clock, as the event log gives the fault's time */
    /* the fault writer's */
    struct rec_row *snap; /* its copy of the fault's rows, taken at once, written at leisure */
    char dir[4096];
    char events_path[4096]; /* "" : none */
    uint64_t noticed_row;   /* the fault whose wall time is in noticed_wall */
    time_t noticed_wall;
    bool have_noticed;
    unsigned long files, write_errors;
    char last_file[4400]; /* the last fault file written, for run's summary */
    char last_err[9000];
    pthread_t thread;
    bool threaded;
    atomic_bool stop;
};

/* The ring for cfg at the loop's period tick_s is not too large (config_finalize asks): 0, or -1
 * with err naming the parameters. */
int recorder_check(const struct recorder_cfg *cfg, double tick_s, char *err, size_t errlen);

/* Allocates and touches the ring for cfg at the loop's period tick_s (cfg->seconds_s 0: off,
 * nothing allocated, and `record` answers that). Fault files go to cfg->dir, or without it to
 * events_path's folder (when it is a file: not /dev/null); with neither, none are written. The
 * RECORDER lines go to events_path (NULL: none). sup gives the latched faults (NULL: none). Returns
 * 0, or -1 with err naming the parameter or the memory. */
int recorder_init(struct recorder *r, const struct recorder_cfg *cfg, double tick_s,
                  const struct supervisor *sup, const char *events_path, char *err, size_t errlen);
/* Writes what is pending (a fault's file with the rows after it there are), stops the thread,
 * frees. */
void recorder_close(struct recorder *r);

/* Loop side, each tick: the row of accumctl run (the plant's own columns from the readings, the
 * truth NaN) or of the sim (the plant's truth), t_s the CSV's time. */
void rec_row_loop(struct rec_row *row, const struct runner_record *rec, double t_s);
void rec_row_sim(struct rec_row *row, const struct runner_record *rec,
                 const struct hal_sim_truth *tr);
/* Loop side: copies the row in (its faults from the supervisor), notes a new fault; t_ns the
 * tick's time on the loop's clock. */
void recorder_push(struct recorder *r, struct rec_row *row, uint64_t t_ns);

/* The writer's work (between ticks in a lock-step run; else recorder_start_thread's): the fault
 * file once its rows after the fault are there (or, final, at once). Returns 1 if it wrote one. */
int recorder_poll(struct recorder *r, bool final);
/* The writer in a thread of its own, every 20 ms (start it before the real-time set-up: it
 * must not inherit SCHED_FIFO). */
int recorder_start_thread(struct recorder *r, char *err, size_t errlen);

/* Copies the rows [from, to) of the ring's indices (to at most recorder_head) into out (at
 * most r->cap rows), dropping those the loop overwrote meanwhile; returns how many are left,
 * the first at *first. */
size_t recorder_copy(struct recorder *r, uint64_t from, uint64_t to, struct rec_row *out,
                     uint64_t *first);
/* The ring's index of the next row (rows pushed so far). */
uint64_t recorder_head(struct recorder *r);

/* One row as the CSV's line (with its newline) into buf; its length. */
int rec_row_format(const struct rec_row *row, char *buf, size_t len);

/* The command socket's streamed commands (struct ctlsock's stream hook): takes "record [S]",
 * answers on fd (rows streamed from the ring a chunk at a time; a client reading so slowly that
 * the loop overtakes the stream gets an error, not a gap); returns 1 if it took the line. */
int recorder_serve(void *user, const char *line, int fd);

#endif
