/* hydraulics.h - pipe losses between the valve and the cylinders (seed 000, sec. III.A) and the
 * supply of a pressure-compensated pump. SI units.
 *
 * Each pipe leg: Darcy-Weisbach with the friction factor f = 64/Re (laminar, Hagen-Poiseuille)
 * below Re = 2000, Blasius f = 0.316 Re^-0.25 above 4000, linear between; fittings as a K
 * factor, i.e. an equivalent length L_e = K D / f:
 *     dP = (f L / D + K) rho v^2 / 2
 * The valve-to-tee leg (A -> X) carries both cylinders' flow, each tee-to-cylinder leg one. */
#ifndef HYDRAULICS_H
#define HYDRAULICS_H

#include <stdbool.h>

struct pipe_leg {
    double length_m;   /* straight length */
    double k_fittings; /* sum of the K factors of its elbows and tees */
    /* derived by pipe_prepare(): dP = c_lin q + c_k q^2 when laminar, c_turb f(Re) q^2 ... */
    double c_lin;   /* laminar: 128 mu L / (pi D^4), Pa s/m^3 */
    double c_k;     /* fittings: K rho / (2 A^2), Pa s^2/m^6 */
    double c_dyn_l; /* straight pipe: (L/D) rho / (2 A^2), times f */
};

struct pipe_params {
    bool enabled;           /* false: no pipe loss in the dynamics */
    double diameter_m;      /* inner diameter */
    double rho_kgpm3;       /* oil density */
    double mu_pas;          /* absolute viscosity */
    struct pipe_leg common; /* valve (A) to tee (X): both cylinders' flow */
    struct pipe_leg branch; /* tee (X) to one cylinder */
    double c_re;            /* derived: Re = c_re q */
    bool prepared;          /* pipe_prepare() has run on these values */
};

/* Computes the derived coefficients; call after changing any pipe parameter. */
void pipe_prepare(struct pipe_params *p);

struct pipe_leg_result {
    double q_m3ps;    /* flow in the leg */
    double v_mps;     /* mean velocity */
    double re;        /* Reynolds number */
    double f;         /* Darcy friction factor */
    double l_equiv_m; /* equivalent length of the fittings, K D / f */
    double dp_pa;     /* pressure drop (>= 0) */
};

/* Drop along one leg at flow magnitude q (m^3/s). */
void pipe_leg_drop(const struct pipe_params *p, const struct pipe_leg *leg, double q_m3ps,
                   struct pipe_leg_result *out);

/* Signed drop from the valve port to one cylinder for a flow q_cyl into that cylinder (negative:
 * out of it): P_port - P_cyl. 0 when the pipe is disabled. */
double pipe_drop_to_cylinder(const struct pipe_params *p, double q_cyl_m3ps);

/* Darcy friction factor at Reynolds number re (laminar - blend - Blasius). */
double pipe_friction_factor(double re);

struct pump_params {
    double sag_pa_per_m3ps; /* supply pressure lost per m^3/s above the knee (0 = ideal) */
    double q_knee_m3ps;     /* total flow up to which the compensator holds pressure */
};

/* Supply pressure at total pump flow q_total (>= 0). */
double pump_supply(const struct pump_params *pu, double p_s_pa, double q_total_m3ps);

#endif
