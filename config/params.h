/* params.h - the parameter table: the single source of every setting. The INI config file, the
 * --set overrides, `accumctl params` and (later) live set/get are all generated from it.
 * Values are stored in SI in struct accum_config; the table states each one in the unit a person
 * on the line reads (psi, lbf, in, ft/min), and a bare number is taken in that unit. */
#ifndef PARAMS_H
#define PARAMS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "can_budget.h"
#include "cia404.h"
#include "cia408.h"
#include "ctl.h"
#include "rt.h"
#include "supervisor.h"
#include "hal_modbus.h"
#include "hal_sim.h"
#include "heave.h"
#include "plant.h"
#include "profile.h"
#include "recorder.h"
#include "unit_parse.h"

enum scenario { SCN_ROLL_CHANGE, SCN_HOLD, SCN_STEP, SCN_COUNT };

/* Settings of the simulated run (scenario, start state, logging) */
struct sim_settings {
    int scenario;             /* enum scenario */
    double x_start_m;         /* carriage start position above the bottom stop */
    double hold_s;            /* hold: duration */
    double step_at_s;         /* step: time of the tension set-point step */
    double step_n;            /* step: size of the step */
    double step_slowdown_mps; /* step: exit slower than process by this (carriage moving up) */
    double step_duration_s;   /* step: run length */
    int seed;                 /* sensor noise seed */
    int fault;                /* enum inj_kind: a fault injected on the sim's devices */
    double fault_at_s, fault_for_s;
    int can_fault; /* enum sim_can_fault: a CAN sensor's fault, in the --bus rig's device */
};

/* A fault of a simulated CANopen sensor (sim.can_fault), from sim.fault_at for sim.fault_for of
 * the scenario's time: its heartbeat stops, or its TPDO1 (the SYNC goes unanswered). */
enum sim_can_fault {
    SIM_CAN_FAULT_NONE,
    SIM_CAN_LOAD_CELL_HEARTBEAT,
    SIM_CAN_LOAD_CELL_TPDO,
    SIM_CAN_PRESSURE_HEARTBEAT,
    SIM_CAN_PRESSURE_TPDO
};

/* The controller's model of the plant (model.*): what the control law assumes. The simulated
 * plant's own values (plant.*, valve.*, friction.*, sensor.*) never reach it; on a real line
 * only these matter. */
struct model_settings {
    int n_spans;
    double carriage_weight_n;
    double a_cyl_m2;
    double v_in_m3;
    double beta_pa;
    double leakage_m3ps_pa;
    double valve_q_full_m3ps; /* flow per cylinder at full spool and valve_q_dp_pa */
    double valve_q_dp_pa;
    double valve_fn_hz;
    double valve_zeta;
    double valve_pq_kp_per_pa;   /* a p/Q valve's pressure loop gain, spool per Pa */
    double valve_pq_kd_s_per_pa; /* its gain on the actual pressure's rate, spool per Pa/s */
    double pipe_q_m3ps;          /* the pipe's drop is stated at this flow into one cylinder ... */
    double pipe_dp_pa;           /* ... port less cylinder there */
    double pipe_dp_half_pa;      /* ... and at half the flow */
    double p_supply_pa, p_return_pa;
    double pressure_latency_s; /* the transmitter's own lag, which its timestamps do not show */
};

/* Everything the user can set. */
struct accum_config {
    double loop_period_s;           /* loop.period: the control loop's period */
    int log_decimation;             /* log.decimation: every n-th tick to a run's CSV */
    struct plant_params plant;      /* the simulated plant; its friction is derived from plant_fr */
    struct plant_friction plant_fr; /* friction.* as set: finalize scales it into plant.fr */
    struct model_settings model;
    double carriage_weight_n; /* M_c g; the mass is derived */
    double strip_thickness_m, strip_width_m, strip_modulus_pa;
    double valve_q_full_m3ps; /* flow per cylinder at full spool at valve_q_dp_pa */
    double valve_q_dp_pa;
    double pipe_rated_flow_m3ps;               /* both cylinders, for the paper's pipe figures */
    double static_ratio_up, static_ratio_down; /* breakaway / Coulomb */
    double friction_scale;                     /* plant friction x this (a mismatch) */
    double comp_static_ratio_up, comp_static_ratio_down; /* the controller's estimates */
    struct ctl_coef ctl;
    double tension_trim_max_pa;
    double spool_max;
    int valve_mode; /* enum valve_mode: how the valve is driven */
    struct roll_change_params rc;
    struct hal_sim_config hal;
    double max_age_load_cell_s;
    double max_age_pressure_s;
    double max_age_speed_s;
    struct sup_cfg sup;    /* the supervisor: plausibility limits, reactions */
    char events_path[256]; /* the event log of accumctl run */
    int events_journal;    /* enum eventlog_journal: auto, on, off */
    char sock_path[108];   /* the command socket */
    char sock_owner[64], sock_group[64];
    char recipe_dir[256];          /* the named recipes' folder (accumctl recipe) */
    struct rt_cfg rt;              /* accumctl run's real-time set-up */
    struct can_timing {            /* accumctl run's CAN bus and CiA 408 master */
        double heartbeat_s;        /* our heartbeat period */
        double valve_heartbeat_s;  /* the valve's heartbeat period we ask for */
        double valve_timeout_s;    /* we fault without the valve's heartbeat this long */
        double consumer_timeout_s; /* the valve faults without ours this long */
        double step_timeout_s;     /* each SDO and enable step of the bring-up */
        char ifname[16];           /* the SocketCAN interface (IFNAMSIZ); empty: none */
        int bitrate_bps;           /* the bus's, as the interface is set up: for the budget */
        int node;                  /* our own node id */
        int valve_node;
        double valve_p_range_pa;   /* the valve's pressure reference value (16384 increments) */
        double sync_period_s;      /* 0: SYNC every loop tick */
        int load_cell_node;        /* 0: not on CAN */
        int pressure_node;         /* 0: not on CAN */
        double sensor_heartbeat_s; /* the sensors' heartbeat period we ask for */
        double sensor_timeout_s;   /* a sensor is lost without its heartbeat this long */
        int sensor_stale_syncs;    /* a sensor is stale after more unanswered SYNCs than this */
        char load_cell_unit[16];   /* the unit of the load cell's PV (0x6131), e.g. N, kgf */
        char pressure_unit[16];    /* the unit of the transmitter's PV, e.g. bar */
        double load_cell_unit_si;  /* N per unit of that PV (config_finalize) */
        double pressure_unit_si;   /* Pa per unit of that PV (config_finalize) */
        double max_load;           /* worst-case bus load allowed, a fraction */
    } can;
    bool hmi_enabled, hmi_write; /* the HMI tags' Modbus TCP server */
    char hmi_host[64];
    int hmi_port;
    int hmi_max_clients;       /* connections served at once; one more is closed at once */
    double hmi_idle_s;         /* a connection with no whole request this long is closed */
    int rt_overrun_count;      /* fault after this many consecutive overruns (0: never) */
    double rt_overrun_periods; /* fault on one cycle this many periods late (0: never) */
    struct sim_settings sim;
    struct heave_params heave; /* seed 001's rig */
    struct hal_modbus_cfg mb;  /* the Modbus backend's signals */
    struct recorder_cfg rec;   /* the flight recorder (recorder.*) */
};

enum valve_mode { VALVE_SPOOL, VALVE_PQ };

enum param_type { PT_REAL, PT_INT, PT_BOOL, PT_ENUM, PT_STRING };
enum param_flags { PF_LIVE = 1 }; /* may change while running; else restart-only */

struct param_def {
    const char *name;
    int type;
    size_t offset;            /* into struct accum_config */
    double def, min, max;     /* in unit */
    const struct quantity *q; /* PT_REAL */
    const char *unit;         /* display unit, one of q's */
    unsigned flags;
    const char *const *enum_names; /* PT_ENUM, NULL terminated */
    const char *help;
    const char *def_str; /* PT_STRING: default */
    size_t str_size;     /* PT_STRING: the field's size */
    /* called after a successful set (a device preset filling in its register map); only
     * restart-only parameters have one (a reload copies live values without it) */
    void (*on_set)(struct accum_config *c, const struct param_def *p, int value);
    /* PT_STRING: what the text must be beyond its length (a Modbus host's address); 0, or -1
     * with the message (naming the value and what is allowed) */
    int (*check)(const char *value, char *err, size_t errlen);
};

extern const struct param_def param_table[];
extern const size_t param_count;

const struct param_def *param_find(const char *name);

/* Every parameter to its default (the ALCOA preset). */
void config_defaults(struct accum_config *c);

/* The CiA 408 master's settings: c408_master_defaults for can.valve.node with our node
 * can.node, the can.* timings and the SYNC period in loop ticks (can.sync_period; 0: each). */
struct c408_master_cfg config_can_master(const struct accum_config *c);

/* The CANopen sensors (can.load_cell.node, can.pressure.node). */
enum can_sensor_signal { CAN_SENSOR_LOAD_CELL, CAN_SENSOR_PRESSURE, CAN_SENSOR_COUNT };
extern const char *const can_sensor_names[CAN_SENSOR_COUNT]; /* "load cell", "pressure" */

/* The master's settings of CAN sensor `which` into *out: c404_master_defaults for its node, the
 * heartbeat asked for and its timeout (can.sensor_heartbeat, can.sensor_timeout), each SDO's
 * timeout (can.step_timeout) and the PV's unit to SI (can.<signal>.unit). Returns 1, or 0 when
 * the signal is not on CAN (node 0; *out untouched). The configuration must be finalized. */
int config_can_sensor(const struct accum_config *c, int which, struct c404_master_cfg *out);

/* Whether the configuration puts the controller on a CAN bus (can.interface is set, as
 * accumctl run's --can sets it): the bus-load limit is enforced then. */
bool config_can_in_use(const struct accum_config *c);

/* The worst-case load of the configured bus (can.bitrate): SYNC and the valve's PDOs each SYNC
 * period, the CANopen sensors' PDOs, every heartbeat. Returns 0, or -1 with the message. */
int config_can_budget(const struct accum_config *c, struct can_budget *b, char *err, size_t errlen);

/* Prints that budget, item by item, against can.max_load (accumctl params --can-budget).
 * Returns 0, or -1 with the message. */
int config_print_can_budget(const struct accum_config *c, FILE *out, char *err, size_t errlen);

/* Sets one parameter from text, taken whole: a number in plain decimal (no hex, no inf or nan,
 * nothing after it but a unit of its quantity), a whole number in decimal digits, a choice or a
 * boolean (on/off, true/false, yes/no, 1/0) exactly as written, in lower case. Returns 0, or -1
 * with a message that names the parameter and the limit (unknown name, malformed number, wrong
 * unit, out of range, unknown choice); then nothing is changed. */
int param_set(struct accum_config *c, const char *name, const char *value, char *err,
              size_t errlen);

/* "name=value" form of param_set. */
int param_set_assignment(struct accum_config *c, const char *assignment, char *err, size_t errlen);

/* Whether p may change while running (PF_LIVE; a string never does). */
bool param_live(const struct param_def *p);

/* Whether p's value differs between a and b (strings by their text, the rest by value). */
bool param_differs(const struct accum_config *a, const struct accum_config *b,
                   const struct param_def *p);

/* A reload's new running configuration, all or nothing: *out is `running` with every live
 * parameter that differs in `fresh` taken from it, finalized as a whole, so that the
 * cross-parameter limits hold for the new values together (not for each one against the values
 * it replaces). The restart-only parameters keep their running values. The caller has checked
 * `fresh` whole (config_finalize). Returns the number of live parameters taken (*out ==
 * *running for 0), or -1 with the reason in err: then none of them is to be applied. */
int config_reload_merge(const struct accum_config *running, const struct accum_config *fresh,
                        struct accum_config *out, char *err, size_t errlen);

/* The current value, SI (enumerations and booleans as their index; strings 0). */
double param_value_si(const struct accum_config *c, const struct param_def *p);

/* Formats the current value in the parameter's display unit, e.g. "780 psi". */
void param_format(const struct accum_config *c, const struct param_def *p, char *buf, size_t len);

/* Reads an INI file: keys before any section are top-level names; keys in [sec] are "sec.key".
 * An indented line after a key is refused: the parser would take it for more of that key's
 * value (a continuation line), which a typo or a stray indent makes silently.
 * Returns 0, or -1 with "FILE:LINE: message". */
int config_load_ini(struct accum_config *c, const char *path, char *err, size_t errlen);

/* The same from an open stream (a file, or memory for the fuzzer); path names it in messages. */
int config_load_ini_stream(struct accum_config *c, FILE *f, const char *path, char *err,
                           size_t errlen);

/* Applies a named preset (alcoa, alcoa-hard-breakaway, alcoa-spans). */
int config_apply_preset(struct accum_config *c, const char *name, char *err, size_t errlen);
void config_list_presets(FILE *out);

/* The shipped presets, for code that must cover each: their number, and the name of preset i
 * (0 .. count - 1; NULL outside). */
int config_preset_count(void);
const char *config_preset_name(int i);

/* Derives what follows from the settings (mass, A*E, valve gain, breakaway forces, the
 * controller's model and step) and checks the cross-parameter limits. */
int config_finalize(struct accum_config *c, char *err, size_t errlen);

/* Which part a parameter sets: "line" (the controller and the daemon), "model" (the
 * controller's model of the plant) or "sim" (the simulated plant and run only). */
const char *param_group(const struct param_def *p);

/* What P takes, into BUF: its choices joined by SEP, "on<SEP>off", "text, < N <CHARS>", or
 * "MIN .. MAX unit". */
void param_range_text(const struct param_def *p, const char *sep, const char *chars, char *buf,
                      size_t len);

/* Prints every parameter with value, unit, range, live/restart, its part and help. */
void params_print(const struct accum_config *c, FILE *out);

const char *scenario_name(int s);

#endif
