/* plant.c - averaged accumulator plant and its hybrid fixed-step integrator.
 *
 * How sticking is handled in a fixed-step integrator
 * ---------------------------------------------------
 * Coulomb friction with breakaway is discontinuous at v_c = 0, and an RK4 step that straddles a
 * velocity reversal or a breakaway integrates the wrong force for part of the step. The plant
 * therefore runs as a hybrid system with two modes:
 *   - STUCK: x_c and v_c are frozen; tension, pressure, spool and drives still evolve. Static
 *     friction supplies whatever force holds the carriage, up to the breakaway limit in the
 *     direction the applied force pushes (static_up_n when pushing up, static_down_n down). An
 *     end stop is a static friction that never lets go in the direction of the stop.
 *   - SLIP in a direction dir (+1 up, -1 down): kinetic Coulomb + viscous friction of that
 *     direction opposes the motion. The sign of friction is fixed by the mode, not by the sign of
 *     the stage velocity inside RK4, so each RK4 step integrates a smooth right-hand side.
 * Each substep is integrated in the current mode. If the result crosses a switching surface
 * (the breakaway margin turns positive while stuck; v_c changes sign or x_c passes a stop while
 * slipping), the crossing instant is located inside the substep by secant iteration on the
 * switching function (a fixed number of iterations, so the arithmetic is the same on every run),
 * the state is integrated exactly to that instant, the mode switched (v_c = 0 on sticking, the
 * carriage placed on the stop), and the rest of the substep integrated in the new mode. Locating
 * the instant matters: while stuck, the strip loses about 10 lbf per 0.1 ms at roll-change speeds,
 * so a switch rounded to the step would move the tension peak by several lbf.
 */
#include "plant.h"

#include <math.h>
#include <stdio.h>

enum { IX, IV, IT, IP, IXV, IXVR, IVP, IVE, NY };

#define MAX_EVENTS_PER_SUBSTEP 8
#define LOCATE_ITERS           6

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
    double q = orifice(p, xv, p_c_pa, p_s);
    double port = p_c_pa;
    if (p->pipe.enabled || p->pump.sag_pa_per_m3ps > 0.0) {
        /* The port pressure depends on the flow through the pipe, and the flow on the port
         * pressure: two fixed-point passes. The loop gain is d(pipe drop)/dq times dq/dP of the
         * valve, about 0.01 at rated flow, so two passes leave ~1e-4 of the pipe drop. */
        for (int it = 0; it < 2; it++) {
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
    if (dir > 0)
        return f->coulomb_up_n + f->viscous_up_nspm * v_mps;
    return -(f->coulomb_down_n - f->viscous_down_nspm * v_mps);
}

static double applied_force_y(const struct plant_params *p, const double *y)
{
    return y[IP] * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - (double)p->n_spans * y[IT];
}

double plant_applied_force(const struct plant_params *p, const struct plant_state *s)
{
    return s->p_c_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - (double)p->n_spans * s->t_c_n;
}

/* mode: 0 stuck, +1 slipping up, -1 slipping down. */
static void deriv(const struct plant_params *p, const struct plant_input *in, int mode,
                  const double *y, double *dy)
{
    double x = y[IX];
    double v = mode == 0 ? 0.0 : y[IV];
    double len = plant_span_length(p, x);
    double n = (double)p->n_spans;

    dy[IX] = v;
    if (mode == 0) {
        dy[IV] = 0.0;
    } else {
        double ff = plant_kinetic_friction(&p->fr, mode, v);
        dy[IV] = (y[IP] * p->a_cyl_m2 - p->m_c_kg * p->g_mps2 - n * y[IT] - ff) / p->m_c_kg;
    }

    /* Average span tension, eq. (14) with the A*E*v_c/L term the printed (24) drops. */
    double dt = (p->strip_ae_n / len) * ((y[IVE] - y[IVP]) / n + v) - y[IT] * v / len;
    if (y[IT] <= 0.0 && dt < 0.0)
        dt = 0.0; /* a slack strip carries no tension and cannot be compressed */
    dy[IT] = dt;

    /* Pressure: the oil volume follows the ram, x_r = x_c / 2. */
    double vol = p->v_in_m3 + p->a_cyl_m2 * 0.5 * x;
    double q = plant_valve_flow(p, y[IXV], y[IP], NULL);
    dy[IP] = p->beta_pa / vol * (q - p->c_m_m3ps_pa * (y[IP] - p->p_r_pa) - p->a_cyl_m2 * 0.5 * v);

    /* Spool: second-order lag at valve_fn_hz. */
    double wn = 2.0 * M_PI * p->valve_fn_hz;
    double u = clampd(in->spool_cmd, -1.0, 1.0);
    dy[IXV] = y[IXVR];
    dy[IXVR] = wn * wn * (u - y[IXV]) - 2.0 * p->valve_zeta * wn * y[IXVR];

    dy[IVP] = (in->v_p_ref_mps - y[IVP]) / p->drive_tau_s;
    dy[IVE] = (in->v_e_ref_mps - y[IVE]) / p->drive_tau_s;
}

static void rk4(const struct plant_params *p, const struct plant_input *in, int mode,
                const double *y0, double h, double *y1)
{
    double k1[NY], k2[NY], k3[NY], k4[NY], yt[NY];
    deriv(p, in, mode, y0, k1);
    for (int i = 0; i < NY; i++)
        yt[i] = y0[i] + 0.5 * h * k1[i];
    deriv(p, in, mode, yt, k2);
    for (int i = 0; i < NY; i++)
        yt[i] = y0[i] + 0.5 * h * k2[i];
    deriv(p, in, mode, yt, k3);
    for (int i = 0; i < NY; i++)
        yt[i] = y0[i] + h * k3[i];
    deriv(p, in, mode, yt, k4);
    for (int i = 0; i < NY; i++)
        y1[i] = y0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    if (y1[IT] < 0.0)
        y1[IT] = 0.0;
    if (mode == 0)
        y1[IV] = 0.0;
}

/* Breakaway margin while stuck: > 0 once the applied force exceeds the static friction in the
 * direction it pushes. *dir receives that direction. At an end stop only the way out counts. */
static double release_margin(const struct plant_params *p, const double *y, int *dir)
{
    double f = applied_force_y(p, y);
    bool at_bottom = y[IX] <= 0.0;
    bool at_top = y[IX] >= p->travel_m;
    double up = at_top ? -INFINITY : f - p->fr.static_up_n;
    double down = at_bottom ? -INFINITY : -f - p->fr.static_down_n;
    if (up >= down) {
        *dir = 1;
        return up;
    }
    *dir = -1;
    return down;
}

/* While slipping in direction dir: the earliest switching function that goes negative.
 * Returns the smallest of: velocity along dir, distance to the stop ahead (all in their own
 * units; only the sign and the root matter). *which: 0 velocity, 1 stop. */
static double slip_switch(const struct plant_params *p, int dir, const double *y, int which)
{
    if (which == 0)
        return dir * y[IV];
    return dir > 0 ? p->travel_m - y[IX] : y[IX];
}

/* Finds theta in (0, 1] where switching function `which` (-1: minus the breakaway margin while
 * stuck; 0, 1: slip_switch) reaches zero along the step of length h from y0. Illinois-modified
 * regula falsi on the integrated state, a fixed number of iterations, so the result is the same
 * arithmetic on every run. Returns the evaluated point nearest the surface. */
static double locate(const struct plant_params *p, const struct plant_input *in, int mode,
                     const double *y0, double h, int which, double g0, double g1)
{
    double a = 0.0, ga = g0, b = 1.0, gb = g1;
    int side = 0;
    for (int it = 0; it < LOCATE_ITERS; it++) {
        double th = a + ga / (ga - gb) * (b - a);
        if (!(th > a && th < b))
            th = 0.5 * (a + b);
        double yt[NY];
        rk4(p, in, mode, y0, th * h, yt);
        int dummy = 0;
        double gt = which < 0 ? -release_margin(p, yt, &dummy) : slip_switch(p, mode, yt, which);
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

static void load_y(const struct plant_state *s, double *y);

double plant_tension_rate(const struct plant_params *p, const struct plant_state *s)
{
    double y[NY], dy[NY];
    struct plant_input in = {0.0, s->v_p_mps, s->v_e_mps};
    load_y(s, y);
    deriv(p, &in, s->stuck ? 0 : (s->v_c_mps >= 0.0 ? 1 : -1), y, dy);
    return dy[IT];
}

static void load_y(const struct plant_state *s, double *y)
{
    y[IX] = s->x_c_m;
    y[IV] = s->v_c_mps;
    y[IT] = s->t_c_n;
    y[IP] = s->p_c_pa;
    y[IXV] = s->x_v;
    y[IXVR] = s->x_v_rate;
    y[IVP] = s->v_p_mps;
    y[IVE] = s->v_e_mps;
}

static void store_y(struct plant_state *s, const double *y)
{
    s->x_c_m = y[IX];
    s->v_c_mps = y[IV];
    s->t_c_n = y[IT];
    s->p_c_pa = y[IP];
    s->x_v = y[IXV];
    s->x_v_rate = y[IXVR];
    s->v_p_mps = y[IVP];
    s->v_e_mps = y[IVE];
}

static void substep(const struct plant_params *p, struct plant_state *s,
                    const struct plant_input *in, double h)
{
    double y[NY], y1[NY];
    load_y(s, y);
    double remaining = h;
    int mode = s->stuck ? 0 : (s->v_c_mps >= 0.0 ? 1 : -1);
    /* A carriage stored as slipping with zero velocity takes the direction of the net force. */
    if (mode != 0 && s->v_c_mps == 0.0)
        mode = applied_force_y(p, y) >= 0.0 ? 1 : -1;

    for (int ev = 0; remaining > 0.0; ev++) {
        if (ev >= MAX_EVENTS_PER_SUBSTEP) {
            /* Chattering guard: finish the substep in the current mode. */
            rk4(p, in, mode, y, remaining, y1);
            for (int i = 0; i < NY; i++)
                y[i] = y1[i];
            break;
        }
        if (mode == 0) {
            int dir = 0;
            double g0 = release_margin(p, y, &dir);
            if (g0 > 0.0) {
                mode = dir; /* breakaway now */
                s->events++;
                continue;
            }
            rk4(p, in, 0, y, remaining, y1);
            double g1 = release_margin(p, y1, &dir);
            if (g1 <= 0.0) {
                for (int i = 0; i < NY; i++)
                    y[i] = y1[i];
                remaining = 0.0;
                break;
            }
            /* Switching function is -margin: positive while held. */
            double th = locate(p, in, 0, y, remaining, -1, -g0, -g1);
            rk4(p, in, 0, y, th * remaining, y1);
            for (int i = 0; i < NY; i++)
                y[i] = y1[i];
            remaining -= th * remaining;
            release_margin(p, y, &dir);
            mode = dir;
            s->events++;
            continue;
        }
        rk4(p, in, mode, y, remaining, y1);
        double gv0 = slip_switch(p, mode, y, 0), gv1 = slip_switch(p, mode, y1, 0);
        double gs0 = slip_switch(p, mode, y, 1), gs1 = slip_switch(p, mode, y1, 1);
        bool cross_v = gv1 < 0.0 && gv0 >= 0.0;
        bool cross_s = gs1 < 0.0;
        if (!cross_v && !cross_s) {
            for (int i = 0; i < NY; i++)
                y[i] = y1[i];
            break;
        }
        double th_v = 2.0, th_s = 2.0;
        if (cross_v)
            th_v = gv0 > 0.0 ? locate(p, in, mode, y, remaining, 0, gv0, gv1) : 0.0;
        if (cross_s)
            th_s = gs0 > 0.0 ? locate(p, in, mode, y, remaining, 1, gs0, gs1) : 0.0;
        double th = th_v < th_s ? th_v : th_s;
        if (th > 0.0) {
            rk4(p, in, mode, y, th * remaining, y1);
            for (int i = 0; i < NY; i++)
                y[i] = y1[i];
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
    store_y(s, y);
    s->stuck = mode == 0;
    if (mode == 0) {
        /* Held: friction carries the applied force (bounded by the breakaway limits). */
        double f = applied_force_y(p, y);
        s->friction_n = clampd(f, -p->fr.static_down_n, p->fr.static_up_n);
        if (y[IX] <= 0.0 || y[IX] >= p->travel_m)
            s->friction_n = f; /* an end stop carries any force */
        if (s->friction_n == 0.0)
            s->friction_n = 0.0; /* no negative zero in the log */
    } else {
        s->friction_n = plant_kinetic_friction(&p->fr, mode, y[IV]);
    }
    s->q_valve_m3ps = plant_valve_flow(p, y[IXV], y[IP], &s->p_port_pa);
    s->time_s += h;
}

void plant_advance(const struct plant_params *p, struct plant_state *s,
                   const struct plant_input *in, double dt_s)
{
    int n = (int)ceil(dt_s / p->substep_s - 1e-9);
    if (n < 1)
        n = 1;
    double h = dt_s / n;
    double t0 = s->time_s;
    for (int i = 0; i < n; i++)
        substep(p, s, in, h);
    s->time_s = t0 + dt_s; /* no drift of the synthetic clock from repeated addition */
}

void plant_init_equilibrium(const struct plant_params *p, struct plant_state *s, double x_c_m,
                            double p_c_pa, double v_line_mps)
{
    s->x_c_m = x_c_m;
    s->v_c_mps = 0.0;
    s->p_c_pa = p_c_pa;
    double t = (p_c_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2) / (double)p->n_spans;
    s->t_c_n = t > 0.0 ? t : 0.0;
    /* Spool open just enough to feed the leakage at this pressure. */
    double leak = p->c_m_m3ps_pa * (p_c_pa - p->p_r_pa);
    double root = sqrt(fabs(p->p_s_pa - p_c_pa));
    s->x_v = root > 0.0 ? leak / (p->k_q * root) : 0.0;
    s->x_v_rate = 0.0;
    s->v_p_mps = v_line_mps;
    s->v_e_mps = v_line_mps;
    s->stuck = true;
    s->time_s = 0.0;
    s->friction_n = 0.0;
    s->events = 0;
    s->q_valve_m3ps = plant_valve_flow(p, s->x_v, p_c_pa, &s->p_port_pa);
}

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            snprintf(err, errlen, __VA_ARGS__);                                                    \
            return -1;                                                                             \
        }                                                                                          \
    } while (0)

int plant_params_check(const struct plant_params *p, char *err, unsigned errlen)
{
    CHECK(p->n_spans >= 1, "plant: n_spans = %d, must be at least 1", p->n_spans);
    CHECK(p->m_c_kg > 0.0, "plant: carriage mass %g kg must be > 0", p->m_c_kg);
    CHECK(p->a_cyl_m2 > 0.0, "plant: cylinder area %g m^2 must be > 0", p->a_cyl_m2);
    CHECK(p->strip_ae_n > 0.0, "plant: strip A*E %g N must be > 0", p->strip_ae_n);
    CHECK(p->span_len_min_m > 0.0, "plant: minimum span length %g m must be > 0",
          p->span_len_min_m);
    CHECK(p->travel_m > 0.0, "plant: travel %g m must be > 0", p->travel_m);
    CHECK(p->v_in_m3 > 0.0, "plant: initial oil volume %g m^3 must be > 0", p->v_in_m3);
    CHECK(p->beta_pa > 0.0, "plant: bulk modulus %g Pa must be > 0", p->beta_pa);
    CHECK(p->c_m_m3ps_pa >= 0.0, "plant: leakage %g must be >= 0", p->c_m_m3ps_pa);
    CHECK(p->p_s_pa > p->p_r_pa, "plant: supply pressure %g Pa must exceed return pressure %g Pa",
          p->p_s_pa, p->p_r_pa);
    CHECK(p->k_q > 0.0, "plant: valve flow gain %g must be > 0", p->k_q);
    CHECK(p->valve_fn_hz > 0.0, "plant: valve frequency %g Hz must be > 0", p->valve_fn_hz);
    CHECK(p->drive_tau_s > 0.0, "plant: drive lag %g s must be > 0", p->drive_tau_s);
    CHECK(p->substep_s > 0.0, "plant: substep %g s must be > 0", p->substep_s);
    CHECK(!p->pipe.enabled ||
              (p->pipe.diameter_m > 0.0 && p->pipe.rho_kgpm3 > 0.0 && p->pipe.mu_pas > 0.0 &&
               p->pipe.common.length_m >= 0.0 && p->pipe.branch.length_m >= 0.0 &&
               p->pipe.common.k_fittings >= 0.0 && p->pipe.branch.k_fittings >= 0.0),
          "plant: pipe diameter, density and viscosity must be > 0, lengths and K >= 0");
    CHECK(!p->pipe.enabled || p->pipe.prepared,
          "plant: pipe coefficients not prepared (call pipe_prepare after setting them)");
    /* RK4's stability on the spool and the carriage-on-strip mode needs omega*h below ~2.8. */
    CHECK(2.0 * M_PI * p->valve_fn_hz * p->substep_s < 1.0,
          "plant: substep %g s too long for a %g Hz valve (need < %g s)", p->substep_s,
          p->valve_fn_hz, 1.0 / (2.0 * M_PI * p->valve_fn_hz));
    double k_strip = p->n_spans * p->strip_ae_n / p->span_len_min_m;
    double w_strip = sqrt(k_strip / p->m_c_kg);
    CHECK(w_strip * p->substep_s < 1.0,
          "plant: substep %g s too long for the carriage-on-strip mode at %g Hz (need < %g s)",
          p->substep_s, w_strip / (2.0 * M_PI), 1.0 / w_strip);
    const struct plant_friction *f = &p->fr;
    CHECK(f->coulomb_up_n >= 0.0 && f->coulomb_down_n >= 0.0,
          "plant: Coulomb friction must be >= 0");
    CHECK(f->viscous_up_nspm >= 0.0 && f->viscous_down_nspm >= 0.0,
          "plant: viscous friction must be >= 0");
    CHECK(f->static_up_n >= f->coulomb_up_n,
          "plant: breakaway friction up %g N must be >= Coulomb friction up %g N", f->static_up_n,
          f->coulomb_up_n);
    CHECK(f->static_down_n >= f->coulomb_down_n,
          "plant: breakaway friction down %g N must be >= Coulomb friction down %g N",
          f->static_down_n, f->coulomb_down_n);
    return 0;
}
