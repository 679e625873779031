/* gas.c - see gas.h. */
#include "gas.h"

#include <math.h>

double gas_pressure(const struct gas_params *g, double v_g_m3)
{
    if (v_g_m3 >= g->v0_m3)
        return g->precharge_pa;
    return g->precharge_pa * pow(g->v0_m3 / v_g_m3, g->n);
}

double gas_volume_at(const struct gas_params *g, double p_pa)
{
    if (p_pa <= g->precharge_pa)
        return g->v0_m3;
    return g->v0_m3 * pow(g->precharge_pa / p_pa, 1.0 / g->n);
}

double gas_compliance(const struct gas_params *g, double p_line_pa, double v_g_m3)
{
    if (p_line_pa < g->precharge_pa && v_g_m3 >= g->v0_m3)
        return 0.0;
    double p = p_line_pa > g->precharge_pa ? p_line_pa : g->precharge_pa;
    return v_g_m3 / (g->n * p);
}

bool gas_throttled(const struct gas_params *g)
{
    return g->k_in > 0.0 || g->k_out > 0.0;
}

double gas_throttle_flow(const struct gas_params *g, double p_line_pa, double v_g_m3)
{
    double dp = p_line_pa - gas_pressure(g, v_g_m3);
    if (dp >= 0.0)
        return g->k_in * sqrt(dp);
    if (v_g_m3 >= g->v0_m3)
        return 0.0; /* empty: nothing to give */
    return -g->k_out * sqrt(-dp);
}

double gas_stiffness(const struct gas_params *g, double p_pa, double v_g_m3, double a_m2)
{
    return g->n * p_pa * a_m2 * a_m2 / v_g_m3;
}

double gas_index_from_pair(double p0, double v0, double p1, double v1)
{
    return log(p1 / p0) / log(v0 / v1);
}

double gas_amplification(double lambda, double zeta)
{
    double tz = 2.0 * zeta * lambda;
    double a = 1.0 - lambda * lambda;
    return sqrt((1.0 + tz * tz) / (a * a + tz * tz));
}
