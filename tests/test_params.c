/* The parameter table: defaults in range, units converted, bad values refused with messages
 * that name the parameter and the limit, the INI file, presets and the printed list. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "params.h"

/* a == b within tol, naming both on failure (cmocka 1.1 has no double assertion). */
#define assert_near(a, b, tol)                                                                     \
    do {                                                                                           \
        double a_ = (a), b_ = (b);                                                                 \
        if (!(fabs(a_ - b_) <= (tol)))                                                             \
            fail_msg("%s = %.12g, expected %s = %.12g (within %g)", #a, a_, #b, b_,                \
                     (double)(tol));                                                               \
    } while (0)

static void test_defaults_in_range(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[512], buf[128];
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (p->type == PT_REAL || p->type == PT_INT) {
            if (!(p->def >= p->min && p->def <= p->max))
                fail_msg("%s: default %g outside %g..%g", p->name, p->def, p->min, p->max);
        }
        if (p->type == PT_REAL)
            assert_true(unit_scale(p->q, p->unit) > 0.0);
        assert_non_null(p->help);
        assert_true(strlen(p->help) > 5);
        /* Each formatted value reads back to the same setting. */
        param_format(&c, p, buf, sizeof buf);
        static struct accum_config d;
        d = c;
        if (param_set(&d, p->name, buf, err, sizeof err) != 0)
            fail_msg("%s: '%s' does not read back: %s", p->name, buf, err);
        /* Names are unique. */
        assert_ptr_equal(param_find(p->name), p);
    }
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
}

static double get(const struct accum_config *c, const char *name)
{
    const struct param_def *p = param_find(name);
    assert_non_null(p);
    return *(const double *)((const char *)c + p->offset);
}

static void test_units_convert(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[512];
    assert_int_equal(param_set(&c, "p_ref", "780psi", err, sizeof err), 0);
    assert_true(fabs(get(&c, "p_ref") - 5.37791e6) < 10.0);
    assert_int_equal(param_set(&c, "p_ref", "5.4MPa", err, sizeof err), 0);
    assert_true(fabs(get(&c, "p_ref") - 5.4e6) < 1e-3);
    assert_int_equal(param_set(&c, "p_ref", "53.8 bar", err, sizeof err), 0);
    assert_true(fabs(get(&c, "p_ref") - 5.38e6) < 1e-3);
    assert_int_equal(param_set(&c, "p_ref", "800", err, sizeof err), 0); /* bare: psi */
    assert_true(fabs(get(&c, "p_ref") - 800 * 6894.757293168) < 1e-6);
    assert_int_equal(param_set(&c, "profile.v_process", "561ft/min", err, sizeof err), 0);
    assert_true(fabs(get(&c, "profile.v_process") - 2.84988) < 1e-5);
    assert_int_equal(param_set(&c, "profile.v_process", "2.5m/s", err, sizeof err), 0);
    assert_true(fabs(get(&c, "profile.v_process") - 2.5) < 1e-12);
    assert_int_equal(param_set(&c, "plant.carriage_weight", "16134lbf", err, sizeof err), 0);
    assert_true(fabs(get(&c, "plant.carriage_weight") - 71767.6) < 0.1);
    assert_int_equal(param_set(&c, "t_ref", "5186 N", err, sizeof err), 0);
    assert_true(fabs(get(&c, "t_ref") - 5186.0) < 1e-9);
    assert_int_equal(param_set(&c, "sim.x_start", "1m", err, sizeof err), 0);
    assert_true(fabs(get(&c, "sim.x_start") - 1.0) < 1e-12);
    assert_int_equal(param_set(&c, "pid.kp", "0.04 1/bar", err, sizeof err), 0);
    assert_true(fabs(get(&c, "pid.kp") - 0.04e-5) < 1e-15);
    assert_int_equal(param_set(&c, "profile.ab", "500ms", err, sizeof err), 0);
    assert_true(fabs(get(&c, "profile.ab") - 0.5) < 1e-12);
}

/* Each bad value is refused with a message holding every fragment, and changes nothing. */
static void refuse(const char *name, const char *value, const char *const *frags)
{
    static struct accum_config c, before;
    config_defaults(&c);
    before = c;
    char err[512] = "";
    if (param_set(&c, name, value, err, sizeof err) == 0)
        fail_msg("%s=%s was accepted", name, value);
    for (int i = 0; frags[i]; i++)
        if (!strstr(err, frags[i]))
            fail_msg("%s=%s: message '%s' lacks '%s'", name, value, err, frags[i]);
    assert_memory_equal(&c, &before, sizeof c);
}

static void test_bad_values_refused(void **st)
{
    (void)st;
    refuse("no.such", "1", (const char *[]){"no.such", "unknown parameter", NULL});
    refuse("pid.kp", "-1", (const char *[]){"pid.kp", "out of range", ">= 0", NULL});
    refuse("pid.kp", "1", (const char *[]){"pid.kp", "<= 0.1", NULL});
    refuse("p_ref", "780parsec", (const char *[]){"p_ref", "parsec", "pressure", "psi", NULL});
    refuse("p_ref", "780lbf", (const char *[]){"p_ref", "lbf", "not a pressure unit", NULL});
    refuse("p_ref", "1300psi", (const char *[]){"p_ref", "<= 1200 psi", NULL});
    refuse("p_ref", "9MPa", (const char *[]){"p_ref", "out of range", NULL});
    refuse("p_ref", "abc", (const char *[]){"p_ref", "not a number", NULL});
    refuse("p_ref", "", (const char *[]){"p_ref", "empty", NULL});
    refuse("p_ref", "nan", (const char *[]){"p_ref", "not a", NULL});
    refuse("p_ref", "inf", (const char *[]){"p_ref", NULL});
    refuse("p_ref", "1e999", (const char *[]){"p_ref", "finite", NULL});
    refuse("p_ref", "0x300", (const char *[]){"p_ref", "decimal", NULL});
    refuse("p_ref", "7 80", (const char *[]){"p_ref", "unit '80'", NULL});
    refuse("strategy", "best", (const char *[]){"strategy", "paper, pid, full", NULL});
    refuse("comp.friction", "maybe", (const char *[]){"comp.friction", "boolean", NULL});
    refuse("plant.n_spans", "3.5", (const char *[]){"plant.n_spans", "whole number", NULL});
    refuse("plant.n_spans", "0", (const char *[]){"plant.n_spans", ">= 1", NULL});
    refuse("sim.seed", "99999999999999999999", (const char *[]){"sim.seed", NULL});
}

static void test_assignment(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[512];
    assert_int_equal(param_set_assignment(&c, "strategy=paper", err, sizeof err), 0);
    assert_int_equal(c.ctl.strategy, CTL_STRATEGY_PAPER);
    assert_int_equal(param_set_assignment(&c, "strategy", err, sizeof err), -1);
    assert_non_null(strstr(err, "name=value"));
    assert_int_equal(param_set_assignment(&c, "=3", err, sizeof err), -1);
}

static char *write_tmp(const char *text)
{
    static char path[64];
    strcpy(path, "/tmp/accum-test-XXXXXX");
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    fputs(text, f);
    fclose(f);
    return path;
}

static void test_ini(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[512];
    char *path = write_tmp("; a comment\np_ref = 800psi\nstrategy = pid\n\n[pid]\nkp = 0.002\n"
                           "[friction]\ncoulomb_up = 9000 lbf\n");
    assert_int_equal(config_load_ini(&c, path, err, sizeof err), 0);
    assert_true(fabs(c.ctl.p_ref_pa - 800 * 6894.757293168) < 1e-6);
    assert_int_equal(c.ctl.strategy, CTL_STRATEGY_PID);
    assert_true(fabs(c.ctl.pressure.kp - 0.002 / 6894.757293168) < 1e-15);
    assert_true(fabs(c.plant_fr.coulomb_up_n - 9000 * 4.4482216152605) < 1e-6);
    unlink(path);
    /* A bad line: the file, the line and the parameter are named. */
    path = write_tmp("p_ref = 800\n[pid]\nkp = -3\n");
    assert_int_equal(config_load_ini(&c, path, err, sizeof err), -1);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, ":3:"));
    assert_non_null(strstr(err, "pid.kp"));
    unlink(path);
    path = write_tmp("[pid\nkp = 1\n");
    assert_int_equal(config_load_ini(&c, path, err, sizeof err), -1);
    assert_non_null(strstr(err, ":1:"));
    unlink(path);
    assert_int_equal(config_load_ini(&c, "/nonexistent/accum.ini", err, sizeof err), -1);
    assert_non_null(strstr(err, "/nonexistent/accum.ini"));
}

static void test_finalize_cross_checks(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(param_set(&c, "plant.n_spans", "10", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "sensor.load_cell.span", "20", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "sensor.load_cell.span"));
    config_defaults(&c);
    assert_int_equal(param_set(&c, "p_ref_min", "1100", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "p_ref_max", "1000", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "p_ref_min"));
    /* Derived values follow the settings. */
    config_defaults(&c);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_true(fabs(c.plant.m_c_kg * c.plant.g_mps2 / 4.4482216152605 - 16134) < 1e-6);
    assert_true(fabs(c.plant.fr.static_up_n / c.plant.fr.coulomb_up_n - 1.02) < 1e-12);
    /* Full spool passes at least twice the rated 118 in3/s per cylinder at 420 psi. */
    double q = c.plant.k_q * sqrt(420 * 6894.757293168) / 1.6387064e-5;
    assert_true(q >= 2 * 118.0);
}

static void test_presets(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(config_apply_preset(&c, "alcoa-hard-breakaway", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_true(fabs(c.plant.fr.static_up_n / c.plant.fr.coulomb_up_n - 1.2) < 1e-12);
    assert_int_equal(config_apply_preset(&c, "nope", err, sizeof err), -1);
    assert_non_null(strstr(err, "nope"));
    /* The table's names, each one applicable, the default first. */
    assert_true(config_preset_count() >= 3);
    assert_string_equal(config_preset_name(0), "alcoa");
    assert_null(config_preset_name(-1));
    assert_null(config_preset_name(config_preset_count()));
    for (int i = 0; i < config_preset_count(); i++) {
        config_defaults(&c);
        assert_int_equal(config_apply_preset(&c, config_preset_name(i), err, sizeof err), 0);
        assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    }
}

/* Finalising is a function of the settings: twice is once, on every preset and with a friction
 * mismatch set (a live set re-finalises the running configuration). */
static void test_finalize_twice_is_once(void **st)
{
    (void)st;
    static struct accum_config a, b;
    char err[512];
    for (int i = 0; i < config_preset_count(); i++) {
        config_defaults(&a);
        assert_int_equal(config_apply_preset(&a, config_preset_name(i), err, sizeof err), 0);
        assert_int_equal(param_set(&a, "friction.scale", "2", err, sizeof err), 0);
        assert_int_equal(config_finalize(&a, err, sizeof err), 0);
        b = a;
        assert_int_equal(config_finalize(&b, err, sizeof err), 0);
        if (memcmp(&a, &b, sizeof a) != 0)
            fail_msg("preset %s: a second finalize changed the configuration",
                     config_preset_name(i));
    }
    /* The scale acts once: the plant's friction is the setting times the scale, and the setting
     * reads back as set. */
    const struct param_def *cu = param_find("friction.coulomb_up");
    assert_non_null(cu);
    double set = param_value_si(&a, cu);
    assert_near(a.plant.fr.coulomb_up_n, 2.0 * set, 1e-9 * set);
}

/* A live set changes that parameter and what is derived from it, nothing else: for every live
 * parameter, every other parameter reads as before, and so do the plant and the controller's
 * model. */
static void test_live_set_changes_nothing_else(void **st)
{
    (void)st;
    static struct accum_config base, c;
    char err[512], val[64];
    config_defaults(&base);
    assert_int_equal(param_set(&base, "friction.scale", "2", err, sizeof err), 0);
    assert_int_equal(config_finalize(&base, err, sizeof err), 0);
    int tried = 0;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!(p->flags & PF_LIVE) || p->type == PT_STRING)
            continue;
        c = base;
        double now = param_value_si(&c, p);
        if (p->type == PT_BOOL)
            snprintf(val, sizeof val, "%s", now != 0.0 ? "off" : "on");
        else if (p->type == PT_ENUM)
            snprintf(val, sizeof val, "%s", p->enum_names[now == 0.0 ? 1 : 0]);
        else if (p->type == PT_INT)
            snprintf(val, sizeof val, "%d", (int)now == (int)p->max ? (int)p->min : (int)p->max);
        else {
            /* Halfway between the value and a limit, in the table's unit. */
            double u = now / unit_scale(p->q, p->unit);
            double to = u < 0.5 * (p->min + p->max) ? p->max : p->min;
            snprintf(val, sizeof val, "%.9g %s", 0.5 * (u + to), p->unit);
        }
        if (param_set(&c, p->name, val, err, sizeof err) != 0)
            fail_msg("%s = %s: %s", p->name, val, err);
        if (config_finalize(&c, err, sizeof err) != 0)
            continue; /* a cross-parameter limit refuses it: nothing is applied */
        tried++;
        for (size_t j = 0; j < param_count; j++) {
            const struct param_def *q = &param_table[j];
            if (q == p || q->type == PT_STRING)
                continue;
            if (param_value_si(&c, q) != param_value_si(&base, q))
                fail_msg("set %s = %s changed %s", p->name, val, q->name);
        }
        if (memcmp(&c.plant, &base.plant, sizeof c.plant) != 0)
            fail_msg("set %s = %s changed the plant", p->name, val);
        if (memcmp(&c.ctl.model, &base.ctl.model, sizeof c.ctl.model) != 0)
            fail_msg("set %s = %s changed the controller's model", p->name, val);
    }
    assert_true(tried > 40);
}

/* The simulated plant and the controller's model are set apart: plant.* moves the plant only,
 * model.* the controller only. */
static void test_model_apart_from_plant(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(param_set(&c, "plant.n_spans", "30", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "plant.carriage_weight", "17000 lbf", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "valve.q_full", "354", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "plant.beta", "75000", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "plant.p_supply", "1000", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(c.plant.n_spans, 30);
    assert_int_equal(c.ctl.model.n_spans, 34);
    assert_near(c.ctl.model.m_c_kg * c.ctl.model.g_mps2, 16134 * 4.4482216152605, 1e-6);
    assert_near(c.ctl.model.beta_pa, 150000 * 6894.757293168, 1e-3);
    assert_near(c.ctl.model.p_s_pa, 1200 * 6894.757293168, 1e-6);
    assert_true(c.plant.k_q > 1.19 * c.ctl.model.k_q);
    config_defaults(&c);
    assert_int_equal(param_set(&c, "model.n_spans", "30", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "model.beta", "75000", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(c.plant.n_spans, 34);
    assert_int_equal(c.ctl.model.n_spans, 30);
    assert_near(c.plant.beta_pa, 150000 * 6894.757293168, 1e-3);
    /* The defaults agree: the model is the preset's plant. */
    config_defaults(&c);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_near(c.ctl.model.k_q, c.plant.k_q, 1e-12 * c.plant.k_q);
    assert_near(c.ctl.model.v_in_m3, c.plant.v_in_m3, 1e-15);
    assert_near(c.ctl.model.c_m, c.plant.c_m_m3ps_pa, 1e-20);
    assert_near(c.ctl.model.a_cyl_m2, c.plant.a_cyl_m2, 1e-15);
    assert_near(c.ctl.model.p_r_pa, c.plant.p_r_pa, 1e-9);
}

static void test_params_print(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    params_print(&c, f);
    fclose(f);
    for (size_t i = 0; i < param_count; i++)
        if (!strstr(buf, param_table[i].name))
            fail_msg("%s missing from the list", param_table[i].name);
    assert_non_null(strstr(buf, "780 psi"));
    assert_non_null(strstr(buf, "restart"));
    assert_non_null(strstr(buf, "live"));
    free(buf);
    /* Each group says what it sets: the plant is the simulation's, the model the controller's. */
    assert_string_equal(param_group(param_find("plant.n_spans")), "sim");
    assert_string_equal(param_group(param_find("friction.scale")), "sim");
    assert_string_equal(param_group(param_find("model.n_spans")), "model");
    assert_string_equal(param_group(param_find("sensor.pressure.max_age")), "line");
    assert_string_equal(param_group(param_find("comp.predict")), "line");
}

/* The second line's preset: it loads and finalises, its controller's model is its plant (the
 * nominal case is nominal), its set-point is the reflected tension at its p_ref, and an unknown
 * preset's message lists every preset of the table. */
static void test_coil_line_preset(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(config_apply_preset(&c, "coil-line-16", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    const struct plant_params *p = &c.plant;
    const struct ctl_model *m = &c.ctl.model;
    assert_int_equal(p->n_spans, 16);
    assert_int_equal(m->n_spans, p->n_spans);
    assert_near(m->m_c_kg * m->g_mps2, p->m_c_kg * p->g_mps2, 1e-9 * p->m_c_kg);
    assert_near(m->a_cyl_m2, p->a_cyl_m2, 1e-15);
    assert_near(m->v_in_m3, p->v_in_m3, 1e-15);
    assert_near(m->beta_pa, p->beta_pa, 1e-6);
    assert_near(m->c_m, p->c_m_m3ps_pa, 1e-20);
    assert_near(m->k_q, p->k_q, 1e-12 * p->k_q);
    assert_near(c.ctl.dp_ref_pa, c.valve_q_dp_pa, 1e-9);
    assert_near(m->p_s_pa, p->p_s_pa, 1e-9);
    assert_near(m->p_r_pa, p->p_r_pa, 1e-9);
    assert_near(m->valve_fn_hz, p->valve_fn_hz, 1e-12);
    assert_near(m->valve_zeta, p->valve_zeta, 1e-12);
    assert_near(m->p_latency_s, c.hal.pressure.latency_s, 1e-12);
    /* Not ALCOA's line, and t_ref = (p_ref A - M g) / N. */
    assert_true(p->n_spans < 34 && p->a_cyl_m2 < 0.5 * 71.5 * 0.0254 * 0.0254);
    double t_eq = (c.ctl.p_ref_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2) / p->n_spans;
    assert_near(c.ctl.t_ref_n, t_eq, 0.05 * 4.4482216152605);
    /* The friction estimates are identified ones: within 1 % of the plant's. */
    assert_near(c.ctl.fr.coulomb_up_n, p->fr.coulomb_up_n, 0.01 * p->fr.coulomb_up_n);
    assert_near(c.ctl.fr.coulomb_down_n, p->fr.coulomb_down_n, 0.01 * p->fr.coulomb_down_n);
    assert_int_equal(config_apply_preset(&c, "nope", err, sizeof err), -1);
    for (int i = 0; i < config_preset_count(); i++)
        if (!strstr(err, config_preset_name(i)))
            fail_msg("'%s' does not list the preset %s", err, config_preset_name(i));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_in_range),
        cmocka_unit_test(test_units_convert),
        cmocka_unit_test(test_bad_values_refused),
        cmocka_unit_test(test_assignment),
        cmocka_unit_test(test_ini),
        cmocka_unit_test(test_finalize_cross_checks),
        cmocka_unit_test(test_presets),
        cmocka_unit_test(test_finalize_twice_is_once),
        cmocka_unit_test(test_live_set_changes_nothing_else),
        cmocka_unit_test(test_model_apart_from_plant),
        cmocka_unit_test(test_params_print),
        cmocka_unit_test(test_coil_line_preset),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
