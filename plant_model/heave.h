/* heave.h - the passive heave-compensation rig of seed 001 (Xu, Li, Chen): a cylinder on a
 * heaving bench whose chamber is connected to a gas-charged accumulator (directly, or through the
 * rig's one-way throttle valve), its rod holding a wire rope. SI units.
 *
 * Vertical, up positive. The bench moves y_b = Y sin(2 pi t / T). The rod extends x out of the
 * cylinder; its tip is at y_b + x. The chamber's oil comes from the accumulator, so extending
 * expands the gas: dV_g = A dx (direct connection), and p = p_0 (V_0 / V_g)^n falls.
 *   rod:  m_r (y_b'' + x'') = p A - T - c x' - m_r g
 *   rope: T = k_r max(0, stretch), stretch = (tip - other end) - rest length
 *   ANCHORED: the rope's other end is fixed (the rig's test: the cylinder strokes against the
 *             bench so the rope keeps its tension);
 *   MASS:     it carries a hanging load M, M y_L'' = T - M g (base excitation, eq. 1-2).
 * The working point: pressure p_work at mid-stroke sets the rope's pretension (anchored) or the
 * load (mass), T_0 = p_work A - m_r g. */
#ifndef HEAVE_H
#define HEAVE_H

#include <stddef.h>
#include <stdbool.h>

#include "gas.h"

enum heave_load { HEAVE_ANCHORED, HEAVE_MASS };

struct heave_params {
    int load;              /* enum heave_load */
    double a_m2;           /* piston area (100 mm bore: 0.0078 m^2) */
    double m_rod_kg;       /* piston and rod, m_t */
    double c_nspm;         /* cylinder damping c */
    double rope_k_npm;     /* wire-rope stiffness */
    double p_work_pa;      /* working pressure at mid-stroke */
    double stroke_m;       /* cylinder stroke; the rod starts at mid-stroke */
    double v_line_m3;      /* oil between throttle and piston (compressible when throttled) */
    double beta_pa;        /* oil bulk modulus */
    struct gas_params gas; /* the accumulator (enabled is ignored: always connected) */
    double base_amp_m;     /* bench amplitude Y */
    double base_period_s;  /* bench period T */
    double dt_s;           /* integration step */
    /* The active controller: a valve adds flow to the chamber-and-accumulator node. Feedforward
     * of the bench velocity (the flow that strokes the cylinder against the bench, so the
     * accumulator need not) plus a PI on the rope tension (flow per newton). */
    bool active;
    double active_kp;    /* m^3/s per N of tension error */
    double active_ki;    /* m^3/s per N s */
    double active_q_max; /* valve flow limit, m^3/s */
    double mru_lag_s;    /* the bench velocity comes from a motion reference unit: lag */
    double valve_lag_s;  /* the valve's flow follows its command with this lag */
};

struct heave_state {
    double t_s;
    double x_m, v_mps;     /* rod extension and its rate */
    double y_l_m, v_l_mps; /* load position and velocity (MASS) */
    double v_gas_m3;       /* gas volume */
    double p_cyl_pa;       /* cylinder pressure (= gas pressure when direct) */
    double rest_m;         /* rope rest length (tip to anchor or load) */
    double anchor_m;       /* anchor height (ANCHORED) */
    double tension_n;      /* rope tension, last step */
    double y_b_m;          /* bench position, last step */
    double q_valve_m3ps;   /* active: valve flow into the chamber, last step */
    double integ;          /* active: PI integrator */
    double t_ref_n;        /* active: tension set-point (the working tension) */
    double v_b_meas;       /* active: the MRU's bench velocity */
    double q_cmd;          /* active: the valve command */
};

int heave_params_check(const struct heave_params *p, char *err, size_t errlen);
void heave_init(const struct heave_params *p, struct heave_state *s);
void heave_step(const struct heave_params *p, struct heave_state *s);

/* Linear model at the working point: gas stiffness, rope in series, natural frequency of the
 * hanging load (MASS) and its damping ratio. */
struct heave_linear {
    double k_gas_npm, k_series_npm, load_kg, omega_n, zeta;
};
void heave_linearize(const struct heave_params *p, struct heave_linear *out);

/* Runs `cycles` bench periods and measures the last `measure` of them. */
struct heave_result {
    double p_mean_pa, p_ripple_pa; /* mean and half peak-to-peak */
    double t_mean_n, t_ripple_n;
    double x_ripple_m, y_l_ripple_m; /* rod stroke and load motion, half peak-to-peak */
    double corr_p_x;                 /* correlation of pressure with rod displacement */
    double corr_p_yb;                /* ... with the bench displacement */
};
void heave_run(const struct heave_params *p, int cycles, int measure, struct heave_result *out,
               void (*sample)(void *user, const struct heave_state *s), void *user);

#endif
