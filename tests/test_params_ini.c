/* The configuration written as INI (accumctl params --ini, accumctl dump) reads back bit for
 * bit: every parameter of the table at its limits, a mid value, an odd value and values entered
 * in each unit of its quantity; the text written again is the same text; the chunks of the
 * command socket's dump join to the same text; texts the INI reader cannot carry are refused by
 * name; and the differences of two configurations (accumctl diff). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "paramio.h"
#include "params.h"

/* The bytes of p's field. */
static size_t field_size(const struct param_def *p)
{
    switch (p->type) {
    case PT_REAL:
        return sizeof(double);
    case PT_INT:
    case PT_ENUM:
        return sizeof(int);
    case PT_BOOL:
        return sizeof(bool);
    default:
        return p->str_size;
    }
}

/* Every parameter of b is a's, bit for bit (a text up to its end). */
static void assert_same(const struct accum_config *a, const struct accum_config *b,
                        const char *what)
{
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        const char *fa = (const char *)a + p->offset, *fb = (const char *)b + p->offset;
        bool same = p->type == PT_STRING ? strcmp(fa, fb) == 0 : memcmp(fa, fb, field_size(p)) == 0;
        if (!same) {
            char ta[256], tb[256];
            param_format(a, p, ta, sizeof ta);
            param_format(b, p, tb, sizeof tb);
            fail_msg("%s: %s was %s (%.17g SI), read back %s (%.17g SI)", what, p->name, ta,
                     param_value_si(a, p), tb, param_value_si(b, p));
        }
    }
}

/* c written as INI into text (the whole file). */
static void write_ini(const struct accum_config *c, char **text, size_t *len)
{
    FILE *f = open_memstream(text, len);
    assert_non_null(f);
    char err[512];
    if (params_write_ini(c, f, err, sizeof err) != 0)
        fail_msg("params_write_ini: %s", err);
    assert_int_equal(fclose(f), 0);
}

/* text read as --config reads it, over the configuration already in *c. */
static void read_ini(struct accum_config *c, const char *text, size_t len, const char *what)
{
    FILE *f = fmemopen((void *)text, len, "r");
    assert_non_null(f);
    char err[512];
    if (config_load_ini_stream(c, f, what, err, sizeof err) != 0)
        fail_msg("%s: does not read back: %s\n%s", what, err, text);
    fclose(f);
}

/* Writes c, reads it back over `base` and checks every parameter; then writes what was read
 * and checks that it is the same text. */
static void round_trip(const struct accum_config *c, const struct accum_config *base,
                       const char *what)
{
    static struct accum_config d;
    char *t1 = NULL, *t2 = NULL;
    size_t n1 = 0, n2 = 0;
    write_ini(c, &t1, &n1);
    d = *base;
    read_ini(&d, t1, n1, what);
    assert_same(c, &d, what);
    write_ini(&d, &t2, &n2);
    if (n1 != n2 || memcmp(t1, t2, n1) != 0)
        fail_msg("%s: the text written again differs", what);
    free(t1);
    free(t2);
}

static void test_defaults_round_trip(void **st)
{
    (void)st;
    static struct accum_config c, base;
    config_defaults(&c);
    config_defaults(&base);
    round_trip(&c, &base, "defaults");
    /* Finalised, as accumctl params --ini prints them: finalising changes no parameter. */
    char err[512];
    assert_int_equal(config_finalize(&c, err, sizeof err), 0);
    round_trip(&c, &base, "defaults, finalised");
    /* Every preset. */
    for (int i = 0; i < config_preset_count(); i++) {
        config_defaults(&c);
        assert_int_equal(config_apply_preset(&c, config_preset_name(i), err, sizeof err), 0);
        assert_int_equal(config_finalize(&c, err, sizeof err), 0);
        round_trip(&c, &base, config_preset_name(i));
    }
}

/* Every parameter set away from its default: the file names each one, whatever it is read
 * over. */
static void set_all_far(struct accum_config *c)
{
    char err[512], v[128];
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        switch (p->type) {
        case PT_REAL:
        case PT_INT:
            snprintf(v, sizeof v, "%.17g", p->def == p->max ? p->min : p->max);
            break;
        case PT_BOOL:
            snprintf(v, sizeof v, "%s", p->def != 0.0 ? "off" : "on");
            break;
        case PT_ENUM:
            snprintf(v, sizeof v, "%s", p->enum_names[p->def == 0.0 ? 1 : 0]);
            break;
        default:
            snprintf(v, sizeof v, "%s", p->check ? "10.9.8.7" : "far");
            break;
        }
        if (param_set(c, p->name, v, err, sizeof err) != 0)
            fail_msg("%s = %s: %s", p->name, v, err);
    }
}

static void test_file_names_every_parameter(void **st)
{
    (void)st;
    static struct accum_config c, far;
    config_defaults(&c);
    config_defaults(&far);
    set_all_far(&far);
    /* the defaults' file read over a configuration that differs in every parameter */
    round_trip(&c, &far, "defaults over every parameter changed");
    round_trip(&far, &c, "every parameter changed, over the defaults");
}

/* A string value param_set takes for p. */
static const char *string_value(const struct param_def *p)
{
    return p->check ? "192.168.10.21" : "a-b_c.d/e:f";
}

/* Each value of p in turn: set on the defaults, written, read back over the defaults. */
static void test_every_parameter_every_value(void **st)
{
    (void)st;
    static struct accum_config c, base;
    config_defaults(&base);
    char err[512], v[160], what[256];
    int trips = 0, in_other_unit = 0;
    uint64_t lcg = 0x2545F4914F6CDD1DULL;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        const char *vals[64];
        static char store[64][160];
        int nv = 0;
        switch (p->type) {
        case PT_REAL: {
            lcg = lcg * 6364136223846793005ULL + 1442695040888963407ULL;
            double odd = p->min + (p->max - p->min) * ((double)(lcg >> 11) / 9007199254740992.0);
            const double xs[] = {p->min, p->max, 0.5 * (p->min + p->max),
                                 p->min + (p->max - p->min) / 3.0, odd};
            for (size_t k = 0; k < sizeof xs / sizeof xs[0]; k++) {
                snprintf(store[nv], sizeof store[nv], "%.17g", xs[k]);
                vals[nv] = store[nv];
                nv++;
            }
            /* the odd value entered in each unit of the quantity: the display unit may not
             * give it back, the SI unit then does */
            double si = odd * unit_scale(p->q, p->unit);
            for (int u = 0; u < p->q->n && nv < 60; u++) {
                if (!p->q->units[u].sym[0])
                    continue;
                snprintf(store[nv], sizeof store[nv], "%.17g %s", si / p->q->units[u].scale,
                         p->q->units[u].sym);
                vals[nv] = store[nv];
                nv++;
            }
            break;
        }
        case PT_INT: {
            const double xs[] = {p->min, p->max, floor(0.5 * (p->min + p->max))};
            for (size_t k = 0; k < sizeof xs / sizeof xs[0]; k++) {
                snprintf(store[nv], sizeof store[nv], "%.0f", xs[k]);
                vals[nv] = store[nv];
                nv++;
            }
            break;
        }
        case PT_BOOL:
            vals[nv++] = "on";
            vals[nv++] = "off";
            break;
        case PT_ENUM:
            for (int k = 0; p->enum_names[k]; k++)
                vals[nv++] = p->enum_names[k];
            break;
        default:
            vals[nv++] = string_value(p);
            vals[nv++] = "";
            break;
        }
        for (int k = 0; k < nv; k++) {
            config_defaults(&c);
            if (param_set(&c, p->name, vals[k], err, sizeof err) != 0) {
                /* an empty host is refused, as it should be; nothing else may be */
                if (p->type == PT_STRING && !vals[k][0])
                    continue;
                fail_msg("%s = %s: %s", p->name, vals[k], err);
            }
            snprintf(what, sizeof what, "%s = %s", p->name, vals[k]);
            round_trip(&c, &base, what);
            trips++;
            /* a value taken in a unit other than the display unit may be written in the SI
             * unit: count them, to see the fallback is exercised */
            if (param_format_exact(&c, p, v, sizeof v, err, sizeof err) != 0)
                fail_msg("%s: %s", what, err);
            if (p->type == PT_REAL && p->unit[0] &&
                strcmp(strrchr(v, ' ') ? strrchr(v, ' ') + 1 : "", p->unit) != 0) {
                print_message("%s: written as %s\n", what, v);
                in_other_unit++;
            }
        }
    }
    print_message("%d round trips, %d values written in the SI unit\n", trips, in_other_unit);
    assert_true(trips > 3 * (int)param_count);
    assert_true(in_other_unit > 0);
}

/* The display unit's text is the shortest that reads back: the defaults print as they are
 * written in the table. */
static void test_shortest_text(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char buf[128], err[256];
    const struct {
        const char *name, *text;
    } cases[] = {{"p_ref", "780 psi"},       {"t_ref", "1165.8 lbf"},
                 {"pid.kp", "0.0022 1/psi"}, {"modbus.load_cell.response_timeout", "0.02 s"},
                 {"can.max_load", "70 %"},   {"strategy", "full"}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        assert_int_equal(
            param_format_exact(&c, param_find(cases[i].name), buf, sizeof buf, err, sizeof err), 0);
        assert_string_equal(buf, cases[i].text);
    }
    /* 5.4 MPa, entered in another unit, is written in psi with the digits that read back */
    assert_int_equal(param_set(&c, "p_ref", "5.4MPa", err, sizeof err), 0);
    assert_int_equal(param_format_exact(&c, param_find("p_ref"), buf, sizeof buf, err, sizeof err),
                     0);
    double si = 0;
    assert_int_equal(unit_parse(&Q_PRESSURE, "psi", buf, &si, err, sizeof err), 0);
    assert_true(si == 5.4e6);
    /* -0 is not 0 */
    assert_int_equal(param_set(&c, "boost", "-0", err, sizeof err), 0);
    assert_int_equal(param_format_exact(&c, param_find("boost"), buf, sizeof buf, err, sizeof err),
                     0);
    assert_string_equal(buf, "-0 psi");
}

/* The 3-level names: [modbus.load_cell] and response_timeout make
 * modbus.load_cell.response_timeout. */
static void test_sections(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[256];
    assert_int_equal(param_set(&c, "modbus.load_cell.response_timeout", "0.123 s", err, sizeof err),
                     0);
    char *t = NULL;
    size_t n = 0;
    write_ini(&c, &t, &n);
    const char *sec = strstr(t, "\n[modbus.load_cell]\n");
    assert_non_null(sec);
    const char *key = strstr(sec, "\nresponse_timeout = 0.123 s\n");
    assert_non_null(key);
    const char *next = strstr(sec + 1, "\n[");
    assert_true(next == NULL || key < next);
    /* each section once, the top-level names before the first */
    assert_null(strstr(t, "\n[can]\n") ? strstr(strstr(t, "\n[can]\n") + 1, "\n[can]\n") : NULL);
    assert_true(strstr(t, "\nstrategy = full\n") < strstr(t, "\n["));
    free(t);
}

/* Texts that an INI line cannot carry are refused by name, not written to be read back as
 * something else. */
static void test_texts_refused(void **st)
{
    (void)st;
    static struct accum_config c;
    char err[512], *t = NULL;
    size_t n = 0;
    const struct {
        const char *name, *value, *why;
    } cases[] = {
        {"log.events", " lead.log", "white space"},
        {"log.events", "trail.log ", "white space"},
        {"log.events", "a ;b.log", "';' after white space"},
        {"log.events", ";b.log", "';' after white space"},
        {"log.events",
         "/a/very/long/path/aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"
         "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"
         "aaaaaaaaaaaaaaaaaaaaaaaaaaaa.log",
         "the reader's most 199"}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        config_defaults(&c);
        if (param_set(&c, cases[i].name, cases[i].value, err, sizeof err) != 0)
            fail_msg("%s = '%s': %s", cases[i].name, cases[i].value, err);
        FILE *f = open_memstream(&t, &n);
        assert_int_equal(params_write_ini(&c, f, err, sizeof err), -1);
        fclose(f);
        free(t);
        t = NULL;
        if (!strstr(err, cases[i].name) || !strstr(err, cases[i].why))
            fail_msg("'%s': the message '%s' does not name %s and '%s'", cases[i].value, err,
                     cases[i].name, cases[i].why);
    }
    /* a ';' without white space before it is no comment */
    config_defaults(&c);
    static struct accum_config base;
    config_defaults(&base);
    assert_int_equal(param_set(&c, "log.events", "a;b.log", err, sizeof err), 0);
    round_trip(&c, &base, "log.events = a;b.log");
}

/* The dump's chunks, whatever their size, join to the whole text. */
static void test_chunks_join(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    char err[512];
    set_all_far(&c);
    char *whole = NULL;
    size_t n = 0;
    write_ini(&c, &whole, &n);
    static char buf[20000], joined[1 << 17];
    const size_t sizes[] = {300, 1000, 4096, 12000, sizeof buf};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t used = 0, from = 0;
        int chunks = 0;
        while (from < params_ini_count()) {
            size_t next = params_ini_chunk(&c, from, buf, sizes[s], err, sizeof err);
            if (next == (size_t)-1)
                fail_msg("chunk of %zu bytes from %zu: %s", sizes[s], from, err);
            assert_true(next > from);
            assert_true(strlen(buf) < sizes[s]);
            memcpy(joined + used, buf, strlen(buf));
            used += strlen(buf);
            from = next;
            chunks++;
        }
        assert_int_equal(used, n);
        assert_memory_equal(joined, whole, n);
        assert_true(sizes[s] > n || chunks > 1);
    }
    /* too small for one position */
    assert_true(params_ini_chunk(&c, 0, buf, 20, err, sizeof err) == (size_t)-1);
    free(whole);
}

/* The server's reply: the chunk, then "ok dump NEXT COUNT GEN"; a bad FROM refused. */
static void test_dump_reply(void **st)
{
    (void)st;
    static struct accum_config c;
    config_defaults(&c);
    static char out[16384];
    params_dump_reply(&c, 7, "", out, sizeof out);
    const char *last = strstr(out, "ok dump ");
    assert_non_null(last);
    size_t next = 0, count = 0;
    unsigned long gen = 0;
    assert_int_equal(sscanf(last, "ok dump %zu %zu %lu", &next, &count, &gen), 3);
    assert_int_equal(count, params_ini_count());
    assert_int_equal(gen, 7);
    assert_true(next > 1 && next <= count);
    const char *bad[] = {"x", "-1", "+3", "1e3", "99999", " 1"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        params_dump_reply(&c, 7, bad[i], out, sizeof out);
        if (strncmp(out, "error: dump ", 12) != 0 || !strstr(out, "FROM must be"))
            fail_msg("dump %s: %s", bad[i], out);
    }
    params_dump_reply(&c, 7, "0", out, 40);
    assert_non_null(strstr(out, "error: dump"));
}

static void test_diff(void **st)
{
    (void)st;
    static struct accum_config a, b;
    config_defaults(&a);
    config_defaults(&b);
    char err[512];
    char *t = NULL;
    size_t n = 0;
    FILE *f = open_memstream(&t, &n);
    assert_int_equal(params_print_diff(&a, &b, f, err, sizeof err), 0);
    fclose(f);
    assert_int_equal(n, 0);
    free(t);
    /* one unit in the last place of p_ref, a choice, a text */
    double *p_ref = (double *)((char *)&b + param_find("p_ref")->offset);
    *p_ref = nextafter(*p_ref, INFINITY);
    assert_int_equal(param_set(&b, "strategy", "pid", err, sizeof err), 0);
    assert_int_equal(param_set(&b, "sock.path", "x.sock", err, sizeof err), 0);
    f = open_memstream(&t, &n);
    assert_int_equal(params_print_diff(&a, &b, f, err, sizeof err), 3);
    fclose(f);
    assert_string_equal(t, "strategy: full -> pid\n"
                           "p_ref: 780 psi -> 780.0000000000001 psi\n"
                           "sock.path: \"accumctl.sock\" -> \"x.sock\"\n");
    free(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_round_trip),
        cmocka_unit_test(test_file_names_every_parameter),
        cmocka_unit_test(test_every_parameter_every_value),
        cmocka_unit_test(test_shortest_text),
        cmocka_unit_test(test_sections),
        cmocka_unit_test(test_texts_refused),
        cmocka_unit_test(test_chunks_join),
        cmocka_unit_test(test_dump_reply),
        cmocka_unit_test(test_diff),
    };
    return accum_run_tests(tests, NULL, NULL);
}
