/* gas.h - a gas-charged hydraulic accumulator as an air spring (seed 001). SI units.
 *
 * Sign convention (ours; the paper's v1 = v0 + x A is loose): V_g is the gas volume, V_0 the
 * gas volume at the precharge p_0, when the accumulator holds no oil. Oil pushed in compresses
 * the gas: V_g = V_0 - V_oil, and the polytropic law p V_g^n = p_0 V_0^n gives
 *     p = p_0 (V_0 / V_g)^n,   stiffness on a cylinder of area A: k = n p A^2 / V_g.
 * Below the precharge the accumulator is empty (V_g = V_0) and holds whatever pressure the line
 * has without taking or giving oil.
 * The accumulator connects to a line either directly (its pressure is the line's: it adds the
 * compliance V_g / (n p)) or through a throttle: a turbulent orifice q = k sqrt|dp|, with its own
 * conductance each way (a one-way throttle valve: throttled one way, nearly free the other). */
#ifndef GAS_H
#define GAS_H

#include <stdbool.h>

struct gas_params {
    bool enabled;
    double precharge_pa; /* p_0 */
    double v0_m3;        /* gas volume at the precharge (the accumulator's size) */
    double n;            /* polytropic index (1 isothermal, 1.4 adiabatic for nitrogen) */
    double k_in;         /* throttle conductance into the accumulator, m^3/s per sqrt(Pa); 0 with
                            k_out = 0: connected directly */
    double k_out;        /* throttle conductance out of the accumulator */
};

/* Gas pressure at gas volume v_g (<= v0). */
double gas_pressure(const struct gas_params *g, double v_g_m3);

/* Gas volume at pressure p: V_0 (p_0/p)^(1/n) above the precharge, else V_0. */
double gas_volume_at(const struct gas_params *g, double p_pa);

/* Compliance dV_oil/dp (m^3/Pa) of a directly connected accumulator at line pressure p and gas
 * volume v_g: V_g / (n p) while it holds oil, 0 when empty and below the precharge. */
double gas_compliance(const struct gas_params *g, double p_line_pa, double v_g_m3);

/* Oil flow into a throttled accumulator (negative: out) from a line at p_line. */
double gas_throttle_flow(const struct gas_params *g, double p_line_pa, double v_g_m3);

/* True when connected through a throttle rather than directly. */
bool gas_throttled(const struct gas_params *g);

/* Stiffness of the gas spring on a cylinder of area a at pressure p and gas volume v_g. */
double gas_stiffness(const struct gas_params *g, double p_pa, double v_g_m3, double a_m2);

/* Polytropic index from two states, eq. (8): n = ln(p1/p0) / ln(v0/v1). */
double gas_index_from_pair(double p0, double v0, double p1, double v1);

/* Base-excitation amplification factor, eq. (2), at frequency ratio lambda and damping zeta. */
double gas_amplification(double lambda, double zeta);

#endif
