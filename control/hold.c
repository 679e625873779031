/* hold.c - see hold.h. */
#include "hold.h"

#include <math.h>

void hold_reset(struct hold_state *s)
{
    s->int_ns = 0.0;
    s->rate_pas = 0.0;
    s->u_last = 0.0;
}

/* The carriage's speed the line asks for, (v_p - v_e)/N from the drives' references; 0 without
 * fresh references. */
static double hold_motion(const struct hold_coef *c, const struct hold_in *in)
{
    if (in->v_ref_ok && isfinite(in->v_p_ref_mps) && isfinite(in->v_e_ref_mps))
        return (in->v_p_ref_mps - in->v_e_ref_mps) / c->model.n_spans;
    return 0.0;
}

/* The pressure rate: the reference's smooth part's, plus the tension loop's while the load cell
 * is good and the carriage moves. */
static void hold_rate_step(const struct hold_coef *c, struct hold_state *s,
                           const struct hold_in *in)
{
    double dt = c->dt_s;
    s->rate_pas = isfinite(in->dp_base_pas) ? in->dp_base_pas : 0.0;
    double w = 2.0 * M_PI * c->trim_hz;
    double g = c->model.a_cyl_m2 / c->model.n_spans; /* N of tension per Pa */
    if (!(w > 0.0) || !(g > 0.0) || !(dt > 0.0) || !in->t_ok ||
        fabs(hold_motion(c, in)) < c->rest_v_mps)
        return;
    double e = c->t_ref_n - in->t_meas_n;
    /* Anti-windup: no integration further into a spool stop. */
    bool wind = (s->u_last >= 1.0 && e > 0.0) || (s->u_last <= -1.0 && e < 0.0);
    double i = wind ? s->int_ns : s->int_ns + e * dt;
    double r = (2.0 * w * e + w * w * i) / g;
    if (!isfinite(r))
        return;
    s->int_ns = i;
    s->rate_pas += r;
}

double hold_spool(const struct hold_coef *c, const struct hold_state *s, const struct hold_in *in)
{
    const struct ctl_model *m = &c->model;
    double p = in->p_pa;
    if (!isfinite(p))
        return c->failsafe_spool;
    double v_c = hold_motion(c, in);
    double vol = ctl_oil_volume(m, in->x_ok && isfinite(in->x_c_m) ? in->x_c_m : 0.0);
    double q = m->c_m * (p - m->p_r_pa) + m->a_cyl_m2 * 0.5 * v_c +
               vol / m->beta_pa * s->rate_pas; /* into each cylinder, m^3/s */
    if (!(ctl_valve_drop(m, p, q >= 0.0) > 0.0))
        return c->failsafe_spool;
    double u = ctl_valve_spool(m, q, p, m->k_q, 0.0, 1.0);
    return u > 1.0 ? 1.0 : (u < -1.0 ? -1.0 : u);
}

void hold_step(const struct hold_coef *c, struct hold_state *s, const struct hold_in *in,
               struct hold_out *out)
{
    hold_rate_step(c, s, in);
    s->u_last = hold_spool(c, s, in);
    out->spool_cmd = s->u_last;
    out->rate_pas = s->rate_pas;
    out->v_c_mps = hold_motion(c, in);
}
