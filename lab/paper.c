/* paper.c - see paper.h. */
#include "paper.h"
#include "units.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "ctl.h"
#include "fsutil.h"
#include "plot.h"
#include "hydraulics.h"
#include "plant.h"
#include "profile.h"
#include "sim.h"

#define LBF_S2_PER_IN (LBF / INCH) /* kg */

const double table1_boost_psi[TABLE1_ROWS] = {0, 66, 115, 165, 215, 265, 315};
const double table1_dt_lbf[TABLE1_ROWS] = {-319, -174, -116, 0, 116, 203, 348};

static void line(struct paper_line *l, int *n, int max, const char *what, double paper, double ours,
                 const char *unit, bool checked)
{
    if (*n >= max)
        return;
    struct paper_line *x = &l[(*n)++];
    snprintf(x->what, sizeof x->what, "%s", what);
    x->paper = paper;
    x->ours = ours;
    snprintf(x->unit, sizeof x->unit, "%s", unit);
    x->checked = checked;
}

int paper_static_000(const struct accum_config *cfg, struct paper_line *l, int max)
{
    const struct plant_params *p = &cfg->plant;
    int n = 0;
    double w = cfg->carriage_weight_n;
    double t_refl = (cfg->ctl.p_ref_pa * p->a_cyl_m2 - w) / p->n_spans;
    line(l, &n, max, "reflected sheet tension at P_ref", 1165, t_refl / LBF, "lbf", true);

    /* Pipe figures at the flow the paper worked them at (pipe.rated_flow, both cylinders). */
    struct pipe_params pp = p->pipe;
    pp.enabled = true;
    pipe_prepare(&pp);
    double q2 = cfg->pipe_rated_flow_m3ps;
    struct pipe_leg_result a, b;
    pipe_leg_drop(&pp, &pp.common, q2, &a);
    pipe_leg_drop(&pp, &pp.branch, 0.5 * q2, &b);
    line(l, &n, max, "Reynolds number A-X (laminar, < 2000)", 1954.5, a.re, "", true);
    line(l, &n, max, "Reynolds number X-cylinder", 977.3, b.re, "", true);
    line(l, &n, max, "elbow equivalent length A-X, L_e", 153.92, a.l_equiv_m / INCH, "in", true);
    line(l, &n, max, "fitting equivalent length X-cyl, L_e", 104.5, b.l_equiv_m / INCH, "in", true);
    line(l, &n, max, "pipe drop A-X", 6.4, a.dp_pa / PSI, "psi", true);
    line(l, &n, max, "pipe drop X-cylinder", 3.1, b.dp_pa / PSI, "psi", true);
    double total = a.dp_pa + b.dp_pa;
    line(l, &n, max, "pipe drop valve to cylinder", 9.4, total / PSI, "psi", true);
    /* The same at the rated ram speed the text states (1.65 in/s): information. */
    double q_rated = 2.0 * p->a_cyl_m2 * 1.65 * INCH;
    struct pipe_leg_result a2, b2;
    pipe_leg_drop(&pp, &pp.common, q_rated, &a2);
    pipe_leg_drop(&pp, &pp.branch, 0.5 * q_rated, &b2);
    line(l, &n, max, "  ... at the stated 1.65 in/s ram speed: A-X", 6.4, a2.dp_pa / PSI, "psi",
         false);
    line(l, &n, max, "  ... at 1.65 in/s: X-cylinder", 3.1, b2.dp_pa / PSI, "psi", false);

    /* Reflected mass 2 P_c A / g with the pressure at the cylinder (P_ref less the drop). */
    double p_c = cfg->ctl.p_ref_pa - total;
    double m_refl = 2.0 * p_c * p->a_cyl_m2 / p->g_mps2;
    line(l, &n, max, "reflected mass m_refl = 2 P_c A / g", 285.3, m_refl / LBF_S2_PER_IN,
         "lbf*s2/in", true);
    /* Oil volume: the pipe plus the cylinder over its ram stroke (half the carriage travel). */
    double d = pp.diameter_m;
    double v_pipe = M_PI * 0.25 * d * d * (pp.common.length_m + pp.branch.length_m);
    double v_cyl = p->a_cyl_m2 * 0.5 * p->travel_m;
    line(l, &n, max, "pipe volume pi/4 D^2 L", 893.7, v_pipe / IN3, "in3", true);
    line(l, &n, max, "cylinder volume A h (paper's own 71.5 x 200 = 14300)", 15188.2, v_cyl / IN3,
         "in3", false);
    double w_cyl = sqrt(p->beta_pa * p->a_cyl_m2 * p->a_cyl_m2 / (m_refl * (v_pipe + v_cyl)));
    line(l, &n, max, "cylinder resonance omega_cyl", 13.3, w_cyl, "rad/s", true);
    line(l, &n, max, "cylinder resonance f_cyl", 2.1, w_cyl / (2.0 * M_PI), "Hz", true);
    return n;
}

void paper_fit(const double *x, const double *y, int n, double *a, double *b)
{
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (int i = 0; i < n; i++) {
        sx += x[i];
        sy += y[i];
        sxx += x[i] * x[i];
        sxy += x[i] * y[i];
    }
    double den = n * sxx - sx * sx;
    *b = (n * sxy - sx * sy) / den;
    *a = (sy - *b * sx) / n;
}

int paper_table1(const struct accum_config *cfg, struct table1_result *out, char *err,
                 size_t errlen)
{
    static struct accum_config c;
    for (int i = 0; i < TABLE1_ROWS; i++) {
        c = *cfg;
        c.ctl.strategy = CTL_STRATEGY_PAPER;
        c.ctl.boost_pa = table1_boost_psi[i] * PSI;
        c.sim.scenario = SCN_ROLL_CHANGE;
        c.rc.bc_s = 12.0; /* long enough for a steady rise */
        c.rc.ef_s = 0.0;
        double t_b = c.rc.t_start_s + c.rc.ab_s;
        struct sim_outputs o = {0};
        /* "During upward motion": the steady rise, B + 4 s to C, against the second before A. */
        o.win_t0_s = t_b + 4.0;
        o.win_t1_s = t_b + c.rc.bc_s;
        o.pre_t0_s = c.rc.t_start_s - 1.0;
        o.pre_t1_s = c.rc.t_start_s;
        struct sim_summary s;
        int rc = sim_run(&c, &o, &s, err, errlen);
        if (rc != 0)
            return rc;
        out->sim_dt_lbf[i] = s.win_mean_meas_lbf - s.pre_mean_meas_lbf;
    }
    double a, b;
    paper_fit(table1_boost_psi, out->sim_dt_lbf, TABLE1_ROWS, &a, &b);
    out->slope_sim = b;
    out->zero_sim_psi = -a / b;
    paper_fit(table1_boost_psi, table1_dt_lbf, TABLE1_ROWS, &a, &b);
    out->slope_paper = b;
    out->zero_paper_psi = -a / b;
    return 0;
}

int paper_run(const struct accum_config *cfg, const char *dir, FILE *out, char *err, size_t errlen)
{
    if (mkdir_p(dir, err, errlen) != 0)
        return -1;
    struct paper_line l[PAPER_MAX_LINES];
    int n = paper_static_000(cfg, l, PAPER_MAX_LINES);
    fprintf(out, "Seed 000 (Pagilla et al. 2001), static figures from the preset\n");
    fprintf(out, "  %-54s %12s %12s  %-9s %s\n", "figure", "paper", "ours", "unit", "diff");
    for (int i = 0; i < n; i++) {
        double diff = l[i].paper != 0.0 ? 100.0 * (l[i].ours - l[i].paper) / l[i].paper : 0.0;
        fprintf(out, "  %-54s %12.5g %12.5g  %-9s %+6.1f %%%s\n", l[i].what, l[i].paper, l[i].ours,
                l[i].unit, diff, l[i].checked ? "" : "  (not checked)");
    }
    fprintf(out, "  The paper's cylinder volume 15188.2 in3 is not its own 71.5 in2 x 200 in; "
                 "beta is set so that\n  omega_cyl comes out of the preset's geometry.\n\n");

    struct table1_result t;
    int rc = paper_table1(cfg, &t, err, errlen);
    if (rc != 0)
        return rc;
    fprintf(out, "Seed 000, Table I by simulation: the paper's practice (P_ref 780 psi + boost "
                 "over 25 ft/min)\nthrough a roll change; load-cell change during the steady "
                 "rise\n");
    fprintf(out, "  %10s %14s %14s %10s\n", "boost psi", "paper dT lbf", "ours dT lbf", "diff");
    for (int i = 0; i < TABLE1_ROWS; i++)
        fprintf(out, "  %10.0f %14.0f %14.1f %+10.1f\n", table1_boost_psi[i], table1_dt_lbf[i],
                t.sim_dt_lbf[i], t.sim_dt_lbf[i] - table1_dt_lbf[i]);
    fprintf(out,
            "  slope: paper %.3f lbf/psi, ours %.3f lbf/psi (%+.1f %%); zero crossing: "
            "paper %.0f psi, ours %.0f psi\n\n",
            t.slope_paper, t.slope_sim, 100.0 * (t.slope_sim - t.slope_paper) / t.slope_paper,
            t.zero_paper_psi, t.zero_sim_psi);

    char path[4096];
    snprintf(path, sizeof path, "%s/table1.dat", dir);
    struct outfile of;
    FILE *f = outfile_open(&of, path, OUT_REPLACE, err, errlen);
    if (!f)
        return -1;
    fprintf(f, "# boost_psi paper_dT_lbf sim_dT_lbf\n");
    for (int i = 0; i < TABLE1_ROWS; i++)
        fprintf(f, "%g %g %.3f\n", table1_boost_psi[i], table1_dt_lbf[i], t.sim_dt_lbf[i]);
    if (outfile_close(&of, err, errlen) != 0)
        return -1;
    static char gpath[8400];
    static struct plot_files pf;
    const char *gdir = pf.gdir;
    if (gp_path(path, gpath, sizeof gpath, err, errlen) != 0 ||
        !(f = plot_script(&pf, dir, "table1", err, errlen)))
        return -1;
    fprintf(f,
            "set terminal pngcairo size 900,600 font 'Sans,11'\nset output '%s/table1.png'\n"
            "set title 'Table I: load-cell change during upward motion vs pressure boost'\n"
            "set xlabel 'pressure boost (psi)'\nset ylabel 'load cell {/Symbol D}T (lbf)'\n"
            "set grid\nset key top left\n"
            "plot '%s' using 1:2 with linespoints pt 7 ps 1.5 lw 2 title 'paper (ALCOA line)', "
            "'' using 1:3 with linespoints pt 5 ps 1.2 lw 2 title 'simulated (preset)'\n",
            gdir, gpath);
    const char *pngs[] = {pf.png};
    if (outfile_close(&pf.of, err, errlen) != 0 ||
        gnuplot_run(pf.gp, pngs, 1, false, err, errlen) != 0)
        return -1;
    fprintf(out, "plots: %s/table1.png\n\n", dir);
    rc = paper_spans_plot(cfg, dir, out, err, errlen);
    if (rc != 0)
        return rc;
    return paper_001_run(cfg, dir, out, err, errlen);
}

/* The span model's effects the averaged model cannot show: the tension loss along the spans
 * from bearing friction, and the tension differences while the line accelerates (idler
 * inertia). The model-based controller runs the start of a roll change on noise-free sensors. */
int paper_spans_plot(const struct accum_config *cfg, const char *dir, FILE *out, char *err,
                     size_t errlen)
{
    struct plant_params p = cfg->plant;
    p.model = PLANT_SPANS;
    struct roll_change_params rc = cfg->rc;
    struct profile pr;
    if (profile_roll_change(&rc, p.n_spans, &pr, err, errlen) != 0)
        return -1;
    struct ctl_coef c = cfg->ctl;
    struct ctl_state cs;
    ctl_init(&cs);
    struct plant_state s;
    double p0 = (p.m_c_kg * p.g_mps2 + p.n_spans * c.t_ref_n) / p.a_cyl_m2;
    plant_init_equilibrium(&p, &s, cfg->sim.x_start_m, p0, pr.v_p_mps);
    char path[4096], prof[4096];
    snprintf(path, sizeof path, "%s/spans_time.dat", dir);
    snprintf(prof, sizeof prof, "%s/spans_profile.dat", dir);
    struct outfile of, ofp;
    FILE *f = outfile_open(&of, path, OUT_REPLACE, err, errlen);
    if (!f)
        return -1;
    FILE *fp = outfile_open(&ofp, prof, OUT_REPLACE, err, errlen);
    if (!fp) {
        outfile_abort(&of);
        return -1;
    }
    double t_rest = rc.t_start_s - 0.5, t_acc = rc.t_start_s + 0.5 * rc.ab_s,
           t_steady = rc.t_start_s + rc.ab_s + 0.5 * rc.bc_s;
    double snap[3][PLANT_MAX_SPANS];
    double dt = c.dt_s, t_end = rc.t_start_s + rc.ab_s + rc.bc_s + rc.cd_s + 3.0;
    int n = (int)llround(t_end / dt);
    for (int k = 0; k < n; k++) {
        double t = k * dt;
        double t_exit = plant_span_tension(&p, &s, p.n_spans);
        struct ctl_in in = {.t_meas_n = t_exit,
                            .t_ok = true,
                            .p_meas_pa = s.p_c_pa,
                            .p_ok = true,
                            .v_p_mps = s.v_p_mps,
                            .v_e_mps = s.v_e_mps,
                            .v_p_ref_mps = pr.v_p_mps,
                            .v_e_ref_mps = profile_exit_ref(&pr, t),
                            .v_ref_ok = true,
                            .enable = true,
                            .spool_track = s.x_v};
        struct ctl_out o;
        ctl_step(&c, &cs, &in, &o);
        struct plant_input pi = {o.spool_cmd, pr.v_p_mps, profile_exit_ref(&pr, t)};
        plant_advance(&p, &s, &pi, dt);
        fprintf(f, "%.3f %.3f %.3f %.3f %.3f\n", t + dt, s.t_span_n[0] / LBF,
                s.t_span_n[p.n_spans / 2] / LBF, s.t_span_n[p.n_spans - 1] / LBF, s.t_c_n / LBF);
        double ts[3] = {t_rest, t_acc, t_steady};
        for (int q = 0; q < 3; q++)
            if (fabs(t + dt - ts[q]) < 0.5 * dt)
                for (int j = 0; j < p.n_spans; j++)
                    snap[q][j] = s.t_span_n[j];
    }
    for (int j = 0; j < p.n_spans; j++)
        fprintf(fp, "%d %.3f %.3f %.3f\n", j + 1, snap[0][j] / LBF, snap[1][j] / LBF,
                snap[2][j] / LBF);
    if (outfile_close(&of, err, errlen) != 0) {
        outfile_abort(&ofp);
        return -1;
    }
    if (outfile_close(&ofp, err, errlen) != 0)
        return -1;
    static char gprof[8400], gpath[8400];
    static struct plot_files pf;
    const char *gdir = pf.gdir;
    if (gp_path(prof, gprof, sizeof gprof, err, errlen) != 0 ||
        gp_path(path, gpath, sizeof gpath, err, errlen) != 0 ||
        !(f = plot_script(&pf, dir, "spans", err, errlen)))
        return -1;
    fprintf(f,
            "set terminal pngcairo size 1000,800 font 'Sans,11'\nset output '%s/spans.png'\n"
            "set grid\nset multiplot layout 2,1 title '34-span model (J %.3g kg m2, B %.3g N m s "
            "per roll), start of a roll change'\n"
            "set xlabel 'span j (1 = entry, 34 = exit, the load cell)'\n"
            "set ylabel 'span tension (lbf)'\nset key outside right\n"
            "plot '%s' using 1:2 with linespoints pt 7 title 'line running, carriage still', "
            "'' using 1:3 with linespoints pt 5 title 'exit decelerating (AB)', "
            "'' using 1:4 with linespoints pt 9 title 'carriage rising steadily (BC)'\n"
            "set xlabel 'time (s)'\n"
            "plot '%s' using 1:2 with lines title 'span 1', '' using 1:3 with lines title "
            "'span 17', '' using 1:4 with lines lw 2 title 'span 34', '' using 1:5 with lines "
            "dt 2 title 'average'\n"
            "unset multiplot\n",
            gdir, p.roll_inertia_kgm2, p.bearing_nms, gprof, gpath);
    const char *pngs[] = {pf.png};
    if (outfile_close(&pf.of, err, errlen) != 0 ||
        gnuplot_run(pf.gp, pngs, 1, false, err, errlen) != 0)
        return -1;
    fprintf(out,
            "Seed 000, the span model: exit - entry span tension %.1f lbf at rest (bearing "
            "friction), %.1f lbf while the exit decelerates (idler inertia), %.1f lbf in "
            "steady rise\nplots: %s/spans.png\n\n",
            (snap[0][p.n_spans - 1] - snap[0][0]) / LBF,
            (snap[1][p.n_spans - 1] - snap[1][0]) / LBF,
            (snap[2][p.n_spans - 1] - snap[2][0]) / LBF, dir);
    return 0;
}
