/* hydraulics.c - see hydraulics.h. */
#include "hydraulics.h"

#include <math.h>

double pipe_friction_factor(double re)
{
    if (re <= 0.0)
        return 0.0;
    if (re <= 2000.0)
        return 64.0 / re;
    double f_turb = 0.316 * pow(re < 4000.0 ? 4000.0 : re, -0.25);
    if (re >= 4000.0)
        return f_turb;
    double w = (re - 2000.0) / 2000.0; /* transition: blend so the law has no jump */
    return (1.0 - w) * (64.0 / 2000.0) + w * f_turb;
}

static void leg_prepare(const struct pipe_params *p, struct pipe_leg *leg)
{
    double d = p->diameter_m;
    double area = M_PI * 0.25 * d * d;
    leg->c_lin = 128.0 * p->mu_pas * leg->length_m / (M_PI * d * d * d * d);
    leg->c_k = leg->k_fittings * p->rho_kgpm3 / (2.0 * area * area);
    leg->c_dyn_l = (leg->length_m / d) * p->rho_kgpm3 / (2.0 * area * area);
}

void pipe_prepare(struct pipe_params *p)
{
    double d = p->diameter_m;
    double area = M_PI * 0.25 * d * d;
    p->c_re = p->rho_kgpm3 * d / (p->mu_pas * area);
    leg_prepare(p, &p->common);
    leg_prepare(p, &p->branch);
    p->prepared = true;
}

/* Drop along a leg for flow magnitude q >= 0. Laminar flow needs no friction factor:
 * f L/D rho v^2/2 with f = 64/Re is c_lin q. */
static double leg_dp(const struct pipe_params *p, const struct pipe_leg *leg, double q)
{
    double re = p->c_re * q;
    if (re <= 2000.0)
        return (leg->c_lin + leg->c_k * q) * q;
    return (pipe_friction_factor(re) * leg->c_dyn_l + leg->c_k) * q * q;
}

void pipe_leg_drop(const struct pipe_params *p, const struct pipe_leg *leg, double q_m3ps,
                   struct pipe_leg_result *out)
{
    double q = fabs(q_m3ps);
    double area = M_PI * 0.25 * p->diameter_m * p->diameter_m;
    double v = q / area;
    double re = p->rho_kgpm3 * v * p->diameter_m / p->mu_pas;
    double f = pipe_friction_factor(re);
    double dyn = 0.5 * p->rho_kgpm3 * v * v;
    out->q_m3ps = q;
    out->v_mps = v;
    out->re = re;
    out->f = f;
    out->l_equiv_m = f > 0.0 ? leg->k_fittings * p->diameter_m / f : 0.0;
    out->dp_pa = (f * leg->length_m / p->diameter_m + leg->k_fittings) * dyn;
}

double pipe_drop_to_cylinder(const struct pipe_params *p, double q_cyl_m3ps)
{
    if (!p->enabled || q_cyl_m3ps == 0.0)
        return 0.0;
    double q = fabs(q_cyl_m3ps);
    double dp = leg_dp(p, &p->common, 2.0 * q) + leg_dp(p, &p->branch, q);
    return q_cyl_m3ps > 0.0 ? dp : -dp;
}

double pump_supply(const struct pump_params *pu, double p_s_pa, double q_total_m3ps)
{
    double over = q_total_m3ps - pu->q_knee_m3ps;
    if (pu->sag_pa_per_m3ps <= 0.0 || over <= 0.0)
        return p_s_pa;
    return p_s_pa - pu->sag_pa_per_m3ps * over;
}
