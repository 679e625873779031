/* sim.h - `accumctl sim`: a scenario run closed loop against the simulated plant, with its CSV
 * log, summary (printed and JSON) and plot. */
#ifndef SIM_H
#define SIM_H

#include <stdbool.h>
#include <stdio.h>

#include "params.h"

struct sim_outputs {
    const char *csv_path; /* NULL: none */
    const char *json_path;
    const char *plot_path;
    bool realtime;
    bool rt; /* with realtime: accumctl run's real-time set-up (rt.*) before the loop */
    const char *events_path;                 /* the supervisor's event log, or NULL */
    const char *socket_path;                 /* the command socket (live tuning), or NULL */
    bool hmi;                                /* with socket_path: the HMI tags too (hmi.*) */
    int (*reload)(struct accum_config *out); /* SIGHUP with socket_path: the config again */
    const char *replay_path; /* --replay: the line's speeds from this log, or NULL */
    int bus; /* enum busrig_transport: the loop over the real protocol stacks, or 0 */

    double win_t0_s, win_t1_s; /* if win_t1_s > win_t0_s: mean tensions over this window */
    double pre_t0_s, pre_t1_s; /* and over this one (a reference before it) */
};

struct sim_summary {
    bool refused; /* after sim_run's -1: what it was given was refused, not the run failed */
    const char *scenario;
    const char *strategy;
    char polled[200];        /* the signals read as over Modbus (modbus.<signal>.enabled), or "" */
    char faults[200];        /* the faults the supervisor raised, or "" */
    char bus[800];           /* over the buses: what the rig did, or "" */
    char can[200];           /* the signals read as on CAN (can.<signal>.node), or "" */
    const char *final_state; /* the supervisor's state at the end */
    double t_ref_lbf;
    double peak_dev_lbf, rms_dev_lbf, peak_dev_pct, rms_dev_pct;
    double peak_dev_meas_lbf; /* the same against the load cell's (noisy) reading */
    double min_tension_lbf, max_tension_lbf;
    double max_pressure_psi, min_pressure_psi;
    double valve_saturated_s;
    double carriage_return_error_in;
    double carriage_max_rise_in;
    double window_start_s;            /* metrics from here (point A) to the end */
    double sim_seconds, wall_seconds; /* the plant's time run, and the wall clock's */
    double scenario_seconds;          /* the scenario's length */
    int stop_signal;                  /* SIGINT or SIGTERM if one cut the run short, else 0 */
    unsigned long ticks, plant_events, plant_substeps;
    double steady_rms_lbf;          /* RMS deviation while the carriage moves steadily (BC, EF) */
    unsigned long sticks_in_motion; /* the carriage sticking while the line asks it to move */
    double fc_up_est_lbf, fc_down_est_lbf; /* the controller's friction estimates at the end */
    double load_est_lbf;                   /* ... and its estimate of the load its model lacks */
    int n_rc;                              /* roll changes run */
    double rc_peak_lbf[PROFILE_MAX_ROLL_CHANGES]; /* peak deviation of each, A to the next A */
    double rc_rms_lbf[PROFILE_MAX_ROLL_CHANGES];
    double win_mean_meas_lbf, win_mean_true_lbf; /* means over the window asked for */
    double pre_mean_meas_lbf, pre_mean_true_lbf;
};

/* Runs the configured scenario. cfg must be finalized. Returns 0, or -1 with the message in err
 * and sum->refused: true when what it was given was refused (a bad configuration, an input
 * that cannot be read), false when the run failed. A SIGINT or SIGTERM (once sim_catch_signals is
 * in) ends the run at the next tick boundary, with everything written as at its end: the
 * return is 0 and sum->stop_signal names it. Each call makes its run's state and frees it, so
 * runs may follow one another in one process; a stop, though, is the process's, and the runs
 * after it stop at their first tick too. */
int sim_run(const struct accum_config *cfg, const struct sim_outputs *o, struct sim_summary *sum,
            char *err, size_t errlen);

/* The usage checks of the outputs, before anything is made: --hmi without --socket, a socket
 * path longer than a socket's address holds, --socket with the step scenario. 0, or -1 with the
 * message in err. sim_run makes them too. */
int sim_check_outputs(const struct accum_config *cfg, const struct sim_outputs *o, char *err,
                      size_t errlen);

/* SIGINT and SIGTERM stop the run, SIGHUP reloads (with socket_path; ignored without it): see
 * ctlsock_catch_signals. Called first thing by the program. */
void sim_catch_signals(void);
const char *sim_signal_name(int sig);

void sim_summary_print(const struct sim_summary *s, FILE *out);
int sim_summary_write_json(const struct sim_summary *s, const char *path, char *err, size_t errlen);

/* Writes a gnuplot script for the CSV and runs gnuplot to make the PNG. */
int sim_plot(const char *csv_path, const char *png_path, const char *title, char *err,
             size_t errlen);

#endif
