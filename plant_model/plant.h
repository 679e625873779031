/* plant.h - averaged nonlinear plant of the strip accumulator (Pagilla et al. 2001, seed 000),
 * as corrected in shared/notes/plant-model-notes.md. SI units throughout.
 *
 * States: carriage position x_c (m, 0 at the bottom stop, positive up), carriage velocity v_c,
 * average span tension t_c (N), cylinder pressure P_c (Pa, the same in both cylinders), spool
 * position x_v (fraction of full stroke, -1..1) and its rate, and the actual process and exit
 * speeds (m/s), which follow their references through the drives' first-order lag.
 *
 *   dx_c/dt = v_c
 *   M_c dv_c/dt = P_c A_cyl - M_c g - N t_c - F_f(v_c)
 *   dt_c/dt = (AE/L) [(v_e - v_p)/N + v_c] - t_c v_c / L,   L = span length = L_min + x_c
 *   (V_in + A_cyl x_c/2)/beta dP_c/dt = Q_c - C_m (P_c - P_r) - A_cyl v_c / 2
 *   Q_c = K_q x_v sqrt(P_s - P_c) (x_v > 0),  K_q x_v sqrt(P_c - P_r) (x_v < 0)
 *
 * plant_advance() is deterministic: a fixed number of RK4 substeps, and the instants where the
 * carriage sticks, breaks away or reaches an end stop located inside the substep.
 */
#ifndef PLANT_H
#define PLANT_H

#include <stdbool.h>

#include "hydraulics.h"

/* Friction referred to the carriage (N), separately for motion up and down. */
struct plant_friction {
    double coulomb_up_n;      /* kinetic (Coulomb) friction moving up */
    double viscous_up_nspm;   /* viscous coefficient moving up, N per m/s */
    double static_up_n;       /* breakaway force to start moving up (>= coulomb_up_n) */
    double coulomb_down_n;    /* kinetic friction moving down */
    double viscous_down_nspm; /* viscous coefficient moving down */
    double static_down_n;     /* breakaway force to start moving down */
};

struct plant_params {
    int n_spans;           /* N, strip spans in the accumulator */
    double m_c_kg;         /* carriage mass M_c */
    double g_mps2;         /* gravity */
    double a_cyl_m2;       /* rod-side area of one cylinder */
    double strip_ae_n;     /* strip section times modulus, A*E */
    double span_len_min_m; /* span length with the carriage on its bottom stop */
    double travel_m;       /* carriage travel, bottom stop (x_c = 0) to top stop */
    double v_in_m3;        /* oil volume of one cylinder and its pipe at x_r = 0 */
    double beta_pa;        /* effective bulk modulus (oil + hose) */
    double c_m_m3ps_pa;    /* internal leakage coefficient C_m, m^3/s per Pa */
    double p_s_pa;         /* supply pressure */
    double p_r_pa;         /* return pressure */
    double k_q;            /* valve flow gain per cylinder: m^3/s per unit spool per sqrt(Pa) */
    double valve_fn_hz;    /* spool natural frequency */
    double valve_zeta;     /* spool damping ratio */
    double drive_tau_s;    /* first-order lag of the line drives behind their references */
    struct plant_friction fr;
    struct pipe_params pipe; /* valve-to-cylinder pipe losses */
    struct pump_params pump; /* supply pressure sag at high flow */
    double substep_s;        /* integrator substep; plant_advance() splits its interval */
};

struct plant_state {
    double x_c_m;
    double v_c_mps;
    double t_c_n;
    double p_c_pa;
    double x_v;      /* spool position, fraction */
    double x_v_rate; /* spool rate, 1/s */
    double v_p_mps;  /* actual process speed */
    double v_e_mps;  /* actual exit speed */
    bool stuck;      /* carriage held by static friction or an end stop */
    double time_s;
    double friction_n;    /* last friction force on the carriage, + opposes upward motion */
    double p_port_pa;     /* pressure at the valve port (cylinder pressure + pipe drop) */
    double q_valve_m3ps;  /* flow through the valve to one cylinder */
    unsigned long events; /* stick / breakaway / stop events so far */
};

struct plant_input {
    double spool_cmd;   /* valve command, fraction of full spool, clamped to [-1, 1] */
    double v_p_ref_mps; /* process drive speed reference */
    double v_e_ref_mps; /* exit drive speed reference */
};

/* Checks every parameter; returns 0, or -1 and writes a message naming the value and limit. */
int plant_params_check(const struct plant_params *p, char *err, unsigned errlen);

/* The carriage at rest at x_c with cylinder pressure p_c, the strip in equilibrium with it,
 * the line running at v_line_mps and the spool where it balances leakage. */
void plant_init_equilibrium(const struct plant_params *p, struct plant_state *s, double x_c_m,
                            double p_c_pa, double v_line_mps);

/* Advances the plant by dt_s (a whole number of substeps, rounded up) with the inputs held. */
void plant_advance(const struct plant_params *p, struct plant_state *s,
                   const struct plant_input *in, double dt_s);

/* Net force on the carriage apart from friction: P_c A - M g - N t_c (N). */
double plant_applied_force(const struct plant_params *p, const struct plant_state *s);

/* Rate of change of the average tension (N/s) in state s, eq. (14) corrected. */
double plant_tension_rate(const struct plant_params *p, const struct plant_state *s);

/* Span length (m) at carriage position x_c. */
double plant_span_length(const struct plant_params *p, double x_c_m);

/* Flow into one cylinder through the valve (m^3/s) at spool x_v and cylinder pressure p_c, with
 * the pipe drop between valve port and cylinder and the pump's supply sag. *p_port_pa (if not
 * NULL) receives the valve port pressure. */
double plant_valve_flow(const struct plant_params *p, double x_v, double p_c_pa, double *p_port_pa);

/* Kinetic friction (N, opposing motion: positive for upward motion) at velocity v in the
 * direction dir (+1 up, -1 down). */
double plant_kinetic_friction(const struct plant_friction *f, int dir, double v_mps);

#endif
