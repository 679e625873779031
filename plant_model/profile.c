/* profile.c - piecewise-linear line-speed references. */
#include "profile.h"

#include <stdio.h>

static void add(struct profile *p, double t, double v)
{
    p->t_s[p->n] = t;
    p->v_e_mps[p->n] = v;
    p->n++;
}

int profile_roll_change(const struct roll_change_params *rc, int n_spans, struct profile *out,
                        char *err, size_t errlen)
{
    const double vp = rc->v_process_mps;
    if (!(vp > 0.0)) {
        snprintf(err, errlen, "profile: process speed %g m/s must be > 0", vp);
        return -1;
    }
    if (!(rc->ab_s > 0.0 && rc->cd_s > 0.0 && rc->de_s > 0.0 && rc->fg_s > 0.0)) {
        snprintf(err, errlen, "profile: ramp durations AB %g, CD %g, DE %g, FG %g s must be > 0",
                 rc->ab_s, rc->cd_s, rc->de_s, rc->fg_s);
        return -1;
    }
    if (!(rc->overspeed_mps > 0.0)) {
        snprintf(err, errlen, "profile: overspeed %g m/s must be > 0", rc->overspeed_mps);
        return -1;
    }
    /* Strip stored while the exit is slow, to be paid back at the overspeed (eq. 4 integrated). */
    double stored = vp * (0.5 * rc->ab_s + rc->bc_s + 0.5 * rc->cd_s);
    double ef = rc->ef_s;
    if (ef <= 0.0) {
        ef = stored / rc->overspeed_mps - 0.5 * rc->de_s - 0.5 * rc->fg_s;
        if (ef < 0.0) {
            snprintf(err, errlen,
                     "profile: DE + FG ramps (%g s) pay back more strip than was stored; "
                     "lower the overspeed (%g m/s) or shorten DE/FG",
                     rc->de_s + rc->fg_s, rc->overspeed_mps);
            return -1;
        }
    }
    (void)n_spans;
    int count = rc->count < 1 ? 1 : rc->count;
    if (count > PROFILE_MAX_ROLL_CHANGES) {
        snprintf(err, errlen, "profile: %d roll changes in a row, at most %d", rc->count,
                 PROFILE_MAX_ROLL_CHANGES);
        return -1;
    }
    out->table = NULL;
    out->n = 0;
    out->v_p_mps = vp;
    out->n_rc = count;
    double t = 0.0;
    add(out, t, vp);
    for (int k = 0; k < count; k++) {
        t += k == 0 ? rc->t_start_s : rc->t_after_s;
        add(out, t, vp); /* A */
        out->t_rc_start_s[k] = t;
        t += rc->ab_s;
        add(out, t, 0.0); /* B */
        t += rc->bc_s;
        add(out, t, 0.0); /* C */
        t += rc->cd_s;
        add(out, t, vp); /* D */
        t += rc->de_s;
        add(out, t, vp + rc->overspeed_mps); /* E */
        t += ef;
        add(out, t, vp + rc->overspeed_mps); /* F */
        t += rc->fg_s;
        add(out, t, vp); /* G */
    }
    out->t_motion_s = out->t_rc_start_s[0];
    out->ef_s = ef;
    out->t_end_s = t + rc->t_after_s;
    return 0;
}

void profile_hold(double v_process_mps, double duration_s, struct profile *out)
{
    out->table = NULL;
    out->n = 0;
    out->v_p_mps = v_process_mps;
    add(out, 0.0, v_process_mps);
    out->t_end_s = duration_s;
    out->t_motion_s = 0.0;
    out->ef_s = 0.0;
    out->n_rc = 0;
}

int profile_slow_exit(double v_process_mps, double dv_mps, double t_start_s, double ramp_s,
                      double duration_s, struct profile *out, char *err, size_t errlen)
{
    if (!(ramp_s > 0.0) || !(t_start_s + ramp_s < duration_s)) {
        snprintf(err, errlen, "profile: ramp %g s from %g s must end before %g s", ramp_s,
                 t_start_s, duration_s);
        return -1;
    }
    out->table = NULL;
    out->n = 0;
    out->v_p_mps = v_process_mps;
    add(out, 0.0, v_process_mps);
    add(out, t_start_s, v_process_mps);
    add(out, t_start_s + ramp_s, v_process_mps - dv_mps);
    out->t_end_s = duration_s;
    out->t_motion_s = t_start_s;
    out->ef_s = 0.0;
    out->n_rc = 0;
    return 0;
}

/* The table's column y at t: a binary search (the loop's cost per tick stays O(log n)). */
static double table_at(const struct profile_table *tb, const double *y, double t_s)
{
    if (!(t_s > tb->t_s[0]))
        return y[0];
    if (t_s >= tb->t_s[tb->n - 1])
        return y[tb->n - 1];
    int lo = 0, hi = tb->n - 1; /* t_s[lo] < t <= t_s[hi] */
    while (hi - lo > 1) {
        int mid = lo + (hi - lo) / 2;
        if (tb->t_s[mid] < t_s)
            lo = mid;
        else
            hi = mid;
    }
    double f = (t_s - tb->t_s[lo]) / (tb->t_s[hi] - tb->t_s[lo]);
    return y[lo] + f * (y[hi] - y[lo]);
}

double profile_process_ref(const struct profile *pr, double t_s)
{
    return pr->table ? table_at(pr->table, pr->table->v_p_mps, t_s) : pr->v_p_mps;
}

void profile_replay(const struct profile_table *tab, struct profile *out)
{
    out->table = tab;
    out->n = 1;
    out->t_s[0] = 0.0;
    out->v_e_mps[0] = tab->v_e_mps[0];
    out->v_p_mps = tab->v_p_mps[0];
    out->t_end_s = tab->t_s[tab->n - 1];
    out->t_motion_s = 0.0;
    out->ef_s = 0.0;
    out->n_rc = 0;
}

double profile_exit_ref(const struct profile *pr, double t_s)
{
    if (pr->table)
        return table_at(pr->table, pr->table->v_e_mps, t_s);
    if (t_s <= pr->t_s[0])
        return pr->v_e_mps[0];
    for (int i = 1; i < pr->n; i++) {
        if (t_s < pr->t_s[i]) {
            double f = (t_s - pr->t_s[i - 1]) / (pr->t_s[i] - pr->t_s[i - 1]);
            return pr->v_e_mps[i - 1] + f * (pr->v_e_mps[i] - pr->v_e_mps[i - 1]);
        }
    }
    return pr->v_e_mps[pr->n - 1];
}

double profile_travel(const struct profile *pr, int n_spans)
{
    double area = 0.0;
    for (int i = 1; i < pr->n; i++) {
        double dt = pr->t_s[i] - pr->t_s[i - 1];
        area += dt * (pr->v_p_mps - 0.5 * (pr->v_e_mps[i] + pr->v_e_mps[i - 1]));
    }
    return area / n_spans;
}

double profile_max_rise(const struct profile *pr, int n_spans)
{
    double area = 0.0, best = 0.0;
    for (int i = 1; i < pr->n; i++) {
        double dt = pr->t_s[i] - pr->t_s[i - 1];
        area += dt * (pr->v_p_mps - 0.5 * (pr->v_e_mps[i] + pr->v_e_mps[i - 1]));
        if (area > best)
            best = area;
    }
    return best / n_spans;
}
