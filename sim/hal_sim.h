/* hal_sim.h - the sim backend: binds every HAL device to the in-process plant, in lock-step on a
 * synthetic clock. Each tick: the loop's valve command is held, the clock's wait_until() advances
 * the plant to the deadline, then every sensor samples the plant through its model (sample rate,
 * latency, seeded Gaussian noise, quantisation). The same inputs give bit-identical outputs.
 */
#ifndef HAL_SIM_H
#define HAL_SIM_H

#include <stddef.h>
#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "plant.h"
#include "pq_valve.h"
#include "profile.h"

struct sensor_model {
    double rate_hz;    /* sampling rate; held between samples */
    double latency_s;  /* transport delay, rounded to whole ticks */
    double noise_sd;   /* standard deviation of the noise, SI units of the signal */
    double resolution; /* quantisation step, SI; 0 = none */
};

struct hal_sim_config {
    double tick_s;                 /* the loop period the clock advances by */
    struct sensor_model load_cell; /* N */
    struct sensor_model pressure;  /* Pa */
    struct sensor_model position;  /* m */
    struct sensor_model speed;     /* m/s, process and exit speed encoders */
    int load_cell_span;            /* 1..N, the span the load cell reads; 0 = the exit span */
    int pressure_at;               /* where the transducer sits: 0 cylinder, 1 valve port */
    uint64_t seed;                 /* noise seed */
    bool realtime;                 /* also pace to the wall clock */
    /* A fieldbus poll after the sensor, per signal (HAL_SIM_POLL_*): the controller sees the
     * reading as it was at the last poll, every 1/poll_hz s; 0 = read directly. */
    double poll_hz[7];
    /* A fieldbus stage after the sensor that hands each reading on this many ticks later
     * (0..HAL_SIM_DELAY_MAX; 0 = none), with its value and time as the sensor gave them: a CAN
     * sensor's TPDO answers the SYNC of one tick and is drained on the next, after the loop's
     * read, so the loop sees it 2 ticks on. Not with a poll on the same signal. */
    int delay_ticks[7];
    /* The valve's own pressure controller, for a valve written in p/Q (hal_valve_ops.write_pq):
     * it runs at its rate between the plant's steps, on its transducer at the valve port
     * (rate_hz 0: the valve has none, and write_pq fails). */
    struct pqv_params pq;
};

#define HAL_SIM_DELAY_MAX 8

enum {
    HAL_SIM_POLL_LOAD_CELL,
    HAL_SIM_POLL_PRESSURE,
    HAL_SIM_POLL_POSITION,
    HAL_SIM_POLL_VP,
    HAL_SIM_POLL_VE,
    HAL_SIM_POLL_VP_REF,
    HAL_SIM_POLL_VE_REF,
    HAL_SIM_POLL_COUNT
};

/* Ground truth for logs and tests (not visible to the controller). */
struct hal_sim_truth {
    double time_s;
    double x_c_m, v_c_mps;
    double t_loadcell_n; /* true tension of the load-cell span */
    double t_avg_n;      /* average span tension */
    double p_c_pa;
    double spool; /* actual spool position */
    double friction_n;
    double v_p_mps, v_e_mps, v_e_ref_mps, v_p_ref_mps;
    bool stuck;
};

struct hal_sim;

/* Validates the configuration and allocates everything the run needs (the only allocation).
 * Returns NULL with a message naming the bad value. The plant starts in equilibrium at x_c0_m and
 * p_c0_pa with the line at the profile's speed. */
struct hal_sim *hal_sim_create(const struct plant_params *pp, const struct profile *prof,
                               const struct hal_sim_config *cfg, double x_c0_m, double p_c0_pa,
                               char *err, size_t errlen);
void hal_sim_destroy(struct hal_sim *s);

/* Binds the HAL's devices to this simulation. */
void hal_sim_bind(struct hal_sim *s, struct hal *h);

void hal_sim_truth(const struct hal_sim *s, struct hal_sim_truth *out);
const struct plant_state *hal_sim_plant(const struct hal_sim *s);
/* The plant's parameters as the simulation runs them (with the friction scale applied). */
const struct plant_params *hal_sim_params(const struct hal_sim *s);

/* Long runs (the soak): a new line-speed profile from now on, its times absolute on the sim's
 * clock (so a profile built for t_start_s = now + lead starts its roll change lead s from now).
 * The process speed reference becomes prof->v_p_mps and the exit reference follows the new
 * profile from this tick; the drives follow both through their lag. Call between ticks. */
void hal_sim_set_profile(struct hal_sim *s, const struct profile *prof);
/* Scales the plant's friction, all of it, up and down (Coulomb, breakaway, viscous), to scale x
 * the friction the simulation was created with: a drift (wear, temperature) the controller is
 * not told of. Returns 0, or -1 (nothing changed) unless 0 < scale <= 10. Call between ticks. */
int hal_sim_set_friction_scale(struct hal_sim *s, double scale);
/* With cfg.realtime: pace the simulation from now on, as if it had been started now (for a plant
 * that waits, held in its initial state, before it runs). */
void hal_sim_repace(struct hal_sim *s);

#endif
