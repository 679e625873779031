/* plant.h - the nonlinear plant of the strip accumulator (Pagilla et al. 2001, seed 000), as
 * corrected in shared/notes/plant-model-notes.md. SI units throughout.
 *
 * States: carriage position x_c (m, 0 at the bottom stop, positive up) and velocity v_c; the
 * strip: either the average span tension t_c (model AVERAGE, eq. 14) or every span tension t_j
 * and idler roll speed w_j (model SPANS, eq. 2-3); cylinder pressure P_c (Pa, the same in both
 * cylinders); spool position x_v (fraction of full stroke) and its rate; the actual process
 * and exit speeds, which follow their references through the drives' first-order lag; the
 * LuGre bristle deflection z; the gas volume of an optional accumulator on the cylinder line.
 *
 *   M_c dv_c/dt = P_c A_cyl - M_c g - sum(t_j) - F_f
 *   AVERAGE: dt_c/dt = (AE/L) [(v_e - v_p)/N + v_c] - t_c v_c / L,   L = L_min + x_c
 *   SPANS:   dt_j/dt = (AER/L)(w_j - w_{j-1}) + (R/L)(t_{j-1} w_{j-1} - t_j w_j)
 *                      + (AE/L) v_c - t_j v_c / L
 *            J dw_j/dt = -B w_j + R (t_{j+1} - t_j),   w_0 = v_p / R, w_N = v_e / R
 *   (V_in + A_cyl x_c/2)/beta dP_c/dt = Q_c - C_m (P_c - P_r) - A_cyl v_c / 2 - q_acc / 2
 *   Q_c = K_q x_v sqrt(P_s - P_port) (x_v > 0),  K_q x_v sqrt(P_port - P_r) (x_v < 0)
 *
 * plant_advance() is deterministic: RK4 substeps of a length set by a rule of the parameters and
 * the span length (shortened where the idler-roll modes need it, and cut further for two periods
 * of the carriage-on-strip mode after a breakaway), and the instants where the carriage sticks
 * (also inside a substep whose end velocities do not show it), breaks away or reaches an end stop
 * located inside the substep.
 */
#ifndef PLANT_H
#define PLANT_H

#include <stddef.h>
#include <stdbool.h>

#include "gas.h"
#include "hydraulics.h"

#define PLANT_MAX_SPANS 64

enum plant_model { PLANT_AVERAGE, PLANT_SPANS };
enum friction_model { FRICTION_COULOMB, FRICTION_STRIBECK, FRICTION_LUGRE };

/* Friction referred to the carriage (N), separately for motion up and down.
 *  COULOMB:  kinetic F_c + F_v v; breakaway at F_s (static friction while stuck).
 *  STRIBECK: kinetic F_c + (F_s - F_c) exp(-(|v|/v_s)^delta) + F_v |v|: falls from the breakaway
 *            force to the Coulomb level over the Stribeck speed v_s; stuck as COULOMB.
 *  LUGRE:    Canudas de Wit et al. 1995: dz/dt = v - sigma0 |v| z / g(v),
 *            F = sigma0 z + sigma1 dz/dt + F_v v, g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2).
 *            No stuck mode: pre-sliding displacement and breakaway come out of the bristles. */
struct plant_friction {
    int model;                /* enum friction_model */
    double coulomb_up_n;      /* kinetic (Coulomb) friction moving up */
    double viscous_up_nspm;   /* viscous coefficient moving up, N per m/s */
    double static_up_n;       /* breakaway force to start moving up (>= coulomb_up_n) */
    double stribeck_up_mps;   /* Stribeck speed moving up */
    double coulomb_down_n;    /* kinetic friction moving down */
    double viscous_down_nspm; /* viscous coefficient moving down */
    double static_down_n;     /* breakaway force to start moving down */
    double stribeck_down_mps; /* Stribeck speed moving down */
    double stribeck_exp;      /* delta of the Stribeck curve (2 = Gaussian) */
    double lugre_sigma0_npm;  /* LuGre bristle stiffness */
    double lugre_sigma1_nspm; /* LuGre bristle damping */
};

struct plant_params {
    int model;                /* enum plant_model */
    int n_spans;              /* N, strip spans in the accumulator (<= PLANT_MAX_SPANS) */
    double m_c_kg;            /* carriage mass M_c */
    double g_mps2;            /* gravity */
    double a_cyl_m2;          /* rod-side area of one cylinder */
    double strip_ae_n;        /* strip section times modulus, A*E */
    double span_len_min_m;    /* span length with the carriage on its bottom stop */
    double travel_m;          /* carriage travel, bottom stop (x_c = 0) to top stop */
    double roll_radius_m;     /* R (SPANS) */
    double roll_inertia_kgm2; /* J of one idler roll (SPANS) */
    double bearing_nms;       /* B_j of one idler roll, N m per rad/s (SPANS) */
    double v_in_m3;           /* oil volume of one cylinder and its pipe at x_r = 0 */
    double beta_pa;           /* effective bulk modulus (oil + hose) */
    double c_m_m3ps_pa;       /* internal leakage coefficient C_m, m^3/s per Pa */
    double p_s_pa;            /* supply pressure */
    double p_r_pa;            /* return pressure */
    double k_q;               /* valve flow gain per cylinder: m^3/s per unit spool per sqrt(Pa) */
    double valve_fn_hz;       /* spool natural frequency */
    double valve_zeta;        /* spool damping ratio */
    double drive_tau_s;       /* first-order lag of the line drives behind their references */
    struct plant_friction fr;
    struct pipe_params pipe; /* valve-to-cylinder pipe losses */
    struct pump_params pump; /* supply pressure sag at high flow */
    struct gas_params gas;   /* gas-charged accumulator on the cylinder line */
    double substep_s;        /* longest integrator substep */
};

struct plant_state {
    double x_c_m;
    double v_c_mps;
    double t_c_n; /* average span tension (both models) */
    double p_c_pa;
    double x_v;                       /* spool position, fraction */
    double x_v_rate;                  /* spool rate, 1/s */
    double v_p_mps;                   /* actual process speed */
    double v_e_mps;                   /* actual exit speed */
    double z_m;                       /* LuGre bristle deflection */
    double v_gas_m3;                  /* accumulator gas volume */
    double t_span_n[PLANT_MAX_SPANS]; /* SPANS: t_1..t_N at [0..N-1] */
    double w_roll[PLANT_MAX_SPANS];   /* SPANS: idler speeds w_1..w_{N-1} at [0..N-2] */
    double t_upstream_n;              /* SPANS: tension of the strip entering span 1 */
    bool stuck;                       /* carriage held by static friction or an end stop */
    double time_s;
    double friction_n;    /* last friction force on the carriage, + opposes upward motion */
    double p_port_pa;     /* pressure at the valve port (cylinder pressure + pipe drop) */
    double q_valve_m3ps;  /* flow through the valve to one cylinder */
    unsigned long events; /* stick / breakaway / stop events so far */
    unsigned long substeps;
    double fine_until_s; /* substeps refined until this time (the swing after a breakaway) */
};

struct plant_input {
    double spool_cmd;   /* valve command, fraction of full spool, clamped to [-1, 1] */
    double v_p_ref_mps; /* process drive speed reference */
    double v_e_ref_mps; /* exit drive speed reference */
};

/* Checks every parameter; returns 0, or -1 and writes a message naming the value and limit. */
int plant_params_check(const struct plant_params *p, char *err, size_t errlen);

/* The carriage at rest at x_c with cylinder pressure p_c, the strip in equilibrium with it (in
 * SPANS with the bearing-friction gradient along the spans), the line running at v_line_mps,
 * the spool where it balances leakage and the accumulator charged to the line pressure. */
void plant_init_equilibrium(const struct plant_params *p, struct plant_state *s, double x_c_m,
                            double p_c_pa, double v_line_mps);

/* Advances the plant by dt_s with the inputs held. */
void plant_advance(const struct plant_params *p, struct plant_state *s,
                   const struct plant_input *in, double dt_s);

/* Net force on the carriage apart from friction: P_c A - M g - sum(t_j) (N). */
double plant_applied_force(const struct plant_params *p, const struct plant_state *s);

/* Tension of span j (1..N); in AVERAGE every span carries t_c. */
double plant_span_tension(const struct plant_params *p, const struct plant_state *s, int j);

/* Rate of change of the average tension (N/s) in state s. */
double plant_tension_rate(const struct plant_params *p, const struct plant_state *s);

/* Span length (m) at carriage position x_c. */
double plant_span_length(const struct plant_params *p, double x_c_m);

/* Flow into one cylinder through the valve (m^3/s) at spool x_v and cylinder pressure p_c, with
 * the pipe drop between valve port and cylinder and the pump's supply sag. *p_port_pa (if not
 * NULL) receives the valve port pressure. */
double plant_valve_flow(const struct plant_params *p, double x_v, double p_c_pa, double *p_port_pa);

/* Sliding friction (N, positive opposing upward motion) of the static models (COULOMB,
 * STRIBECK) at velocity v in direction dir (+1 up, -1 down). */
double plant_kinetic_friction(const struct plant_friction *f, int dir, double v_mps);

/* LuGre: bristle rate and friction force at deflection z and velocity v. */
void plant_lugre(const struct plant_friction *f, double z_m, double v_mps, double *zdot,
                 double *force_n);

/* The substep plant_advance() uses at carriage position x_c (s); a quarter of it for two periods
 * of the carriage-on-strip mode after a breakaway. */
double plant_substep(const struct plant_params *p, double x_c_m);

#endif
