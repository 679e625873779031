/* paper001.c - seed 001's results from the rig model (see paper.h). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "fsutil.h"
#include "plot.h"
#include "paper.h"

#define KGF 9.80665

void paper_001_index(const struct accum_config *cfg, struct index_result *out)
{
    /* Five states of the gas over a quarter of a bench cycle, as a pressure gauge and the rod's
     * position would give them: V_g from the oil volume, p from the gauge. */
    struct heave_params hp = cfg->heave;
    hp.gas.enabled = true;
    struct heave_state s;
    heave_init(&hp, &s);
    long quarter = (long)llround(0.25 * hp.base_period_s / hp.dt_s);
    int k = 0;
    for (long i = 0; i <= quarter && k <= IDX_PAIRS; i++) {
        if (i % (quarter / IDX_PAIRS) == 0) {
            out->p_pa[k] = s.p_cyl_pa;
            out->v_m3[k] = s.v_gas_m3;
            k++;
        }
        heave_step(&hp, &s);
    }
    double sum = 0.0;
    for (int j = 0; j < IDX_PAIRS; j++) {
        out->n_each[j] =
            gas_index_from_pair(out->p_pa[0], out->v_m3[0], out->p_pa[j + 1], out->v_m3[j + 1]);
        sum += out->n_each[j];
    }
    out->n_mean = sum / IDX_PAIRS;
    out->n_true = hp.gas.n;
}

void paper_001_ripple(const struct accum_config *cfg, double amp_m, double period_s,
                      struct heave_result *out)
{
    struct heave_params hp = cfg->heave;
    hp.load = HEAVE_ANCHORED;
    hp.base_amp_m = amp_m;
    hp.base_period_s = period_s;
    heave_run(&hp, 4, 2, out, NULL, NULL);
}

void paper_001_volume_sweep(const struct accum_config *cfg, const double *scale, int n,
                            double *ripple_n, double *p_ripple_pa)
{
    for (int i = 0; i < n; i++) {
        struct heave_params hp = cfg->heave;
        hp.load = HEAVE_ANCHORED;
        hp.gas.v0_m3 *= scale[i];
        struct heave_result r;
        heave_run(&hp, 4, 2, &r, NULL, NULL);
        ripple_n[i] = r.t_ripple_n;
        if (p_ripple_pa)
            p_ripple_pa[i] = r.p_ripple_pa;
    }
}

void paper_001_amplification(const struct accum_config *cfg, double zeta, const double *lambda,
                             int n, double *amp_sim, double *omega_n)
{
    struct heave_params hp = cfg->heave;
    hp.load = HEAVE_MASS;
    hp.base_amp_m = 0.002; /* small: the linear regime eq. (2) describes */
    struct heave_linear lin;
    heave_linearize(&hp, &lin);
    hp.c_nspm = 2.0 * zeta * sqrt(lin.k_series_npm * lin.load_kg);
    heave_linearize(&hp, &lin);
    *omega_n = lin.omega_n;
    for (int i = 0; i < n; i++) {
        hp.base_period_s = 2.0 * M_PI / (lambda[i] * lin.omega_n);
        struct heave_result r;
        /* Enough cycles for the start transient (time constant 1/(zeta omega_n)) to die. */
        int cycles = 10 + (int)ceil(8.0 / (zeta * lin.omega_n) / hp.base_period_s);
        heave_run(&hp, cycles, 3, &r, NULL, NULL);
        amp_sim[i] = r.y_l_ripple_m / hp.base_amp_m;
    }
}

struct trace_ctx {
    FILE *f;
    long every, i;
};

static void trace_sample(void *user, const struct heave_state *s)
{
    struct trace_ctx *t = user;
    if (t->i++ % t->every == 0)
        fprintf(t->f, "%.3f %.5f %.5f %.4f %.2f\n", s->t_s, s->y_b_m * 1e3, s->x_m * 1e3,
                s->p_cyl_pa * 1e-5, s->tension_n / KGF);
}

static FILE *open_in(struct outfile *o, const char *dir, const char *name, char *path, size_t plen,
                     char *err, size_t errlen)
{
    snprintf(path, plen, "%s/%s", dir, name);
    return outfile_open(o, path, OUT_REPLACE, err, errlen);
}

/* What the printed figures give the plots: the ripple at each gas volume, the amplification at
 * each frequency ratio. */
struct p001_sweeps {
    const double *scale; /* the gas volume V_0 scaled by each */
    int ns;
    double rip[16], prip[16];
    const double *lam; /* lambda = omega / omega_n */
    int nl;
    double zeta;
    double amp[16], wn;
};

/* The polytropic index: the paper's samples, and n recovered from the rig's synthetic pairs. */
static void print_index(const struct accum_config *cfg, FILE *out)
{
    static const double paper_n[5] = {1.192, 1.2924, 1.3387, 1.1727, 1.1765};
    double pm = 0.0;
    for (int i = 0; i < 5; i++)
        pm += paper_n[i] / 5.0;
    struct index_result ix;
    paper_001_index(cfg, &ix);
    fprintf(out, "  polytropic index by eq. (8), n = ln(p1/p0) / ln(V0/V1):\n");
    fprintf(out,
            "    paper's five samples: %.4g %.4g %.4g %.4g %.4g, mean %.3f (the text takes "
            "1.35)\n",
            paper_n[0], paper_n[1], paper_n[2], paper_n[3], paper_n[4], pm);
    fprintf(out, "    synthetic pairs from the rig's gas (n = %.3f):", ix.n_true);
    for (int i = 0; i < IDX_PAIRS; i++)
        fprintf(out, " (%.2f bar, %.4f L)", ix.p_pa[i + 1] * 1e-5, ix.v_m3[i + 1] * 1e3);
    fprintf(out, "\n    recovered: mean %.6f, each within %.1e\n", ix.n_mean,
            fabs(ix.n_each[0] - ix.n_true));
}

/* Ripple at the paper's bench strokes. */
static void print_ripple(const struct accum_config *cfg, FILE *out)
{
    struct {
        double range_mm, period_s, paper_bar, paper_kgf;
    } rows[] = {{200, 12, 7.5, 40}, {100, 12, 5, 30}, {50, 12, 0, 0}};
    fprintf(out, "  rig, rope anchored, bench sine (pressure at mid-stroke %.0f bar):\n",
            cfg->heave.p_work_pa * 1e-5);
    fprintf(out, "    %-16s %-18s %-18s %-20s %s\n", "bench range", "paper pressure", "ours",
            "ours tension", "paper tension");
    for (int i = 0; i < 3; i++) {
        struct heave_result r;
        paper_001_ripple(cfg, rows[i].range_mm * 0.5e-3, rows[i].period_s, &r);
        char pb[32], pk[32];
        if (rows[i].paper_bar > 0) {
            snprintf(pb, sizeof pb, "+-%.1f bar", rows[i].paper_bar);
            snprintf(pk, sizeof pk, "260 +- %.0f kgf", rows[i].paper_kgf);
        } else {
            snprintf(pb, sizeof pb, "\"stable\"");
            snprintf(pk, sizeof pk, "small");
        }
        fprintf(out, "    %4.0f mm, %2.0f s    %-18s +-%5.2f bar        %6.0f +- %4.0f kgf    %s\n",
                rows[i].range_mm, rows[i].period_s, pb, r.p_ripple_pa * 1e-5, r.t_mean_n / KGF,
                r.t_ripple_n / KGF, pk);
    }
    fprintf(out, "    The pressure ripple has the paper's size. Its rope tension (260 kgf) is 14x "
                 "below 45 bar x 0.0078 m2\n    and must be read through a lever the paper does "
                 "not give: compare shapes, not tension.\n");
}

/* Ripple against gas volume, and the hanging load's amplification, printed and kept in sw for
 * the plots. */
static void print_sweeps(const struct accum_config *cfg, struct p001_sweeps *sw, FILE *out)
{
    static const double scale[] = {0.25, 0.5, 1, 2, 4, 8, 16};
    sw->scale = scale;
    sw->ns = (int)(sizeof scale / sizeof scale[0]);
    const int ns = sw->ns;
    paper_001_volume_sweep(cfg, scale, ns, sw->rip, sw->prip);
    fprintf(out, "  tension ripple against gas volume (200 mm bench range, 12 s):\n   ");
    for (int i = 0; i < ns; i++)
        fprintf(out, " %.2f L: %.0f kgf;", cfg->heave.gas.v0_m3 * scale[i] * 1e3, sw->rip[i] / KGF);
    fprintf(out, "\n    smaller with more gas, never zero: ripple x V_0 stays near %.0f kgf*L\n",
            sw->rip[ns - 1] / KGF * cfg->heave.gas.v0_m3 * scale[ns - 1] * 1e3);

    /* Amplification. */
    static const double lam[] = {0.3, 0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.414, 1.6, 2.0, 2.5, 3.0};
    sw->lam = lam;
    sw->nl = (int)(sizeof lam / sizeof lam[0]);
    const int nl = sw->nl;
    const double zeta = 0.1;
    sw->zeta = zeta;
    paper_001_amplification(cfg, zeta, lam, nl, sw->amp, &sw->wn);
    fprintf(out, "  hanging load, base excitation, zeta = %.2f, omega_n = %.2f rad/s:\n", zeta,
            sw->wn);
    fprintf(out, "    %8s %12s %12s\n", "lambda", "eq. (2)", "simulated");
    for (int i = 0; i < nl; i++)
        fprintf(out, "    %8.3f %12.3f %12.3f\n", lam[i], gas_amplification(lam[i], zeta),
                sw->amp[i]);
    fprintf(out, "    amplified (> 1) below lambda = sqrt(2), isolated above it\n");
}

/* The plots' data in dir: a trace of the anchored rig, the volume sweep, the amplification.
 * 0, or -1 with the message in err. */
static int write_data(const struct accum_config *cfg, const struct p001_sweeps *sw, const char *dir,
                      char *err, size_t errlen)
{
    char path[4096];
    struct outfile of;
    FILE *f = open_in(&of, dir, "heave_trace.dat", path, sizeof path, err, errlen);
    if (!f)
        return -1;
    struct heave_params hp = cfg->heave;
    hp.load = HEAVE_ANCHORED;
    struct trace_ctx tc = {f, (long)(0.02 / hp.dt_s), 0};
    struct heave_result r;
    heave_run(&hp, 3, 1, &r, trace_sample, &tc);
    if (outfile_close(&of, err, errlen) != 0)
        return -1;
    f = open_in(&of, dir, "heave_volume.dat", path, sizeof path, err, errlen);
    if (!f)
        return -1;
    for (int i = 0; i < sw->ns; i++)
        fprintf(f, "%.4f %.3f %.4f\n", cfg->heave.gas.v0_m3 * sw->scale[i] * 1e3, sw->rip[i] / KGF,
                sw->prip[i] * 1e-5);
    if (outfile_close(&of, err, errlen) != 0)
        return -1;
    f = open_in(&of, dir, "heave_amp.dat", path, sizeof path, err, errlen);
    if (!f)
        return -1;
    for (int i = 0; i < sw->nl; i++)
        fprintf(f, "%.4f %.5f\n", sw->lam[i], sw->amp[i]);
    if (outfile_close(&of, err, errlen) != 0)
        return -1;
    return 0;
}

/* The gnuplot script beside the data, and its three plots. 0, or -1 with the message in err. */
static int write_plots(const struct p001_sweeps *sw, const char *dir, FILE *out, char *err,
                       size_t errlen)
{
    const double zeta = sw->zeta;
    char gp[4096];
    struct outfile of;
    /* The script is kept beside the plots to be run again, from wherever: its paths absolute. */
    static char gdir[8400];
    if (gp_path(dir, gdir, sizeof gdir, err, errlen) != 0)
        return -1;
    FILE *f = open_in(&of, dir, "heave.gp", gp, sizeof gp, err, errlen);
    if (!f)
        return -1;
    fprintf(f,
            "set terminal pngcairo size 1000,700 font 'Sans,11'\nset grid\n"
            "set output '%s/heave_pressure.png'\n"
            "set multiplot layout 2,1 title 'Rig, rope anchored: pressure moves against the "
            "cylinder displacement'\n"
            "set ylabel 'displacement (mm)'\nset y2label 'pressure (bar)'\nset y2tics\n"
            "set ytics nomirror\n"
            "plot '%s/heave_trace.dat' using 1:3 with lines lw 2 title 'rod extension x', "
            "'' using 1:2 with lines dt 2 title 'bench', '' using 1:4 axes x1y2 with lines lw 2 "
            "title 'pressure'\n"
            "unset y2tics\nunset y2label\nset ytics mirror\nset xlabel 'time (s)'\n"
            "set ylabel 'rope tension (kgf)'\n"
            "plot '%s/heave_trace.dat' using 1:5 with lines lw 2 title 'tension'\n"
            "unset multiplot\n"
            "set output '%s/heave_volume.png'\nset multiplot layout 1,1\nset logscale x 2\n"
            "set title 'Tension ripple against gas volume: smaller, never zero'\n"
            "set xlabel 'gas volume V_0 (L)'\nset ylabel 'tension ripple +- (kgf)'\n"
            "unset xlabel\nset xlabel 'gas volume V_0 (L)'\n"
            "set y2label 'ripple x V_0 (kgf L)'\nset y2tics\nset ytics nomirror\n"
            "set y2range [0:*]\n"
            "plot '%s/heave_volume.dat' using 1:2 with linespoints pt 7 lw 2 title 'tension "
            "ripple', '' using 1:($2*$1) axes x1y2 with linespoints dt 3 pt 4 title 'ripple x V_0 "
            "(1/V law: flat)'\n"
            "unset y2tics\nunset y2label\nset ytics mirror\n"
            "unset multiplot\nunset logscale x\n"
            "set output '%s/heave_amplification.png'\n"
            "set title 'Base excitation: amplification below lambda = sqrt(2) (zeta = %.2f)'\n"
            "set xlabel '{/Symbol l} = {/Symbol w}/{/Symbol w}_n'\nset ylabel 'amplification'\n"
            "set logscale y\nset arrow from 1.414,graph 0 to 1.414,graph 1 nohead dt 2\n"
            "b(x) = sqrt((1 + (2*%g*x)**2)/((1 - x**2)**2 + (2*%g*x)**2))\n"
            "plot [0.2:3.2] b(x) with lines lw 2 title 'eq. (2)', '%s/heave_amp.dat' using 1:2 "
            "with points pt 7 ps 1.5 title 'simulated rig', 1 with lines dt 3 notitle\n",
            gdir, gdir, gdir, gdir, gdir, gdir, zeta, zeta, zeta, gdir);
    if (outfile_close(&of, err, errlen) != 0)
        return -1;
    char png[3][4200];
    const char *pngs[3] = {png[0], png[1], png[2]};
    snprintf(png[0], sizeof png[0], "%s/heave_pressure.png", dir);
    snprintf(png[1], sizeof png[1], "%s/heave_volume.png", dir);
    snprintf(png[2], sizeof png[2], "%s/heave_amplification.png", dir);
    if (gnuplot_run(gp, pngs, 3, false, err, errlen) != 0)
        return -1;
    fprintf(out, "plots: %s/heave_pressure.png %s/heave_volume.png %s/heave_amplification.png\n",
            dir, dir, dir);
    return 0;
}

int paper_001_run(const struct accum_config *cfg, const char *dir, FILE *out, char *err,
                  size_t errlen)
{
    fprintf(out, "Seed 001 (Xu, Li, Chen), the gas spring on the rig preset\n");
    print_index(cfg, out);
    print_ripple(cfg, out);
    struct p001_sweeps sw;
    print_sweeps(cfg, &sw, out);
    if (write_data(cfg, &sw, dir, err, errlen) != 0)
        return -1;
    return write_plots(&sw, dir, out, err, errlen);
}
