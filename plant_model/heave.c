/* heave.c - see heave.h. */
#include "heave.h"

#include <math.h>
#include <stdio.h>

enum { HX, HV, HYL, HVL, HG, HP, HN };

static double bench(const struct heave_params *p, double t, double *acc)
{
    double w = 2.0 * M_PI / p->base_period_s;
    if (acc)
        *acc = -p->base_amp_m * w * w * sin(w * t);
    return p->base_amp_m * sin(w * t);
}

static bool throttled(const struct heave_params *p)
{
    return gas_throttled(&p->gas);
}

static double rope(const struct heave_params *p, const struct heave_state *s, const double *y,
                   double y_b)
{
    double tip = y_b + y[HX];
    double other = p->load == HEAVE_ANCHORED ? s->anchor_m : y[HYL];
    double stretch = (tip - other) - s->rest_m;
    return stretch > 0.0 ? p->rope_k_npm * stretch : 0.0; /* a rope does not push */
}

static void deriv(const struct heave_params *p, const struct heave_state *s, double t,
                  const double *y, double *dy)
{
    const double g = 9.80665;
    double acc_b;
    double y_b = bench(p, t, &acc_b);
    double tension = rope(p, s, y, y_b);
    double pc = throttled(p) ? y[HP] : gas_pressure(&p->gas, y[HG]);
    dy[HX] = y[HV];
    dy[HV] = (pc * p->a_m2 - tension - p->c_nspm * y[HV]) / p->m_rod_kg - g - acc_b;
    if (p->load == HEAVE_MASS) {
        double m = (p->p_work_pa * p->a_m2 - p->m_rod_kg * g) / g;
        dy[HYL] = y[HVL];
        dy[HVL] = tension / m - g;
    } else {
        dy[HYL] = 0.0;
        dy[HVL] = 0.0;
    }
    double qv = p->active ? s->q_valve_m3ps : 0.0; /* held over the step */
    if (throttled(p)) {
        double q_out = -gas_throttle_flow(&p->gas, y[HP], y[HG]); /* accumulator -> cylinder */
        dy[HG] = q_out;
        dy[HP] = p->beta_pa / p->v_line_m3 * (q_out + qv - p->a_m2 * y[HV]);
    } else {
        dy[HG] = p->a_m2 * y[HV] - qv; /* the valve's oil takes the place of the gas's */
        dy[HP] = 0.0;
    }
}

static void load(const struct heave_state *s, double *y)
{
    y[HX] = s->x_m;
    y[HV] = s->v_mps;
    y[HYL] = s->y_l_m;
    y[HVL] = s->v_l_mps;
    y[HG] = s->v_gas_m3;
    y[HP] = s->p_cyl_pa;
}

/* The active controller, once per step (zero-order hold): bench velocity feedforward and a PI
 * on the rope tension; anti-windup by clamping the integrator to the valve's range. */
static void active_control(const struct heave_params *p, struct heave_state *s)
{
    double w = 2.0 * M_PI / p->base_period_s;
    double v_b = p->base_amp_m * w * cos(w * s->t_s);
    s->v_b_meas += p->dt_s / (p->mru_lag_s + p->dt_s) * (v_b - s->v_b_meas);
    double ff = -p->a_m2 * s->v_b_meas; /* the rod strokes against the bench */
    double e = s->t_ref_n - s->tension_n;
    /* Tension too low: add oil (it compresses the gas, the pressure rises); too high: let oil
     * out. */
    double fb = p->active_kp * e + s->integ;
    double q = ff + fb;
    double lim = p->active_q_max;
    if (q > lim)
        q = lim;
    else if (q < -lim)
        q = -lim;
    else
        s->integ += p->active_ki * e * p->dt_s;
    if (s->integ > lim)
        s->integ = lim;
    if (s->integ < -lim)
        s->integ = -lim;
    s->q_cmd = q;
    s->q_valve_m3ps += p->dt_s / (p->valve_lag_s + p->dt_s) * (q - s->q_valve_m3ps);
}

void heave_step(const struct heave_params *p, struct heave_state *s)
{
    double y[HN], k1[HN], k2[HN], k3[HN], k4[HN], yt[HN];
    double h = p->dt_s, t = s->t_s;
    if (p->active)
        active_control(p, s);
    load(s, y);
    deriv(p, s, t, y, k1);
    for (int i = 0; i < HN; i++)
        yt[i] = y[i] + 0.5 * h * k1[i];
    deriv(p, s, t + 0.5 * h, yt, k2);
    for (int i = 0; i < HN; i++)
        yt[i] = y[i] + 0.5 * h * k2[i];
    deriv(p, s, t + 0.5 * h, yt, k3);
    for (int i = 0; i < HN; i++)
        yt[i] = y[i] + h * k3[i];
    deriv(p, s, t + h, yt, k4);
    for (int i = 0; i < HN; i++)
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    if (y[HG] > p->gas.v0_m3)
        y[HG] = p->gas.v0_m3; /* the accumulator has run empty */
    s->t_s = t + h;
    s->x_m = y[HX];
    s->v_mps = y[HV];
    s->y_l_m = y[HYL];
    s->v_l_mps = y[HVL];
    s->v_gas_m3 = y[HG];
    s->p_cyl_pa = throttled(p) ? y[HP] : gas_pressure(&p->gas, y[HG]);
    s->y_b_m = bench(p, s->t_s, NULL);
    s->tension_n = rope(p, s, y, s->y_b_m);
}

void heave_init(const struct heave_params *p, struct heave_state *s)
{
    const double g = 9.80665;
    double t0 = p->p_work_pa * p->a_m2 - p->m_rod_kg * g;
    s->t_s = 0.0;
    s->x_m = 0.5 * p->stroke_m;
    /* The bench starts moving at Y w: the rod starts the other way so the rope's end stands
     * still, or the rod would ring on the rope (a stiff, nearly undamped mode) for the whole
     * run. */
    s->v_mps = -p->base_amp_m * 2.0 * M_PI / p->base_period_s;
    s->v_gas_m3 = gas_volume_at(&p->gas, p->p_work_pa);
    s->p_cyl_pa = p->p_work_pa;
    s->y_b_m = 0.0;
    /* Pretension: the rope stretched by T_0 / k at the start. */
    s->rest_m = 1.0;
    double tip = s->x_m;
    s->anchor_m = tip - s->rest_m - t0 / p->rope_k_npm;
    s->y_l_m = s->anchor_m;
    s->v_l_mps = 0.0;
    s->tension_n = t0;
    s->t_ref_n = t0;
    s->q_valve_m3ps = 0.0;
    s->integ = 0.0;
    s->v_b_meas = p->base_amp_m * 2.0 * M_PI / p->base_period_s;
    s->q_cmd = 0.0;
}

void heave_linearize(const struct heave_params *p, struct heave_linear *out)
{
    const double g = 9.80665;
    double vg = gas_volume_at(&p->gas, p->p_work_pa);
    out->k_gas_npm = gas_stiffness(&p->gas, p->p_work_pa, vg, p->a_m2);
    out->k_series_npm = out->k_gas_npm * p->rope_k_npm / (out->k_gas_npm + p->rope_k_npm);
    out->load_kg = (p->p_work_pa * p->a_m2 - p->m_rod_kg * g) / g;
    out->omega_n = sqrt(out->k_series_npm / out->load_kg);
    out->zeta = p->c_nspm / (2.0 * sqrt(out->k_series_npm * out->load_kg));
}

void heave_run(const struct heave_params *p, int cycles, int measure, struct heave_result *out,
               void (*sample)(void *user, const struct heave_state *s), void *user)
{
    struct heave_state s;
    heave_init(p, &s);
    long n = (long)llround(cycles * p->base_period_s / p->dt_s);
    long n0 = (long)llround((cycles - measure) * p->base_period_s / p->dt_s);
    double pmin = INFINITY, pmax = -INFINITY, tmin = INFINITY, tmax = -INFINITY;
    double xmin = INFINITY, xmax = -INFINITY, lmin = INFINITY, lmax = -INFINITY;
    double sp = 0, st = 0, sx = 0, sb = 0, spp = 0, sxx = 0, sbb = 0, spx = 0, spb = 0;
    long m = 0;
    for (long i = 0; i < n; i++) {
        heave_step(p, &s);
        if (sample)
            sample(user, &s);
        if (i < n0)
            continue;
        double pc = s.p_cyl_pa, tn = s.tension_n, x = s.x_m, yb = s.y_b_m, yl = s.y_l_m;
        pmin = fmin(pmin, pc);
        pmax = fmax(pmax, pc);
        tmin = fmin(tmin, tn);
        tmax = fmax(tmax, tn);
        xmin = fmin(xmin, x);
        xmax = fmax(xmax, x);
        lmin = fmin(lmin, yl);
        lmax = fmax(lmax, yl);
        sp += pc;
        st += tn;
        sx += x;
        sb += yb;
        spp += pc * pc;
        sxx += x * x;
        sbb += yb * yb;
        spx += pc * x;
        spb += pc * yb;
        m++;
    }
    double mp = sp / m, mx = sx / m, mb = sb / m;
    double vp = spp / m - mp * mp, vx = sxx / m - mx * mx, vb = sbb / m - mb * mb;
    out->p_mean_pa = mp;
    out->p_ripple_pa = 0.5 * (pmax - pmin);
    out->t_mean_n = st / m;
    out->t_ripple_n = 0.5 * (tmax - tmin);
    out->x_ripple_m = 0.5 * (xmax - xmin);
    out->y_l_ripple_m = 0.5 * (lmax - lmin);
    out->corr_p_x = (spx / m - mp * mx) / sqrt(vp * vx);
    out->corr_p_yb = (spb / m - mp * mb) / sqrt(vp * vb);
}
