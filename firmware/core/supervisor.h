/* supervisor.h - the controller's states, input plausibility, faults and safe states.
 *
 * States: INIT (inputs and valve coming up) -> STANDBY (ready; pressure regulation at the
 * feedforward, no tension loop) -> RUN (the cascade), and FAULT. Every tick the supervisor
 * judges the load cell and the pressure transmitter (NaN, range, rate of change, stale, frozen
 * while the valve moves), the valve (its HAL reports a fault: heartbeat lost, EMCY, bus-off) and
 * the loop's timing (overruns). Faults are latched until an operator acknowledges (sup_ack).
 *
 * Reactions: a load-cell fault degrades to pressure-only regulation with the compensation still
 * on (an alarm stands; by sup.on_load_cell it can instead be a FAULT); a pressure-transmitter
 * fault, a valve fault or an overrun fault enter FAULT with the safe state of that fault:
 *   hold    - hold the last good pressure (closed loop if the pressure is good, else the spool
 *             that feeds the leakage at the last good pressure, open loop);
 *   ramp    - ramp the pressure reference to sup.safe_pressure at sup.ramp_rate (closed loop;
 *             with no good pressure, disable instead);
 *   disable - the valve to its fail-safe spool (sup.failsafe_spool), the loops off.
 * A valve fault always disables (the valve no longer follows a set-point).
 *
 * Every change (a fault raised or cleared, a state change, an acknowledgement) is an event in a
 * lock-free ring (single producer: the loop; single consumer: the logger). No allocation, no
 * I/O. */
#ifndef SUPERVISOR_H
#define SUPERVISOR_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "ctl.h"
#include "hal.h"
#include "hold.h"

enum sup_state { SUP_INIT, SUP_STANDBY, SUP_RUN, SUP_FAULT };

enum sup_fault {
    SUPF_LOAD_CELL_STALE,
    SUPF_LOAD_CELL_NAN,
    SUPF_LOAD_CELL_RANGE,
    SUPF_LOAD_CELL_RATE,
    SUPF_LOAD_CELL_FROZEN,
    SUPF_PRESSURE_STALE,
    SUPF_PRESSURE_NAN,
    SUPF_PRESSURE_RANGE,
    SUPF_PRESSURE_RATE,
    SUPF_PRESSURE_FROZEN,
    SUPF_VALVE,
    SUPF_OVERRUN,
    SUPF_SHUTDOWN, /* SIGTERM: ramp to the safe state, then exit */
    SUPF_COUNT
};

enum sup_safe { SUP_SAFE_HOLD, SUP_SAFE_RAMP, SUP_SAFE_DISABLE };
enum sup_lc_reaction { SUP_LC_DEGRADE, SUP_LC_RAMP, SUP_LC_DISABLE };

struct sup_signal_limits {
    double min, max; /* plausible range, SI */
    double rate_max; /* plausible rate of change between two readings, SI per s; 0 = none */
    double max_age_s;
};

struct sup_cfg {
    struct sup_signal_limits load_cell, pressure;
    double frozen_s;     /* a reading unchanged this long while the valve moves is frozen */
    double frozen_spool; /* ... "moves": the spool travels this much (fraction) meanwhile */
    int on_load_cell;    /* enum sup_lc_reaction */
    int on_pressure;     /* enum sup_safe: hold or disable */
    int on_overrun;      /* enum sup_safe */
    double safe_pressure_pa;
    double ramp_rate_pas;  /* Pa/s */
    double failsafe_spool; /* what disable commands, -1..1 (0: centred) */
    bool auto_run;         /* STANDBY -> RUN by itself once ready (else by sup_mode) */
    double hold_trim_hz;   /* the open-loop hold's tension loop (natural frequency), 0 = off */
    double dt_s;           /* the loop's period */
    /* from the controller's configuration (config_finalize), for the hold */
    double t_ref_n;    /* tension set-point */
    double rest_v_mps; /* the carriage "at rest" below this speed: no trim */
};

enum sup_event_kind { SUPE_RAISE, SUPE_CLEAR, SUPE_STATE, SUPE_ACK, SUPE_MODE, SUPE_SET };

/* The source of a change (SUPE_SET): "socket, user alice uid 1000", "HMI 10.0.0.5:50123",
 * "SIGHUP reload", "recipe NAME, socket, user ..."; empty for the loop's own events. */
#define SUP_SOURCE_MAX 96

struct sup_event {
    uint64_t t_ns;
    int kind;     /* enum sup_event_kind */
    int code;     /* the fault (RAISE, CLEAR), the new state (STATE, MODE), the parameter (SET) */
    double value; /* RAISE: the reading that raised it, SI; a stale fault's: the reading's age,
                     s (NAN if none) */
    int reaction; /* RAISE: the reaction in force when it was raised (enum sup_safe), -1 an
                     alarm (pressure-only regulation); else -1 */
    char source[SUP_SOURCE_MAX]; /* SET: who asked for it; else "" */
};

#define SUP_RING 256 /* events; a power of two */

struct supervisor {
    struct sup_cfg cfg;
    struct ctl_model model; /* for the open-loop hold spool */
    int state;
    int safe; /* enum sup_safe in FAULT */
    bool latched[SUPF_COUNT];
    int n_latched;           /* how many of latched[] are set */
    bool active[SUPF_COUNT]; /* the condition holds now */
    uint64_t raised_ns[SUPF_COUNT];
    bool want_run; /* the operator's mode (or auto_run) */
    /* plausibility state per signal: 0 load cell, 1 pressure */
    struct sup_track {
        double last;     /* last fresh reading */
        uint64_t last_t; /* its sample time */
        uint64_t changed_ns;
        double spool_travel; /* since the reading last changed */
        bool have;
    } trk[2];
    double spool_prev;
    bool spool_have;
    double p_good_pa; /* last good pressure */
    double p_ref_last_pa;
    double p_hold_pa; /* the reference held or ramped in FAULT */
    bool t_hold_ok;   /* this tick's load cell is good (before FAULT masks it from the loops) */
    double t_hold_n;  /* ... and its reading */
    struct hold_state hold; /* the hold law's, without a good pressure (hold.h) */
    /* the event ring */
    struct sup_event ev[SUP_RING];
    atomic_uint ev_head; /* written by the loop */
    atomic_uint ev_tail; /* written by the consumer */
    atomic_ulong ev_lost;
    /* operator requests, set from another thread, taken at a tick boundary */
    atomic_bool req_ack;
    atomic_int req_mode; /* -1 none, 0 standby, 1 run */
    atomic_bool req_shutdown;
};

void sup_init(struct supervisor *s, const struct sup_cfg *cfg, const struct ctl_model *m);

/* Before the control step: judges the readings of this tick (now_ns, the load cell, the
 * pressure, the valve's actual spool and status, the loop's overrun fault, whether the loops
 * could start) and rewrites the controller's inputs for the state: t_ok, p_ok, enable and
 * p_ref_override_pa. */
void sup_before(struct supervisor *s, uint64_t now_ns, const struct hal_sample *load_cell,
                const struct hal_sample *pressure, const struct hal_sample *spool,
                bool overrun_fault, bool started, struct ctl_in *in);

/* After the control step: the valve command for the state (the controller's, or the safe
 * state's). */
/* For a valve in p/Q, what sup_after is for the spool: the set-point and the flow limit the valve
 * gets (what the control law made of them, unless in FAULT: there hold and ramp send the held or
 * ramped reference, without a pressure reading the held one, which the valve keeps on its own
 * transducer, and disable a zero flow limit, the spool closed). */
void sup_after_pq(struct supervisor *s, const struct ctl_in *in, const struct ctl_out *out,
                  double *p_set_pa, double *q_limit);
double sup_after(struct supervisor *s, const struct ctl_in *in, const struct ctl_out *out);

/* The spool of the hold safe state without a good pressure (open loop, the law of hold.h): the
 * leakage at the last good pressure, the flow of the carriage's motion from the line speeds in
 * `in`, and the compression at the hold's pressure rate of the last tick. */
double sup_hold_spool(const struct supervisor *s, const struct ctl_in *in);

/* Operator requests (any thread): acknowledge the latched faults; ask for RUN or STANDBY. */
void sup_ack(struct supervisor *s);
void sup_mode(struct supervisor *s, bool run);
/* Shutdown (async-signal-safe): ramp to the safe pressure; sup_safe_reached says when done. */
void sup_shutdown(struct supervisor *s);
bool sup_safe_reached(const struct supervisor *s);

/* Loop side: an event of the loop's own (an operator's set taken at a tick boundary: SUPE_SET,
 * code the parameter's index in param_table, value its new value in SI). */
void sup_note(struct supervisor *s, uint64_t t_ns, int kind, int code, double value);
/* ... with the change's source (a fixed-size copy, no allocation; NULL or "" none). */
void sup_note_from(struct supervisor *s, uint64_t t_ns, int kind, int code, double value,
                   const char *source);

/* Consumer side: the next event, or false if none. */
bool sup_next_event(struct supervisor *s, struct sup_event *out);

const char *sup_state_name(int state);
const char *sup_fault_name(int fault);
const char *sup_fault_reaction(const struct supervisor *s, int fault);
/* The name of an event's reaction (sup_event.reaction). */
const char *sup_reaction_name(int reaction);
/* One event as a log line (no newline). */
int sup_event_format(const struct sup_event *e, char *buf, unsigned len);

#endif
