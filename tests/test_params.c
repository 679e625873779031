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

#include "check.h"
#include "params.h"
#include "units.h"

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
            assert_above(unit_scale(p->q, p->unit), 0.0);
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
    assert_near_lt(get(&c, "p_ref"), 5.37791e6, 10.0);
    assert_int_equal(param_set(&c, "p_ref", "5.4MPa", err, sizeof err), 0);
    assert_near_lt(get(&c, "p_ref"), 5.4e6, 1e-3);
    assert_int_equal(param_set(&c, "p_ref", "53.8 bar", err, sizeof err), 0);
    assert_near_lt(get(&c, "p_ref"), 5.38e6, 1e-3);
    assert_int_equal(param_set(&c, "p_ref", "800", err, sizeof err), 0); /* bare: psi */
    assert_near_lt(get(&c, "p_ref"), 800 * PSI, 1e-6);
    assert_int_equal(param_set(&c, "profile.v_process", "561ft/min", err, sizeof err), 0);
    assert_near_lt(get(&c, "profile.v_process"), 2.84988, 1e-5);
    assert_int_equal(param_set(&c, "profile.v_process", "2.5m/s", err, sizeof err), 0);
    assert_near_lt(get(&c, "profile.v_process"), 2.5, 1e-12);
    assert_int_equal(param_set(&c, "plant.carriage_weight", "16134lbf", err, sizeof err), 0);
    assert_near_lt(get(&c, "plant.carriage_weight"), 71767.6, 0.1);
    assert_int_equal(param_set(&c, "t_ref", "5186 N", err, sizeof err), 0);
    assert_near_lt(get(&c, "t_ref"), 5186.0, 1e-9);
    assert_int_equal(param_set(&c, "sim.x_start", "1m", err, sizeof err), 0);
    assert_near_lt(get(&c, "sim.x_start"), 1.0, 1e-12);
    assert_int_equal(param_set(&c, "pid.kp", "0.04 1/bar", err, sizeof err), 0);
    assert_near_lt(get(&c, "pid.kp"), 0.04e-5, 1e-15);
    assert_int_equal(param_set(&c, "profile.ab", "500ms", err, sizeof err), 0);
    assert_near_lt(get(&c, "profile.ab"), 0.5, 1e-12);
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
    refuse("can.sensor_stale", "0", (const char *[]){"can.sensor_stale", ">= 1", NULL});
}

/* Every number is taken whole and in range, a choice or a boolean exactly as written (the
 * same parser serves the INI file, --set and the socket's set). */
static void test_values_taken_whole(void **st)
{
    (void)st;
    refuse("sup.safe_pressure", "780.5garbage",
           (const char *[]){"sup.safe_pressure", "unit 'garbage' is not a pressure unit", NULL});
    refuse("sup.safe_pressure", "780.5 psi x", (const char *[]){"unit 'psi x'", NULL});
    refuse("sup.safe_pressure", "0x30c", (const char *[]){"'0x30c' is not a decimal number", NULL});
    refuse("sup.safe_pressure", "0x1p3", (const char *[]){"not a decimal number", NULL});
    refuse("sup.safe_pressure", "nan", (const char *[]){"'nan' is not a finite number", NULL});
    refuse("sup.safe_pressure", "-inf", (const char *[]){"'-inf' is not a finite number", NULL});
    refuse("sup.safe_pressure", "infinity", (const char *[]){"not a finite number", NULL});
    refuse("sup.safe_pressure", "1e309", (const char *[]){"not a finite number", NULL});
    refuse("sup.safe_pressure", "5000.5",
           (const char *[]){"5000.5 psi is out of range: must be <= 5000 psi", NULL});
    refuse("sup.safe_pressure", "1e300 MPa", (const char *[]){"out of range", NULL});
    refuse("modbus.pressure.port", "0x1f6",
           (const char *[]){"'0x1f6' is not a whole number", NULL});
    refuse("modbus.pressure.port", "502.0", (const char *[]){"not a whole number", NULL});
    refuse("modbus.pressure.port", "5e2", (const char *[]){"not a whole number", NULL});
    refuse("modbus.pressure.port", "502x", (const char *[]){"not a whole number", NULL});
    /* whole, but longer than any limit: out of range, and the limit named */
    refuse("modbus.pressure.port", "99999999999999999999",
           (const char *[]){"'99999999999999999999' is out of range: must be <= 65535",
                            "(range 1 .. 65535)", NULL});
    refuse("modbus.pressure.status_address", "-99999999999999999999",
           (const char *[]){"is out of range: must be >= -1", NULL});
    refuse("sup.on_pressure", "HOLD", (const char *[]){"'HOLD' is not one of: hold, ramp", NULL});
    refuse("sup.on_pressure", "ho", (const char *[]){"'ho' is not one of", NULL});
    refuse("sup.on_pressure", "hold ", (const char *[]){"is not one of", NULL});
    refuse("sup.on_pressure", "1", (const char *[]){"'1' is not one of", NULL});
    refuse("sup.auto_run", "7.5", (const char *[]){"'7.5' is not a boolean", NULL});
    refuse("sup.auto_run", "2", (const char *[]){"not a boolean", NULL});
    refuse("sup.auto_run", "1.0", (const char *[]){"not a boolean", NULL});
    refuse("sup.auto_run", "o", (const char *[]){"not a boolean", NULL});
    refuse("sup.auto_run", "ON", (const char *[]){"'ON' is not a boolean", NULL});
    refuse("sup.auto_run", "True", (const char *[]){"'True' is not a boolean", NULL});
    refuse("sup.auto_run", "NO", (const char *[]){"not a boolean", NULL});
    /* what is taken */
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    const char *const yes[] = {"on", "true", "yes", "1"}, *const no[] = {"off", "false", "no", "0"};
    for (int i = 0; i < 4; i++) {
        assert_int_equal(param_set(&c, "sup.auto_run", yes[i], err, sizeof err), 0);
        assert_true(c.sup.auto_run);
        assert_int_equal(param_set(&c, "sup.auto_run", no[i], err, sizeof err), 0);
        assert_false(c.sup.auto_run);
    }
    assert_int_equal(param_set(&c, "modbus.pressure.port", " 1502 ", err, sizeof err), 0);
    assert_int_equal(c.mb.sig[MBS_PRESSURE].port, 1502);
}

/* A value past a limit by no more than a unit's round trip is taken as the limit itself:
 * nothing is stored beyond the range. */
static void test_limit_within_rounding(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    const struct param_def *p = param_find("p_ref");
    assert_non_null(p);
    assert_int_equal(param_set(&c, "p_ref", "1200.0000001 psi", err, sizeof err), 0);
    assert_true(c.ctl.p_ref_pa == p->max * unit_scale(p->q, p->unit));
    assert_int_equal(param_set(&c, "p_ref", "199.9999999999", err, sizeof err), 0);
    assert_true(c.ctl.p_ref_pa == p->min * unit_scale(p->q, p->unit));
    refuse("p_ref", "1200.01", (const char *[]){"<= 1200 psi", NULL});
}

/* A Modbus TCP host is an IPv4 address (libmodbus's TCP client resolves no names and takes no
 * IPv6): anything else is refused by name with what is allowed, since taken it would never
 * connect, and say nothing. */
static void test_modbus_host(void **st)
{
    (void)st;
    const char *allowed = "allowed: an IPv4 address, four numbers 0 .. 255";
    refuse("modbus.pressure.host", "",
           (const char *[]){"modbus.pressure.host: empty", allowed, NULL});
    refuse("modbus.pressure.host", "a b",
           (const char *[]){"'a b' is neither an address nor a host name", "' ' is not allowed",
                            allowed, NULL});
    refuse("modbus.pressure.host", "256.1.1.1",
           (const char *[]){"'256.1.1.1' is not an IPv4 address: 256 is above 255", allowed, NULL});
    refuse("modbus.pressure.host", "1.2.3.1000", (const char *[]){"1000 is above 255", NULL});
    refuse("modbus.pressure.host", "1.2.3", (const char *[]){"3 parts, not 4", NULL});
    refuse("modbus.pressure.host", "1.2.3.4.5", (const char *[]){"5 parts, not 4", NULL});
    refuse("modbus.pressure.host", "1..2.3", (const char *[]){"an empty part", NULL});
    refuse("modbus.pressure.host", "1.2.3.4.", (const char *[]){"an empty part", NULL});
    refuse("modbus.pressure.host", "010.1.1.1", (const char *[]){"010 has a leading zero", NULL});
    refuse("modbus.pressure.host", "plc_1", (const char *[]){"'_' is not allowed", NULL});
    refuse("modbus.pressure.host", "-plc", (const char *[]){"starts or ends with '-'", NULL});
    refuse("modbus.pressure.host", "plc..local", (const char *[]){"an empty label", NULL});
    refuse("modbus.pressure.host", "plc.123", (const char *[]){"last label is all digits", NULL});
    refuse("modbus.pressure.host", "pl\xc3\xa9", (const char *[]){"a byte 0xc3", NULL});
    refuse("modbus.load_cell.host", "plc-1.local",
           (const char *[]){"'plc-1.local' is a host name", "resolves no names", allowed, NULL});
    refuse("modbus.v_p.host", "::1",
           (const char *[]){"'::1' is an IPv6 address", "IPv4 only", NULL});
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    const char *const good[] = {"192.168.10.21", "10.0.0.1", "255.255.255.255", "127.0.0.1"};
    for (int i = 0; i < 4; i++) {
        assert_int_equal(param_set(&c, "modbus.pressure.host", good[i], err, sizeof err), 0);
        assert_string_equal(c.mb.sig[MBS_PRESSURE].host, good[i]);
    }
    /* every signal's host is checked, and every default passes */
    int hosts = 0;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (strncmp(p->name, "modbus.", 7) || !strstr(p->name, ".host"))
            continue;
        hosts++;
        assert_non_null(p->check);
        assert_int_equal(p->check(p->def_str, err, sizeof err), 0);
    }
    assert_int_equal(hosts, MBS_COUNT);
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
    assert_near_lt(c.ctl.p_ref_pa, 800 * PSI, 1e-6);
    assert_int_equal(c.ctl.strategy, CTL_STRATEGY_PID);
    assert_near_lt(c.ctl.pressure.kp, 0.002 / PSI, 1e-15);
    assert_near_lt(c.plant_fr.coulomb_up_n, 9000 * LBF, 1e-6);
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

/* An indented line after a key is more of the key's value to the INI parser (its multi-line
 * continuation): "safe_pressure = 600 psi" then "    1200" set 1200 psi. It is refused at its
 * line, naming the key; an indented first key of a section (no key before it) is a key. */
static void ini_refused(const char *text, const char *const *frags)
{
    static struct accum_config c;
    char err[512] = "";
    config_defaults(&c);
    char *path = write_tmp(text);
    if (config_load_ini(&c, path, err, sizeof err) == 0)
        fail_msg("'%s' was accepted", text);
    for (int i = 0; frags[i]; i++)
        if (!strstr(err, frags[i]))
            fail_msg("'%s': message '%s' lacks '%s'", text, err, frags[i]);
    assert_non_null(strstr(err, path));
    unlink(path);
}

static void test_ini_continuation(void **st)
{
    (void)st;
    ini_refused("[sup]\nsafe_pressure = 600 psi\n    1200\n",
                (const char *[]){":3: an indented line after the key sup.safe_pressure ('1200')",
                                 "more of that value", NULL});
    ini_refused("pid.kp = 0.003\n\n; a comment\n  # indented\n\t0.009\n",
                (const char *[]){":5: an indented line after the key pid.kp ('0.009')", NULL});
    ini_refused("pid.kp = 0.003\n  tension.ki = 2\n", (const char *[]){":2:", "pid.kp", NULL});
    ini_refused("pid.kp = 0.003\n  [sup]\nsafe_pressure = 1\n",
                (const char *[]){":2:", "('[sup]')", NULL});
    ini_refused("pid.kp = 0.003\r\n   1\r\n", (const char *[]){":2:", "('1')", NULL});
    ini_refused("\xEF\xBB\xBFpid.kp = 0.003\n 1\n", (const char *[]){":2:", "pid.kp", NULL});
    /* an earlier error is the one reported */
    ini_refused("pid.kp = -1\n  0.003\n", (const char *[]){":1: pid.kp: -1 1/psi is out", NULL});
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    /* indented comments and blank lines, and the first key of a section, are fine */
    char *path = write_tmp("  ; indented comment\n[sup]\n  safe_pressure = 700\n\n   \n"
                           "[pid]\n\tkp = 0.003 ; trailing\n  ; more\n");
    assert_int_equal(config_load_ini(&c, path, err, sizeof err), 0);
    assert_near(c.sup.safe_pressure_pa, 700 * PSI, 1e-6);
    assert_near(c.ctl.pressure.kp, 0.003 / PSI, 1e-15);
    unlink(path);
}

/* A reload takes every live change together, checked against the new values together: min
 * and max moved past each other's old values are taken both; a change that fails as a whole
 * is taken not at all; restart-only changes stay as they run. */
static void test_reload_merge(void **st)
{
    (void)st;
    static struct accum_config run, fresh, out;
    char err[512];
    config_defaults(&run);
    assert_int_equal(config_finalize(&run, err, sizeof err), 0);
    fresh = run;
    assert_int_equal(param_set(&fresh, "sup.load_cell.min", "5000", err, sizeof err), 0);
    assert_int_equal(param_set(&fresh, "sup.load_cell.max", "8000", err, sizeof err), 0);
    assert_int_equal(param_set(&fresh, "plant.leakage", "0.006", err, sizeof err), 0);
    assert_int_equal(param_set(&fresh, "pid.kp", "0.00312345678", err, sizeof err), 0);
    assert_int_equal(config_finalize(&fresh, err, sizeof err), 0);
    assert_int_equal(config_reload_merge(&run, &fresh, &out, err, sizeof err), 3);
    assert_near(out.sup.load_cell.min, 5000 * LBF, 1e-9);
    assert_near(out.sup.load_cell.max, 8000 * LBF, 1e-9);
    assert_true(out.ctl.pressure.kp == fresh.ctl.pressure.kp); /* the value, not 6 digits */
    assert_true(out.plant.c_m_m3ps_pa == run.plant.c_m_m3ps_pa);
    const struct param_def *leak = param_find("plant.leakage");
    assert_true(param_differs(&run, &fresh, leak) && !param_live(leak));
    assert_false(param_differs(&run, &out, leak));
    /* one at a time against the running values, the min would be refused */
    static struct accum_config one;
    one = run;
    assert_int_equal(param_set(&one, "sup.load_cell.min", "5000", err, sizeof err), 0);
    assert_int_equal(config_finalize(&one, err, sizeof err), -1);
    /* live changes that hold only with a restart-only one: refused whole, *out as running */
    fresh = run;
    assert_int_equal(param_set(&fresh, "pid.kp", "0.003", err, sizeof err), 0);
    assert_int_equal(param_set(&fresh, "comp.ref_model_hz", "100", err, sizeof err), 0);
    assert_int_equal(param_set(&fresh, "sim.tick", "0.5ms", err, sizeof err), 0);
    assert_int_equal(config_finalize(&fresh, err, sizeof err), 0);
    assert_int_equal(config_reload_merge(&run, &fresh, &out, err, sizeof err), -1);
    assert_non_null(strstr(err, "reference model 100 Hz"));
    assert_non_null(strstr(err, "restart-only ones at their running values"));
    assert_memory_equal(&out, &run, sizeof run);
    /* nothing live changed: 0, *out as running */
    fresh = run;
    assert_int_equal(param_set(&fresh, "plant.leakage", "0.006", err, sizeof err), 0);
    assert_int_equal(config_finalize(&fresh, err, sizeof err), 0);
    assert_int_equal(config_reload_merge(&run, &fresh, &out, err, sizeof err), 0);
    assert_memory_equal(&out, &run, sizeof run);
    /* a reload copies values without on_set: only restart-only parameters may have one */
    for (size_t i = 0; i < param_count; i++)
        if (param_table[i].on_set && param_live(&param_table[i]))
            fail_msg("%s is live and has an on_set hook", param_table[i].name);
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
    assert_near_lt(c.plant.m_c_kg * c.plant.g_mps2 / LBF, 16134, 1e-6);
    assert_near_lt(c.plant.fr.static_up_n / c.plant.fr.coulomb_up_n, 1.02, 1e-12);
    /* Full spool passes at least twice the rated 118 in3/s per cylinder at 420 psi. */
    double q = c.plant.k_q * sqrt(420 * PSI) / IN3;
    assert_at_least(q, 2 * 118.0);
}

static void test_presets(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(config_apply_preset(&c, "alcoa-hard-breakaway", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_near_lt(c.plant.fr.static_up_n / c.plant.fr.coulomb_up_n, 1.2, 1e-12);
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
    assert_near(c.ctl.model.m_c_kg * c.ctl.model.g_mps2, 16134 * LBF, 1e-6);
    assert_near(c.ctl.model.beta_pa, 150000 * PSI, 1e-3);
    assert_near(c.ctl.model.p_s_pa, 1200 * PSI, 1e-6);
    assert_above(c.plant.k_q, 1.19 * c.ctl.model.k_q);
    config_defaults(&c);
    assert_int_equal(param_set(&c, "model.n_spans", "30", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "model.beta", "75000", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(c.plant.n_spans, 34);
    assert_int_equal(c.ctl.model.n_spans, 30);
    assert_near(c.plant.beta_pa, 150000 * PSI, 1e-3);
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

/* The CAN parameters' defaults give the master exactly what accumctl run gave it before they
 * were in the table: c408_master_defaults(5) (node 5, our node 1, heartbeats 50 ms both ways,
 * timeouts 400 and 600 ms, spool open loop, 0.3 s a step, SYNC and RPDO on every tick). */
static void test_can_defaults_are_todays_master(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    struct c408_master_cfg got = config_can_master(&c), want = c408_master_defaults(5);
    assert_int_equal(got.node, want.node);
    assert_int_equal(got.node, 5);
    assert_int_equal(got.own_node, want.own_node);
    assert_int_equal(got.own_node, 1);
    assert_int_equal(got.producer_hb_ms, want.producer_hb_ms);
    assert_int_equal(got.own_hb_ms, want.own_hb_ms);
    assert_int_equal(got.consumer_hb_ms, want.consumer_hb_ms);
    assert_int_equal(got.valve_hb_timeout_ms, want.valve_hb_timeout_ms);
    assert_int_equal(got.control_mode, want.control_mode);
    assert_true(got.step_timeout_s == want.step_timeout_s);
    assert_true(got.sync == want.sync);
    assert_int_equal(got.sync_every, want.sync_every);
    assert_int_equal(got.sync_every, 1);
    /* no interface: CAN is not in use until one is named */
    assert_false(config_can_in_use(&c));
    /* the nodes and the period come from the table */
    assert_int_equal(param_set(&c, "can.valve.node", "12", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "can.node", "3", err, sizeof err), 0);
    assert_int_equal(param_set(&c, "can.sync_period", "4ms", err, sizeof err), 0);
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    got = config_can_master(&c);
    assert_int_equal(got.node, 12);
    assert_int_equal(got.own_node, 3);
    assert_int_equal(got.sync_every, 4);
}

static void finalize_refused(struct accum_config *c, const char *const *frags)
{
    char err[512] = "";
    if (config_finalize(c, err, sizeof err) == 0)
        fail_msg("accepted");
    for (int i = 0; frags[i]; i++)
        if (!strstr(err, frags[i]))
            fail_msg("message '%s' lacks '%s'", err, frags[i]);
}

static void set_ok(struct accum_config *c, const char *assignment)
{
    char err[512];
    if (param_set_assignment(c, assignment, err, sizeof err) != 0)
        fail_msg("%s: %s", assignment, err);
}

/* A SYNC period is 0 (every tick) or a whole multiple of the loop's tick. */
static void test_can_sync_period(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    set_ok(&c, "can.sync_period=3ms"); /* 3 ms / 1 ms is 2.9999999999999996 in doubles */
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_master(&c).sync_every, 3);
    set_ok(&c, "can.sync_period=2.5ms");
    finalize_refused(
        &c, (const char *[]){"can.sync_period 2.5 ms", "whole multiple", "loop.period 1 ms", NULL});
    set_ok(&c, "can.sync_period=0.5ms");
    finalize_refused(&c, (const char *[]){"can.sync_period 0.5 ms", "loop.period 1 ms", NULL});
    set_ok(&c, "sim.tick=0.5ms");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_master(&c).sync_every, 1);
    set_ok(&c, "can.sync_period=1.5ms");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_master(&c).sync_every, 3);
    config_defaults(&c);
    set_ok(&c, "can.sync_period=0");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_master(&c).sync_every, 1);
}

/* Every node configured has its own id; a sensor at 0 is not on the bus. */
static void test_can_node_ids_distinct(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    set_ok(&c, "can.node=5");
    finalize_refused(&c, (const char *[]){"can.valve.node 5 is also can.node", "can.node 5",
                                          "can.load_cell.node 0", NULL});
    config_defaults(&c);
    set_ok(&c, "can.load_cell.node=5");
    finalize_refused(&c, (const char *[]){"can.load_cell.node 5 is also can.valve.node", NULL});
    config_defaults(&c);
    set_ok(&c, "can.load_cell.node=10");
    set_ok(&c, "can.pressure.node=10");
    finalize_refused(&c, (const char *[]){"can.pressure.node 10 is also can.load_cell.node",
                                          "can.valve.node 5", NULL});
    set_ok(&c, "can.pressure.node=11");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    /* the ids' own ranges */
    refuse("can.node", "0", (const char *[]){"can.node", ">= 1", "1 .. 127", NULL});
    refuse("can.valve.node", "128", (const char *[]){"can.valve.node", "<= 127", NULL});
    refuse("can.load_cell.node", "-1", (const char *[]){"can.load_cell.node", ">= 0", NULL});
    refuse("can.bitrate", "2000000", (const char *[]){"can.bitrate", "<= 1000000", NULL});
    refuse("can.bitrate", "500k", (const char *[]){"can.bitrate", "whole number", NULL});
    refuse("can.max_load", "120%", (const char *[]){"can.max_load", "<= 100 %", NULL});
    refuse("can.interface", "a-name-longer-than-ifnamsiz",
           (const char *[]){"can.interface", "at most 15", NULL});
    refuse("can.sync_period", "-1ms", (const char *[]){"can.sync_period", ">= 0 ms", NULL});
    config_defaults(&c);
    set_ok(&c, "can.sensor_timeout=60ms");
    finalize_refused(&c, (const char *[]){"can.sensor_timeout 60 ms", "twice",
                                          "can.sensor_heartbeat 50 ms", NULL});
}

/* The bus-load limit: enforced once an interface is named, never without one (accumctl sim on
 * the defaults), and its message names the load, the limit and the biggest frames. */
static void test_can_budget_limit(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    struct can_budget b;
    assert_int_equal(config_can_budget(&c, &b, err, sizeof err), 0);
    /* SYNC 55, RPDO1 95, TPDO1 95 bits a millisecond, two 65-bit heartbeats each 50 ms */
    assert_near(b.bps, 247600.0, 1e-6);
    assert_near(b.load, 0.4952, 1e-12);
    set_ok(&c, "can.interface=can0");
    assert_true(config_can_in_use(&c));
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    /* 250 kbit/s: 99.04 %, refused */
    set_ok(&c, "can.bitrate=250000");
    finalize_refused(&c, (const char *[]){"CAN bus load 99.0 %", "247600 bit/s",
                                          "can.bitrate 250000 bit/s", "can.max_load 70 %",
                                          "valve node 5 RPDO1 38.0 %", "valve node 5 TPDO1 38.0 %",
                                          "SYNC 22.0 %", NULL});
    /* the same bus without an interface: not on CAN, not refused */
    set_ok(&c, "can.interface=");
    assert_false(config_can_in_use(&c));
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    /* a SYNC every 2 ms halves the PDOs' share: 125,100 bit/s, 50.04 % of 250 kbit/s */
    set_ok(&c, "can.interface=can0");
    set_ok(&c, "can.sync_period=2ms");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_budget(&c, &b, err, sizeof err), 0);
    assert_near(b.load, 0.5004, 1e-12);
    /* a lower limit refuses it again; a sensor on the bus adds its PDO and heartbeat */
    set_ok(&c, "can.max_load=50%");
    finalize_refused(&c, (const char *[]){"CAN bus load 50.0 %", "can.max_load 50 %", NULL});
    set_ok(&c, "can.max_load=70%");
    set_ok(&c, "can.load_cell.node=10");
    /* a CAN sensor samples on the SYNC, which then goes out every tick */
    finalize_refused(&c, (const char *[]){"can.sync_period 2 ms with can.load_cell.node 10",
                                          "every tick", "can.sync_period = 0", NULL});
    set_ok(&c, "can.sync_period=0");
    set_ok(&c, "can.bitrate=500000");
    assert_int_equal(config_can_budget(&c, &b, err, sizeof err), 0);
    /* its TPDO1 as the bring-up maps it (REAL32 and the AI status: 5 bytes, 105 bits) each
     * 1 ms and its 65-bit heartbeat each 50 ms: 353,900 bit/s, 70.78 % */
    assert_near(b.bps, 247600.0 + 105000.0 + 1300.0, 1e-6);
    finalize_refused(&c, (const char *[]){"CAN bus load 70.8 %", "353900 bit/s",
                                          "load cell node 10 TPDO1 21.0 %", NULL});
    /* without the status byte mapped the TPDO is 4 bytes */
    struct c404_master_cfg sc;
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_LOAD_CELL, &sc), 1);
    assert_int_equal(c404_tpdo_len(&sc), 5);
    sc.map_status = false;
    assert_int_equal(c404_tpdo_len(&sc), 4);
    /* both sensors at 1 Mbit/s: 460,200 bit/s, 46.02 % */
    set_ok(&c, "can.bitrate=1000000");
    set_ok(&c, "can.pressure.node=11");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_budget(&c, &b, err, sizeof err), 0);
    assert_near(b.load, 0.4602, 1e-12);
}

/* A CAN sensor's master settings from can.*: its node, the heartbeat and timeout asked for,
 * the SDO timeout, the PV's unit to SI; a unit of the wrong quantity, a signal on both buses
 * and a CAN fault for a sensor not on CAN are refused by name. */
static void test_can_sensor_cfg(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    struct c404_master_cfg sc = {.node = 99};
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_LOAD_CELL, &sc), 0);
    assert_int_equal(sc.node, 99);
    set_ok(&c, "can.load_cell.node=10");
    set_ok(&c, "can.pressure.node=11");
    set_ok(&c, "can.sensor_heartbeat=20ms");
    set_ok(&c, "can.sensor_timeout=100ms");
    set_ok(&c, "can.step_timeout=150ms");
    set_ok(&c, "can.load_cell.unit=kgf");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_LOAD_CELL, &sc), 1);
    assert_int_equal(sc.node, 10);
    assert_int_equal(sc.producer_hb_ms, 20);
    assert_int_equal(sc.hb_timeout_ms, 100);
    assert_int_equal(sc.stale_syncs, 2); /* c404_master_defaults' */
    set_ok(&c, "can.sensor_stale=300");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_LOAD_CELL, &sc), 1);
    assert_int_equal(sc.stale_syncs, 300);
    set_ok(&c, "can.sensor_stale=2");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_LOAD_CELL, &sc), 1);
    assert_near(sc.step_timeout_s, 0.15, 1e-12);
    assert_near(sc.scale, 9.80665, 1e-9);
    assert_int_equal(sc.pv_type, C404_PV_REAL32);
    assert_true(sc.map_status);
    assert_int_equal(config_can_sensor(&c, CAN_SENSOR_PRESSURE, &sc), 1);
    assert_int_equal(sc.node, 11);
    assert_near(sc.scale, 1e5, 1e-6); /* bar, the default */
    assert_int_equal(c404_cfg_check(&sc, err, sizeof err), 0);
    set_ok(&c, "can.pressure.unit=lbf");
    finalize_refused(
        &c, (const char *[]){"can.pressure.unit", "'lbf' is not a pressure unit", "psi", NULL});
    set_ok(&c, "can.pressure.unit=psi");
    set_ok(&c, "modbus.pressure.enabled=on");
    finalize_refused(
        &c, (const char *[]){"can.pressure.node 11 and modbus.pressure.enabled", "one bus", NULL});
    set_ok(&c, "modbus.pressure.enabled=off");
    set_ok(&c, "can.pressure.node=0");
    set_ok(&c, "sim.can_fault=pressure_tpdo");
    finalize_refused(&c,
                     (const char *[]){"sim.can_fault pressure_tpdo", "can.pressure.node 0", NULL});
    set_ok(&c, "sim.can_fault=load_cell_heartbeat");
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
}

/* accumctl params --can-budget: each frame, the total and the verdict. */
static void test_can_budget_print(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512];
    config_defaults(&c);
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    assert_int_equal(config_print_can_budget(&c, f, err, sizeof err), 0);
    fclose(f);
    assert_non_null(strstr(buf, "bit rate 500000 bit/s"));
    assert_non_null(strstr(buf, "SYNC every 1 ms"));
    assert_non_null(strstr(buf, "valve node 5 RPDO1"));
    assert_non_null(strstr(buf, "controller node 1 heartbeat"));
    assert_non_null(strstr(buf, "49.52 %"));
    assert_non_null(strstr(buf, "within it"));
    assert_non_null(strstr(buf, "CAN not in use"));
    free(buf);
    set_ok(&c, "can.bitrate=250000");
    f = open_memstream(&buf, &len);
    assert_int_equal(config_print_can_budget(&c, f, err, sizeof err), 0);
    fclose(f);
    assert_non_null(strstr(buf, "99.04 %"));
    assert_non_null(strstr(buf, "accumctl run would refuse it"));
    free(buf);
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
    assert_true(p->n_spans < 34);
    assert_below(p->a_cyl_m2, 0.5 * 71.5 * INCH * INCH);
    double t_eq = (c.ctl.p_ref_pa * p->a_cyl_m2 - p->m_c_kg * p->g_mps2) / p->n_spans;
    assert_near(c.ctl.t_ref_n, t_eq, 0.05 * LBF);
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
        cmocka_unit_test(test_values_taken_whole),
        cmocka_unit_test(test_limit_within_rounding),
        cmocka_unit_test(test_modbus_host),
        cmocka_unit_test(test_ini),
        cmocka_unit_test(test_ini_continuation),
        cmocka_unit_test(test_reload_merge),
        cmocka_unit_test(test_finalize_cross_checks),
        cmocka_unit_test(test_presets),
        cmocka_unit_test(test_finalize_twice_is_once),
        cmocka_unit_test(test_live_set_changes_nothing_else),
        cmocka_unit_test(test_model_apart_from_plant),
        cmocka_unit_test(test_params_print),
        cmocka_unit_test(test_coil_line_preset),
        cmocka_unit_test(test_can_defaults_are_todays_master),
        cmocka_unit_test(test_can_sync_period),
        cmocka_unit_test(test_can_node_ids_distinct),
        cmocka_unit_test(test_can_budget_limit),
        cmocka_unit_test(test_can_budget_print),
        cmocka_unit_test(test_can_sensor_cfg),
    };
    return accum_run_tests(tests, NULL, NULL);
}
