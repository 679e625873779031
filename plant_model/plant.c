/* plant.c - the accumulator plant and its hybrid fixed-step integrator.
 *
 * How sticking is handled in a fixed-step integrator
 * ---------------------------------------------------
 * Coulomb friction with breakaway is discontinuous at v_c = 0, and an RK4 step that straddles a
 * velocity reversal or a breakaway integrates the wrong force for part of the step. With the
 * static friction models (COULOMB, STRIBECK) the plant therefore runs as a hybrid system with
 * two modes:
 *   - STUCK: x_c and v_c are frozen; tension, pressure, spool and drives still evolve. Static
 *     friction supplies whatever force holds the carriage, up to the breakaway limit in the
 *     direction the applied force pushes (static_up_n when pushing up, static_down_n down). An
 *     end stop is a static friction that never lets go in the direction of the stop.
 *   - SLIP in a direction dir (+1 up, -1 down): the sliding friction of that direction opposes
 *     the motion. Its sign is fixed by the mode, not by the sign of the stage velocity inside
 *     RK4, so each RK4 step integrates a smooth right-hand side.
 * Each substep is integrated in the current mode. If the result crosses a switching surface
 * (the breakaway margin turns positive while stuck; v_c changes sign or x_c passes a stop while
 * slipping), the crossing instant is located inside the substep by regula falsi on the
 * switching function (a fixed number of iterations, so the arithmetic is the same on every run),
 * the state is integrated exactly to that instant, the mode switched (v_c = 0 on sticking, the
 * carriage placed on the stop), and the rest of the substep integrated in the new mode. Locating
 * the instant matters: while stuck, the strip loses about 10 lbf per 0.1 ms at roll-change speeds,
 * so a switch rounded to the step would move the tension peak by several lbf.
 * A slipping carriage can also come to rest inside a substep whose end velocities (along the
 * direction of motion) are both positive: the strip's spring would speed it up again, but once at
 * rest static friction holds it. Near a minimum the velocity is convex, and a substep is short
 * against the period of the fastest mode, so over a substep that touches zero the velocity lies
 * above its tangent at the start: only a substep whose initial deceleration, held, would reach
 * rest within it can touch zero; on the steady path that test is one comparison. For such a
 * substep the velocity is fitted by the cubic Hermite of its end values and slopes; if the cubic
 * dips below zero, the state integrated to the cubic's minimum brackets the first zero, which is
 * located as above, and the carriage sticks there.
 * Whether a swing of the velocity just reaches zero decides between no stick and a stick, after
 * which each span loses about (breakaway - Coulomb)/N of tension before the carriage breaks away
 * again. A breakaway releases that excess into the lightly damped carriage-on-strip mode, and the
 * swings of the next periods decide whether the carriage comes back to rest; the rule's substep
 * leaves their minima too coarse for that decision. So for FINE_PERIODS periods of the mode after
 * a breakaway the substep is cut to 1/FINE_SPLIT of the rule's, and halving the step no longer
 * changes the decision. The refinement follows from the state alone, so runs stay bit-identical.
 * LuGre is a smooth dynamic model (its bristle state carries the stiction), so with it the
 * carriage is only ever held by the end stops.
 */
#include "plant.h"

#include <math.h>
#include <stdio.h>

enum { IX, IV, IP, IXV, IXVR, IVP, IVE, IZ, IG, IT0 };
#define NY_MAX (IT0 + 2 * PLANT_MAX_SPANS)

#define MAX_EVENTS_PER_SUBSTEP 8
#define LOCATE_ITERS           6
/* After a breakaway: FINE_PERIODS periods of the carriage-on-strip mode in substeps of
 * 1/FINE_SPLIT of the rule's (see the header comment). */
#define FINE_SPLIT   4
#define FINE_PERIODS 2.0

/* What the right-hand side needs besides the state. */
struct ctx {
    const struct plant_params *p;
    const struct plant_input *in;
    double t_up; /* SPANS: tension entering span 1 */
    int nt;      /* tension states */
    int ny;      /* all states */
    bool lugre;
};

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

double plant_span_length(const struct plant_params *p, double x_c_m)
{
    return p->span_len_min_m + x_c_m;
}

static double orifice(const struct plant_params *p, double xv, double p_port_pa, double p_s_pa)
{
    /* Orifice flow (22)-(23); a signed square root keeps the law defined (reverse flow) if the
     * port pressure ever passes the supply or falls below the return pressure. */
    double dp = xv >= 0.0 ? p_s_pa - p_port_pa : p_port_pa - p->p_r_pa;
    double root = dp >= 0.0 ? sqrt(dp) : -sqrt(-dp);
    return p->k_q * xv * root;
}

double plant_valve_flow(const struct plant_params *p, double x_v, double p_c_pa, double *p_port_pa)
{
    double xv = clampd(x_v, -1.0, 1.0);
    double p_s = p->p_s_pa;
    double port = p_c_pa;
    if (p->pipe.enabled && p->pump.sag_pa_per_m3ps <= 0.0 && xv != 0.0) {
        /* While both legs are laminar the pipe drop is a q + b q^2 (a: Hagen-Poiseuille, b: the
         * fittings), and q^2 = K^2 x_v^2 (dP_valve - a|q| - b q^2) is a quadratic in |q|:
         * solved exactly, one square root instead of the fixed-point passes. */
        const struct pipe_params *pp = &p->pipe;
        double dp0 = xv > 0.0 ? p_s - p_c_pa : p_c_pa - p->p_r_pa;
        if (dp0 > 0.0) {
            double a = 2.0 * pp->common.c_lin + pp->branch.c_lin;
            double b = 4.0 * pp->common.c_k + pp->branch.c_k;
            double k2 = p->k_q * p->k_q * xv * xv;
            double qa = 1.0 + k2 * b, qb = k2 * a, qc = -k2 * dp0;
            double mag = 2.0 * -qc / (qb + sqrt(qb * qb - 4.0 * qa * qc)); /* stable root */
            if (pp->c_re * 2.0 * mag <= 2000.0) {
                double q = xv > 0.0 ? mag : -mag;
                if (p_port_pa)
                    *p_port_pa = p_c_pa + (xv > 0.0 ? 1.0 : -1.0) * (a + b * mag) * mag;
                return q;
            }
        }
    }
    double q = orifice(p, xv, p_c_pa, p_s);
    if (p->pipe.enabled || p->pump.sag_pa_per_m3ps > 0.0) {
        /* The port pressure depends on the flow through the pipe, and the flow on the port
         * pressure: four fixed-point passes (turbulent flow or pump sag only; the laminar case
         * is solved above). The loop gain is d(pipe drop)/dq times dq/dP of the valve, 0.01 at
         * rated flow and up to ~0.1 with a small valve drop, so four passes leave < 1e-4 of
         * the pipe drop. */
        for (int it = 0; it < 4; it++) {
            port = p_c_pa + pipe_drop_to_cylinder(&p->pipe, q);
            p_s = pump_supply(&p->pump, p->p_s_pa, xv > 0.0 ? 2.0 * q : 0.0);
            q = orifice(p, xv, port, p_s);
        }
        port = p_c_pa + pipe_drop_to_cylinder(&p->pipe, q);
    }
    if (p_port_pa)
        *p_port_pa = port;
    return q;
}

double plant_kinetic_friction(const struct plant_friction *f, int dir, double v_mps)
{
    double fc = dir > 0 ? f->coulomb_up_n : f->coulomb_down_n;
    double fv = dir > 0 ? f->viscous_up_nspm : f->viscous_down_nspm;
    double av = fabs(v_mps);
    double mag = fc + fv * av;
    if (f->model == FRICTION_STRIBECK) {
        double fs = dir > 0 ? f->static_up_n : f->static_down_n;
        double vs = dir > 0 ? f->stribeck_up_mps : f->stribeck_down_mps;
        mag += (fs - fc) * exp(-pow(av / vs, f->stribeck_exp));
    }
    /* The sign of the mode, not of v: a stage velocity slightly past zero inside RK4 must not
     * flip the friction (the zero crossing is an event). */
    return dir > 0 ? mag : -mag;
}

void plant_lugre(const struct plant_friction *f, double z_m, double v_mps, double *zdot,
                 double *force_n)
{
    bool up = v_mps >= 0.0;
    double fc = up ? f->coulomb_up_n : f->coulomb_down_n;
    double fs = up ? f->static_up_n : f->static_down_n;
    double vs = up ? f->stribeck_up_mps : f->stribeck_down_mps;
    double fv = up ? f->viscous_up_nspm : f->viscous_down_nspm;
    double r = v_mps / vs;
    double g = fc + (fs - fc) * exp(-r * r);
    double zd = v_mps - f->lugre_sigma0_npm * fabs(v_mps) * z_m / g;
    *zdot = zd;
    *force_n = f->lugre_sigma0_npm * z_m + f->lugre_sigma1_nspm * zd + fv * v_mps;
}

static double sum_tension(const struct ctx *c, const double *y)
{
    if (c->p->model == PLANT_AVERAGE)
        return (double)c->p->n_spans * y[IT0];
    double s = 0.0;
    for (int j = 0; j < c->nt; j++)
        s += y[IT0 + j];
    return s;
}

static double applied_force_y(const struct ctx *c, const double *y)
{
    const struct plant_params *p = c->p;
    return y[IP] * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - sum_tension(c, y);
}

/* mode: 0 stuck, +1 / -1 slipping up / down (with LuGre: moving, direction unused). */
static void deriv(const struct ctx *c, int mode, const double *y, double *dy)
{
    const struct plant_params *p = c->p;
    const struct plant_input *in = c->in;
    double x = y[IX];
    double v = mode == 0 ? 0.0 : y[IV];
    double inv_len = 1.0 / plant_span_length(p, x);
    double n = (double)p->n_spans;
    double ae = p->strip_ae_n;

    dy[IX] = v;
    dy[IZ] = 0.0;
    if (mode == 0) {
        dy[IV] = 0.0;
    } else {
        double ff;
        if (c->lugre) {
            plant_lugre(&p->fr, y[IZ], v, &dy[IZ], &ff);
        } else {
            ff = plant_kinetic_friction(&p->fr, mode, v);
        }
        dy[IV] = (y[IP] * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - sum_tension(c, y) - ff) / p->m_c_kg;
    }

    if (p->model == PLANT_AVERAGE) {
        /* Average span tension, eq. (14) with the A*E*v_c/L term the printed (24) drops. */
        double dt = ae * inv_len * ((y[IVE] - y[IVP]) / n + v) - y[IT0] * v * inv_len;
        if (y[IT0] <= 0.0 && dt < 0.0)
            dt = 0.0; /* a slack strip carries no tension and cannot be compressed */
        dy[IT0] = dt;
    } else {
        /* Every span, eq. (2), and every idler, eq. (3). */
        const int ns = p->n_spans;
        const int iw = IT0 + ns;
        const double r = p->roll_radius_m;
        double w_prev = y[IVP] / r;
        double t_prev = c->t_up;
        for (int j = 1; j <= ns; j++) {
            double w_j = j == ns ? y[IVE] / r : y[iw + j - 1];
            double t_j = y[IT0 + j - 1];
            double dt = ae * r * inv_len * (w_j - w_prev) +
                        r * inv_len * (t_prev * w_prev - t_j * w_j) + ae * inv_len * v -
                        t_j * v * inv_len;
            if (t_j <= 0.0 && dt < 0.0)
                dt = 0.0;
            dy[IT0 + j - 1] = dt;
            w_prev = w_j;
            t_prev = t_j;
        }
        const double inv_j = 1.0 / p->roll_inertia_kgm2;
        for (int j = 1; j < ns; j++) {
            double t_next = y[IT0 + j];
            double t_j = y[IT0 + j - 1];
            dy[iw + j - 1] = (-p->bearing_nms * y[iw + j - 1] + r * (t_next - t_j)) * inv_j;
        }
    }

    /* Pressure: the oil volume follows the ram, x_r = x_c / 2; the accumulator (if any) hangs on
     * the line both cylinders share, so each carries half its flow and half its compliance. */
    double vol = p->v_in_m3 + p->a_cyl_m2 * 0.5 * x;
    double q = plant_valve_flow(p, y[IXV], y[IP], NULL);
    double net = q - p->c_m_m3ps_pa * (y[IP] - p->p_r_pa) - p->a_cyl_m2 * 0.5 * v;
    double cap = vol / p->beta_pa;
    double cg = 0.0;
    dy[IG] = 0.0;
    if (p->gas.enabled) {
        if (gas_throttled(&p->gas)) {
            double q_acc = gas_throttle_flow(&p->gas, y[IP], y[IG]);
            net -= 0.5 * q_acc;
            dy[IG] = -q_acc;
        } else {
            cg = gas_compliance(&p->gas, y[IP], y[IG]);
            cap += 0.5 * cg;
        }
    }
    dy[IP] = net / cap;
    if (cg > 0.0)
        dy[IG] = -cg * dy[IP]; /* the gas gives up the volume the oil takes */

    /* Spool: second-order lag at valve_fn_hz. */
    double wn = 2.0 * M_PI * p->valve_fn_hz;
    double u = clampd(in->spool_cmd, -1.0, 1.0);
    dy[IXV] = y[IXVR];
    dy[IXVR] = wn * wn * (u - y[IXV]) - 2.0 * p->valve_zeta * wn * y[IXVR];

    dy[IVP] = (in->v_p_ref_mps - y[IVP]) / p->drive_tau_s;
    dy[IVE] = (in->v_e_ref_mps - y[IVE]) / p->drive_tau_s;
}

/* deriv() reads only the first c->ny entries, all written just before; GCC cannot see that
 * through the runtime length and warns about the unused tail of the arrays. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
static void rk4(const struct ctx *c, int mode, const double *y0, double h, double *y1,
                double *a0_mps2)
{
    double k1[NY_MAX], k2[NY_MAX], k3[NY_MAX], k4[NY_MAX], yt[NY_MAX];
    const int ny = c->ny;
    deriv(c, mode, y0, k1);
    if (a0_mps2)
        *a0_mps2 = k1[IV]; /* the carriage's acceleration at the start, for free */
    for (int i = 0; i < ny; i++)
        yt[i] = y0[i] + 0.5 * h * k1[i];
    deriv(c, mode, yt, k2);
    for (int i = 0; i < ny; i++)
        yt[i] = y0[i] + 0.5 * h * k2[i];
    deriv(c, mode, yt, k3);
    for (int i = 0; i < ny; i++)
        yt[i] = y0[i] + h * k3[i];
    deriv(c, mode, yt, k4);
    for (int i = 0; i < ny; i++)
        y1[i] = y0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    for (int j = 0; j < c->nt; j++)
        if (y1[IT0 + j] < 0.0)
            y1[IT0 + j] = 0.0;
    if (mode == 0)
        y1[IV] = 0.0;
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

/* Breakaway margin while stuck: > 0 once the applied force exceeds the static friction in the
 * direction it pushes (LuGre: any force away from a stop). *dir receives that direction. At an
 * end stop only the way out counts. */
static double release_margin(const struct ctx *c, const double *y, int *dir)
{
    const struct plant_params *p = c->p;
    double f = applied_force_y(c, y);
    bool at_bottom = y[IX] <= 0.0;
    bool at_top = y[IX] >= p->travel_m;
    double s_up = c->lugre ? 0.0 : p->fr.static_up_n;
    double s_down = c->lugre ? 0.0 : p->fr.static_down_n;
    if (c->lugre && !at_bottom && !at_top) {
        *dir = f >= 0.0 ? 1 : -1;
        return INFINITY; /* LuGre never holds the carriage away from the stops */
    }
    double up = at_top ? -INFINITY : f - s_up;
    double down = at_bottom ? -INFINITY : -f - s_down;
    if (up >= down) {
        *dir = 1;
        return up;
    }
    *dir = -1;
    return down;
}

/* While slipping in direction dir: switching function `which` (0: velocity along dir; 1:
 * distance to the stop ahead). Only the sign and the root matter. */
static double slip_switch(const struct plant_params *p, int dir, const double *y, int which)
{
    if (which == 0)
        return dir * y[IV];
    return dir > 0 ? p->travel_m - y[IX] : y[IX];
}

/* Finds theta in (0, tb] where switching function `which` (-1: minus the breakaway margin while
 * stuck; 0, 1: slip_switch) reaches zero along the step of length h from y0, given its value g0
 * at the start and gb at theta = tb (opposite signs). Illinois-modified regula falsi on the
 * integrated state, a fixed number of iterations, so the result is the same arithmetic on every
 * run. Returns the evaluated point nearest the surface. */
static double locate(const struct ctx *c, int mode, const double *y0, double h, int which,
                     double g0, double tb, double gb)
{
    double a = 0.0, ga = g0, b = tb;
    int side = 0;
    for (int it = 0; it < LOCATE_ITERS; it++) {
        double th = a + ga / (ga - gb) * (b - a);
        if (!(th > a && th < b))
            th = 0.5 * (a + b);
        double yt[NY_MAX];
        rk4(c, mode, y0, th * h, yt, NULL);
        int dummy = 0;
        double gt = which < 0 ? -release_margin(c, yt, &dummy) : slip_switch(c->p, mode, yt, which);
        if (gt > 0.0) {
            a = th;
            ga = gt;
            if (side == 1)
                gb *= 0.5;
            side = 1;
        } else {
            b = th;
            gb = gt;
            if (side == -1)
                ga *= 0.5;
            side = -1;
        }
    }
    if (a > 0.0 && fabs(ga) < fabs(gb))
        return a;
    return b;
}

/* While slipping in direction dir, the velocity along dir can be positive at both ends of a step
 * and still touch zero inside it: the carriage decelerates to rest and the strip's spring would
 * have sped it up again, had static friction not held it there. The end values miss that. The
 * caller has checked that the deceleration at the start, held, would reach zero within the step
 * (a dip can only come from such a step: the velocity is convex around a minimum, so it stays
 * above its tangent at the start). Here the velocity over the step is fitted by the cubic
 * Hermite of its values and slopes at both ends; if the cubic dips below zero, the state is
 * integrated to the cubic's minimum, and a velocity there past zero brackets the first zero,
 * which locate() finds. Returns theta of that zero, or 2 if the velocity stays positive. */
static double dip_to_rest(const struct ctx *c, int mode, const double *y0, const double *y1,
                          double h, double g0, double g1, double a0_mps2)
{
    double dy[NY_MAX];
    deriv(c, mode, y1, dy);
    /* g(s) = dir v at s = t/h in [0, 1]: slopes m0, m1 per unit s. */
    double m0 = mode * a0_mps2 * h, m1 = mode * dy[IV] * h;
    double c2 = 3.0 * (g1 - g0) - 2.0 * m0 - m1;
    double c3 = 2.0 * (g0 - g1) + m0 + m1;
    /* g'(s) = m0 + 2 c2 s + 3 c3 s^2 starts negative; its first root in (0, 1) is the minimum. */
    double sm = 2.0;
    if (c3 == 0.0) {
        if (c2 > 0.0)
            sm = -m0 / (2.0 * c2);
    } else {
        double disc = c2 * c2 - 3.0 * c3 * m0;
        if (disc >= 0.0) {
            /* Both roots from the stable pair; the smaller positive one is the first. */
            double q = -(c2 + (c2 >= 0.0 ? sqrt(disc) : -sqrt(disc)));
            double r1 = q / (3.0 * c3), r2 = q != 0.0 ? m0 / q : 2.0;
            if (r1 > 0.0 && r1 < sm)
                sm = r1;
            if (r2 > 0.0 && r2 < sm)
                sm = r2;
        }
    }
    if (!(sm > 0.0 && sm < 1.0))
        return 2.0;
    double gm = g0 + sm * (m0 + sm * (c2 + sm * c3));
    if (gm > 0.0)
        return 2.0;
    double ym[NY_MAX];
    rk4(c, mode, y0, sm * h, ym, NULL);
    double gt = slip_switch(c->p, mode, ym, 0);
    if (gt > 0.0)
        return 2.0; /* the cubic's dip was its own: the integrated velocity stays positive */
    return locate(c, mode, y0, h, 0, g0, sm, gt);
}

/* The carriage-on-strip mode's natural frequency at carriage position x_c (rad/s): the carriage's
 * mass on the N spans' springs, A E / L each. */
static double strip_mode_rad_s(const struct plant_params *p, double x_c_m)
{
    return sqrt(p->n_spans * p->strip_ae_n / (plant_span_length(p, x_c_m) * p->m_c_kg));
}

/* A breakaway at time t_s: the substeps are refined for FINE_PERIODS periods of the
 * carriage-on-strip mode at the current span length (static friction models only). */
static void note_breakaway(const struct ctx *c, struct plant_state *s, const double *y, double t_s)
{
    if (c->lugre)
        return;
    s->fine_until_s = t_s + FINE_PERIODS * 2.0 * M_PI / strip_mode_rad_s(c->p, y[IX]);
}

static int n_tension(const struct plant_params *p)
{
    return p->model == PLANT_SPANS ? p->n_spans : 1;
}

static void make_ctx(const struct plant_params *p, const struct plant_state *s,
                     const struct plant_input *in, struct ctx *c)
{
    c->p = p;
    c->in = in;
    c->t_up = s->t_upstream_n;
    c->nt = n_tension(p);
    c->ny = IT0 + c->nt + (p->model == PLANT_SPANS ? p->n_spans - 1 : 0);
    c->lugre = p->fr.model == FRICTION_LUGRE;
}

static void load_y(const struct ctx *c, const struct plant_state *s, double *y)
{
    y[IX] = s->x_c_m;
    y[IV] = s->v_c_mps;
    y[IP] = s->p_c_pa;
    y[IXV] = s->x_v;
    y[IXVR] = s->x_v_rate;
    y[IVP] = s->v_p_mps;
    y[IVE] = s->v_e_mps;
    y[IZ] = s->z_m;
    y[IG] = s->v_gas_m3;
    if (c->p->model == PLANT_AVERAGE) {
        y[IT0] = s->t_c_n;
    } else {
        for (int j = 0; j < c->nt; j++)
            y[IT0 + j] = s->t_span_n[j];
        for (int j = 0; j < c->nt - 1; j++)
            y[IT0 + c->nt + j] = s->w_roll[j];
    }
}

static void store_y(const struct ctx *c, struct plant_state *s, const double *y)
{
    s->x_c_m = y[IX];
    s->v_c_mps = y[IV];
    s->p_c_pa = y[IP];
    s->x_v = y[IXV];
    s->x_v_rate = y[IXVR];
    s->v_p_mps = y[IVP];
    s->v_e_mps = y[IVE];
    s->z_m = y[IZ];
    s->v_gas_m3 = y[IG];
    if (c->p->model == PLANT_AVERAGE) {
        s->t_c_n = y[IT0];
    } else {
        double sum = 0.0;
        for (int j = 0; j < c->nt; j++) {
            s->t_span_n[j] = y[IT0 + j];
            sum += y[IT0 + j];
        }
        for (int j = 0; j < c->nt - 1; j++)
            s->w_roll[j] = y[IT0 + c->nt + j];
        s->t_c_n = sum / c->nt;
    }
}

static void copy_y(const struct ctx *c, double *dst, const double *src)
{
    for (int i = 0; i < c->ny; i++)
        dst[i] = src[i];
}

static void substep(const struct ctx *c, struct plant_state *s, double t_s, double h)
{
    const struct plant_params *p = c->p;
    double y[NY_MAX], y1[NY_MAX];
    load_y(c, s, y);
    double remaining = h;
    int mode = s->stuck ? 0 : (s->v_c_mps >= 0.0 ? 1 : -1);
    /* A carriage stored as slipping with zero velocity takes the direction of the net force. */
    if (mode != 0 && s->v_c_mps == 0.0)
        mode = applied_force_y(c, y) >= 0.0 ? 1 : -1;

    for (int ev = 0; remaining > 0.0; ev++) {
        if (ev >= MAX_EVENTS_PER_SUBSTEP) {
            /* Chattering guard: finish the substep in the current mode. */
            rk4(c, mode, y, remaining, y1, NULL);
            copy_y(c, y, y1);
            break;
        }
        if (mode == 0) {
            int dir = 0;
            double g0 = release_margin(c, y, &dir);
            if (g0 > 0.0) {
                mode = dir; /* breakaway now */
                note_breakaway(c, s, y, t_s + h - remaining);
                s->events++;
                continue;
            }
            rk4(c, 0, y, remaining, y1, NULL);
            double g1 = release_margin(c, y1, &dir);
            if (g1 <= 0.0) {
                copy_y(c, y, y1);
                break;
            }
            /* Switching function is -margin: positive while held. */
            double th = locate(c, 0, y, remaining, -1, -g0, 1.0, -g1);
            rk4(c, 0, y, th * remaining, y1, NULL);
            copy_y(c, y, y1);
            remaining -= th * remaining;
            release_margin(c, y, &dir);
            mode = dir;
            note_breakaway(c, s, y, t_s + h - remaining);
            s->events++;
            continue;
        }
        double a0 = 0.0;
        rk4(c, mode, y, remaining, y1, &a0);
        double gv0 = slip_switch(p, mode, y, 0), gv1 = slip_switch(p, mode, y1, 0);
        double gs0 = slip_switch(p, mode, y, 1), gs1 = slip_switch(p, mode, y1, 1);
        bool cross_v = !c->lugre && gv1 < 0.0 && gv0 >= 0.0;
        bool cross_s = gs1 < 0.0;
        if (c->lugre && !cross_s) {
            copy_y(c, y, y1);
            /* Moving freely: the direction follows the velocity (it only names the stop ahead). */
            mode = y[IV] >= 0.0 ? 1 : -1;
            break;
        }
        double th_v = 2.0, th_s = 2.0;
        /* A touch of zero inside the step: only where the start's deceleration, held, would bring
         * the carriage to rest within it (a multiply and a comparison on the steady path). */
        if (!c->lugre && !cross_v && gv0 > 0.0 && gv0 + mode * a0 * remaining <= 0.0)
            th_v = dip_to_rest(c, mode, y, y1, remaining, gv0, gv1, a0);
        if (!cross_v && !cross_s && th_v > 1.0) {
            copy_y(c, y, y1);
            break;
        }
        if (cross_v)
            th_v = gv0 > 0.0 ? locate(c, mode, y, remaining, 0, gv0, 1.0, gv1) : 0.0;
        if (cross_s)
            th_s = gs0 > 0.0 ? locate(c, mode, y, remaining, 1, gs0, 1.0, gs1) : 0.0;
        double th = th_v < th_s ? th_v : th_s;
        if (th > 0.0) {
            rk4(c, mode, y, th * remaining, y1, NULL);
            copy_y(c, y, y1);
        }
        remaining -= th * remaining;
        /* Stick: velocity to zero; on a stop the impact is plastic. */
        y[IV] = 0.0;
        if (th_s <= th_v)
            y[IX] = mode > 0 ? p->travel_m : 0.0;
        mode = 0;
        s->events++;
    }
    if (y[IX] < 0.0)
        y[IX] = 0.0;
    if (y[IX] > p->travel_m)
        y[IX] = p->travel_m;
    store_y(c, s, y);
    s->stuck = mode == 0;
    if (mode == 0) {
        /* Held: friction carries the applied force (bounded by the breakaway limits). */
        double f = applied_force_y(c, y);
        s->friction_n = c->lugre ? 0.0 : clampd(f, -p->fr.static_down_n, p->fr.static_up_n);
        if (y[IX] <= 0.0 || y[IX] >= p->travel_m)
            s->friction_n = f; /* an end stop carries any force */
        if (s->friction_n == 0.0)
            s->friction_n = 0.0; /* no negative zero in the log */
    } else if (c->lugre) {
        double zd;
        plant_lugre(&p->fr, y[IZ], y[IV], &zd, &s->friction_n);
    } else {
        s->friction_n = plant_kinetic_friction(&p->fr, mode, y[IV]);
    }
    s->q_valve_m3ps = plant_valve_flow(p, y[IXV], y[IP], &s->p_port_pa);
    s->substeps++;
}

double plant_substep(const struct plant_params *p, double x_c_m)
{
    /* RK4 is stable to omega h = 2.8 and accurate well below; keep omega h <= 1 on the fastest
     * mode the parameters give at this span length. */
    double len = plant_span_length(p, x_c_m);
    double w = 2.0 * M_PI * p->valve_fn_hz;
    double w_strip = strip_mode_rad_s(p, x_c_m);
    if (w_strip > w)
        w = w_strip;
    if (p->model == PLANT_SPANS) {
        /* Idler chain: each roll between two span springs; its modes lie below 2 R sqrt(k/J). */
        double w_roll = 2.0 * p->roll_radius_m * sqrt(p->strip_ae_n / (len * p->roll_inertia_kgm2));
        if (w_roll > w)
            w = w_roll;
    }
    if (p->fr.model == FRICTION_LUGRE) {
        double w_b = sqrt(p->fr.lugre_sigma0_npm / p->m_c_kg) + p->fr.lugre_sigma1_nspm / p->m_c_kg;
        if (w_b > w)
            w = w_b;
    }
    double h = 1.0 / w;
    return h < p->substep_s ? h : p->substep_s;
}

void plant_advance(const struct plant_params *p, struct plant_state *s,
                   const struct plant_input *in, double dt_s)
{
    struct ctx c;
    make_ctx(p, s, in, &c);
    double hmax = plant_substep(p, s->x_c_m);
    int n = (int)ceil(dt_s / hmax - 1e-9);
    if (n < 1)
        n = 1;
    double h = dt_s / n;
    double t0 = s->time_s;
    for (int i = 0; i < n; i++) {
        double ti = t0 + i * h;
        if (ti < s->fine_until_s) {
            for (int k = 0; k < FINE_SPLIT; k++)
                substep(&c, s, ti + k * (h / FINE_SPLIT), h / FINE_SPLIT);
        } else {
            substep(&c, s, ti, h);
        }
    }
    s->time_s = t0 + dt_s; /* no drift of the synthetic clock from repeated addition */
}

double plant_applied_force(const struct plant_params *p, const struct plant_state *s)
{
    double sum = p->model == PLANT_SPANS ? 0.0 : (double)p->n_spans * s->t_c_n;
    if (p->model == PLANT_SPANS)
        for (int j = 0; j < p->n_spans; j++)
            sum += s->t_span_n[j];
    return s->p_c_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - sum;
}

double plant_span_tension(const struct plant_params *p, const struct plant_state *s, int j)
{
    if (p->model == PLANT_AVERAGE || j < 1 || j > p->n_spans)
        return s->t_c_n;
    return s->t_span_n[j - 1];
}

double plant_tension_rate(const struct plant_params *p, const struct plant_state *s)
{
    struct plant_input in = {0.0, s->v_p_mps, s->v_e_mps};
    struct ctx c;
    make_ctx(p, s, &in, &c);
    double y[NY_MAX], dy[NY_MAX];
    load_y(&c, s, y);
    deriv(&c, s->stuck ? 0 : (s->v_c_mps >= 0.0 ? 1 : -1), y, dy);
    double sum = 0.0;
    for (int j = 0; j < c.nt; j++)
        sum += dy[IT0 + j];
    return sum / c.nt;
}

void plant_init_equilibrium(const struct plant_params *p, struct plant_state *s, double x_c_m,
                            double p_c_pa, double v_line_mps)
{
    s->x_c_m = x_c_m;
    s->v_c_mps = 0.0;
    s->p_c_pa = p_c_pa;
    double total = p_c_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2;
    double t = total / (double)p->n_spans;
    s->t_c_n = t > 0.0 ? t : 0.0;
    s->t_upstream_n = s->t_c_n;
    if (p->model == PLANT_SPANS) {
        /* Bearing friction: each idler needs R (t_{j+1} - t_j) = B w, so the tension rises by
         * B v / R^2 a roll toward the exit; the spans still sum to the carriage force. */
        double r = p->roll_radius_m;
        double step = p->bearing_nms * v_line_mps / (r * r);
        double t1 = t - step * 0.5 * (p->n_spans - 1);
        double sum = 0.0;
        for (int j = 0; j < p->n_spans; j++) {
            double tj = t1 + step * j;
            s->t_span_n[j] = tj > 0.0 ? tj : 0.0;
            sum += s->t_span_n[j];
        }
        for (int j = 0; j < p->n_spans - 1; j++)
            s->w_roll[j] = v_line_mps / r;
        s->t_c_n = sum / p->n_spans;
        s->t_upstream_n = s->t_span_n[0];
    }
    /* Spool open just enough to feed the leakage at this pressure. */
    double leak = p->c_m_m3ps_pa * (p_c_pa - p->p_r_pa);
    double root = sqrt(fabs(p->p_s_pa - p_c_pa));
    s->x_v = root > 0.0 ? leak / (p->k_q * root) : 0.0;
    s->x_v_rate = 0.0;
    s->v_p_mps = v_line_mps;
    s->v_e_mps = v_line_mps;
    s->z_m = 0.0;
    s->v_gas_m3 = p->gas.enabled ? gas_volume_at(&p->gas, p_c_pa) : p->gas.v0_m3;
    s->stuck = p->fr.model != FRICTION_LUGRE || x_c_m <= 0.0 || x_c_m >= p->travel_m;
    s->time_s = 0.0;
    s->friction_n = 0.0;
    s->events = 0;
    s->substeps = 0;
    s->fine_until_s = 0.0;
    s->q_valve_m3ps = plant_valve_flow(p, s->x_v, p_c_pa, &s->p_port_pa);
}
