/* The HMI's map and its command tags, on hmi_request without sockets: every legend complete
 * (each state, control mode, fault, choice of an enumeration parameter, with its name), every
 * tag at its own address with its own name, the version register the hash of the map's layout
 * (computed here again from the tags); the command tags refused with exception 1 while
 * hmi.write is off, exception 3 for a value they do not take, and otherwise the supervisor's
 * own requests (sup_ack, sup_mode), read back as 0 (acknowledge) and the state asked for last
 * (the mode request). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "hmi.h"

static struct accum_config cfg;
static struct supervisor sup;
static struct ctlsock cs;
static struct hmi h;

static void start(bool write)
{
    char err[256];
    config_defaults(&cfg);
    cfg.hmi_write = write;
    assert_int_equal(config_finalize(&cfg, err, sizeof err), 0);
    sup_init(&sup, &cfg.sup, &cfg.ctl.model);
    assert_int_equal(ctlsock_init(&cs, &cfg, &sup, NULL, err, sizeof err), 0);
    assert_int_equal(hmi_init(&h, &cfg, &cs, err, sizeof err), 0);
}

static void stop(void)
{
    ctlsock_close(&cs);
}

/* One request's PDU (n bytes) as an ADU; the reply's PDU into r (its length returned). */
static size_t ask(const uint8_t *pdu, size_t n, uint8_t *r, char *why, size_t whylen)
{
    uint8_t adu[HMI_ADU_MAX], out[HMI_ADU_MAX];
    adu[0] = 0x12;
    adu[1] = 0x34;
    adu[2] = adu[3] = 0;
    adu[4] = (uint8_t)((n + 1) >> 8);
    adu[5] = (uint8_t)(n + 1);
    adu[6] = 1;
    memcpy(adu + 7, pdu, n);
    size_t rn = hmi_request(&h, adu, 7 + n, out, why, whylen);
    assert_true(rn >= 9);
    memcpy(r, out + 7, rn - 7);
    return rn - 7;
}

/* FC 6 of v at a: 0, or the exception. */
static int write1(unsigned a, unsigned v)
{
    uint8_t q[5] = {6, (uint8_t)(a >> 8), (uint8_t)a, (uint8_t)(v >> 8), (uint8_t)v}, r[260];
    char why[320];
    size_t n = ask(q, sizeof q, r, why, sizeof why);
    if (r[0] & 0x80) {
        assert_int_equal(n, 2);
        assert_true(why[0] != '\0');
        return r[1];
    }
    assert_int_equal(n, 5);
    assert_memory_equal(r, q, 5); /* the echo */
    return 0;
}

/* FC 16 of count registers (all v) at a: 0, or the exception. */
static int write_n(unsigned a, unsigned count, unsigned v)
{
    uint8_t q[64] = {16, (uint8_t)(a >> 8), (uint8_t)a, 0, (uint8_t)count, (uint8_t)(2 * count)};
    for (unsigned i = 0; i < count; i++) {
        q[6 + 2 * i] = (uint8_t)(v >> 8);
        q[7 + 2 * i] = (uint8_t)v;
    }
    uint8_t r[260];
    char why[320];
    ask(q, 6 + 2 * count, r, why, sizeof why);
    return r[0] & 0x80 ? r[1] : 0;
}

/* FC fc of count registers at a into v: 0, or the exception. */
static int read_regs(int fc, unsigned a, unsigned count, uint16_t *v)
{
    uint8_t q[5] = {(uint8_t)fc, (uint8_t)(a >> 8), (uint8_t)a, 0, (uint8_t)count}, r[260];
    char why[320];
    size_t n = ask(q, sizeof q, r, why, sizeof why);
    if (r[0] & 0x80)
        return r[1];
    assert_int_equal(n, 2 + 2 * count);
    for (unsigned i = 0; i < count; i++)
        v[i] = (uint16_t)(r[2 + 2 * i] << 8 | r[3 + 2 * i]);
    return 0;
}

static const struct hmi_tag *find(const char *name)
{
    static struct hmi_tag t;
    for (size_t k = 0; hmi_map_tag(k, &t); k++)
        if (!strcmp(t.name, name))
            return &t;
    fail_msg("%s: not in the map", name);
    return NULL;
}

/* "0 a, 1 b, ..." from names[0 .. n-1], the NULL ones left out. */
static void legend_of(const char *const *names, int n, char *buf, size_t len)
{
    buf[0] = '\0';
    for (int v = 0; v < n; v++)
        if (names[v]) {
            size_t at = strlen(buf);
            snprintf(buf + at, len - at, "%s%d %s", at ? ", " : "", v, names[v]);
        }
}

static void test_legends_complete(void **state)
{
    (void)state;
    const char *names[64];
    char want[640];
    int n = 0;
    while (strcmp(sup_state_name(n), "?") != 0)
        names[n] = sup_state_name(n), n++;
    assert_int_equal(n, SUP_FAULT + 1);
    legend_of(names, n, want, sizeof want);
    assert_string_equal(find("state")->legend, want);
    /* Every control mode with a name (CTL_MODE_OFF .. CTL_MODE_PRESSURE_ONLY, and any added). */
    int modes = 0;
    for (n = 0; n < 64; n++) {
        names[n] = strcmp(ctl_mode_name(n), "?") ? ctl_mode_name(n) : NULL;
        modes += names[n] != NULL;
    }
    assert_true(modes >= CTL_MODE_PRESSURE_ONLY + 1);
    legend_of(names, 64, want, sizeof want);
    assert_string_equal(find("mode")->legend, want);
    assert_non_null(strstr(want, "1 pressure, 2 boost, 3 cascade, 4 pressure-only"));
    for (n = 0; n < SUPF_COUNT; n++)
        names[n] = sup_fault_name(n);
    legend_of(names, SUPF_COUNT, want, sizeof want);
    assert_string_equal(find("faults")->legend, want);
    /* Every enumeration and boolean parameter with a tag. */
    int enums = 0;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!(p->flags & PF_LIVE) || (p->type != PT_ENUM && p->type != PT_BOOL))
            continue;
        if (p->type == PT_ENUM) {
            for (n = 0; p->enum_names[n]; n++)
                names[n] = p->enum_names[n];
            legend_of(names, n, want, sizeof want);
            enums++;
        } else {
            snprintf(want, sizeof want, "0 off, 1 on");
        }
        assert_string_equal(find(p->name)->legend, want);
    }
    assert_true(enums >= 4); /* strategy, sup.on_load_cell, sup.on_pressure, sup.on_overrun */
    assert_string_equal(find("cmd.mode")->legend, "0 none, 1 standby, 2 run");
    assert_string_equal(find("cmd.ack")->legend, "0 none, 1 acknowledge");
}

/* Every tag at its own address (a 32-bit one taking two), each name once, the banks covering
 * exactly what the server serves. */
static void test_map_layout(void **state)
{
    (void)state;
    start(false);
    static char used_in[HMI_IR_COUNT], used_hr[HMI_CMD_BASE + HMI_CMD_COUNT];
    struct hmi_tag t, o;
    size_t count = 0;
    for (size_t k = 0; hmi_map_tag(k, &t); k++, count++) {
        int width = strcmp(t.type, "uint16") ? 2 : 1;
        bool input = !strcmp(t.bank, "input");
        assert_true(input || !strcmp(t.bank, "holding"));
        assert_true(t.address >= 0);
        for (int w = 0; w < width; w++) {
            int a = t.address + w;
            if (input) {
                assert_true(a < HMI_IR_COUNT);
                assert_int_equal(used_in[a]++, 0);
            } else {
                assert_true(a < h.hr_count || (a >= HMI_CMD_BASE && a < HMI_CMD_BASE + 2));
                assert_int_equal(used_hr[a]++, 0);
            }
        }
        assert_true(t.desc[0] != '\0');
        assert_string_equal(t.access, input ? "r" : "rw");
        for (size_t j = 0; j < k; j++) {
            assert_true(hmi_map_tag(j, &o));
            if (!strcmp(o.name, t.name))
                fail_msg("%s: named twice", t.name);
        }
    }
    for (int a = 0; a < HMI_IR_COUNT; a++)
        assert_int_equal(used_in[a], 1);
    for (int a = 0; a < h.hr_count; a++)
        assert_int_equal(used_hr[a], 1);
    assert_int_equal(find("map_version")->address, HMI_IR_MAP_VERSION);
    assert_int_equal(find("cmd.ack")->address, HMI_CMD_ACK);
    assert_int_equal(find("cmd.mode")->address, HMI_CMD_MODE);
    /* The tags that were there before the version and the commands, where they were. */
    assert_int_equal(find("state")->address, 0);
    assert_int_equal(find("valid")->address, 20);
    assert_int_equal(find("strategy")->address, 0);
    assert_int_equal(find("pid.kp")->address, 32);
    stop();
}

static uint32_t fnv(uint32_t x, const char *s)
{
    while (*s) {
        x ^= (uint8_t)*s++;
        x *= 16777619u;
    }
    return x;
}

/* The version register is the hash of the layout, as hmi.h says: computed here again. */
static void test_version_register(void **state)
{
    (void)state;
    start(false);
    uint32_t x = 2166136261u;
    struct hmi_tag t;
    for (size_t k = 0; hmi_map_tag(k, &t); k++) {
        char line[1024];
        snprintf(line, sizeof line, "%s\t%d\t%s\t%s\t%s\t1\t%s\t%s\n", t.bank, t.address, t.name,
                 t.type, t.unit, t.access, t.legend);
        x = fnv(x, line);
    }
    uint16_t want = (uint16_t)((x >> 16) ^ (x & 0xFFFF)), v[HMI_IR_COUNT];
    assert_int_equal(hmi_map_version(), want);
    assert_int_equal(read_regs(4, 0, HMI_IR_COUNT, v), 0);
    assert_int_equal(v[HMI_IR_MAP_VERSION], want);
    char shown[64];
    snprintf(shown, sizeof shown, ": %u for this map", want);
    assert_non_null(strstr(find("map_version")->desc, shown));
    stop();
}

static void test_commands_refused_with_writes_off(void **state)
{
    (void)state;
    start(false);
    assert_int_equal(write1(HMI_CMD_ACK, 1), 1);
    assert_int_equal(write1(HMI_CMD_MODE, 1), 1);
    assert_int_equal(write1(HMI_CMD_MODE, 2), 1);
    assert_int_equal(write_n(HMI_CMD_ACK, 1, 1), 1);
    assert_int_equal(write1(HMI_CMD_ACK, 7), 1); /* a bad value too: writes are off */
    assert_false(atomic_load(&sup.req_ack));
    assert_int_equal(atomic_load(&sup.req_mode), -1);
    uint16_t v[2];
    assert_int_equal(read_regs(3, HMI_CMD_BASE, 2, v), 0); /* reads are served */
    assert_int_equal(v[0], 0);
    assert_int_equal(v[1], 0);
    stop();
}

static void test_commands(void **state)
{
    (void)state;
    start(true);
    uint16_t v[2];
    /* ack: 1 only; a request the supervisor takes at its next tick, reading 0 again. */
    static const unsigned bad_ack[] = {0, 2, 3, 0xFFFF};
    for (size_t i = 0; i < sizeof bad_ack / sizeof bad_ack[0]; i++)
        assert_int_equal(write1(HMI_CMD_ACK, bad_ack[i]), 3);
    assert_false(atomic_load(&sup.req_ack));
    assert_int_equal(write1(HMI_CMD_ACK, 1), 0);
    assert_true(atomic_load(&sup.req_ack));
    assert_int_equal(read_regs(3, HMI_CMD_BASE, 2, v), 0);
    assert_int_equal(v[0], 0);
    atomic_store(&sup.req_ack, false);
    assert_int_equal(write_n(HMI_CMD_ACK, 1, 1), 0); /* FC 16 of its one register */
    assert_true(atomic_load(&sup.req_ack));
    /* mode: 1 standby, 2 run, the states as input register 0 shows them. */
    assert_int_equal(write1(HMI_CMD_MODE, 0), 3);
    assert_int_equal(write1(HMI_CMD_MODE, 3), 3);
    assert_int_equal(write1(HMI_CMD_MODE, 0x8001), 3);
    assert_int_equal(atomic_load(&sup.req_mode), -1);
    assert_int_equal(write1(HMI_CMD_MODE, 1), 0);
    assert_int_equal(atomic_load(&sup.req_mode), 0); /* sup_mode(standby) */
    assert_int_equal(read_regs(3, HMI_CMD_MODE, 1, v), 0);
    assert_int_equal(v[0], SUP_STANDBY);
    assert_int_equal(write_n(HMI_CMD_MODE, 1, 2), 0);
    assert_int_equal(atomic_load(&sup.req_mode), 1); /* sup_mode(run) */
    assert_int_equal(read_regs(3, HMI_CMD_BASE, 2, v), 0);
    assert_int_equal(v[1], SUP_RUN);
    assert_int_equal(write1(HMI_CMD_MODE, 5), 3); /* a refusal leaves what it reads */
    assert_int_equal(read_regs(3, HMI_CMD_MODE, 1, v), 0);
    assert_int_equal(v[0], SUP_RUN);
    /* A command's write is its one register; the block ends at its last tag. */
    assert_int_equal(write_n(HMI_CMD_ACK, 2, 1), 2);
    assert_int_equal(write_n(HMI_CMD_MODE, 2, 1), 2);
    assert_int_equal(write1(HMI_CMD_BASE + HMI_CMD_COUNT, 1), 2);
    assert_int_equal(write1(HMI_CMD_BASE - 1, 1), 2);
    assert_int_equal(read_regs(3, HMI_CMD_BASE, 3, v), 2);
    assert_int_equal(read_regs(3, HMI_CMD_BASE - 1, 2, v), 2);
    /* FC 6 on a parameter's tag is still refused: a float32 is two registers. */
    assert_int_equal(write1(0, 1), 2);
    stop();
}

static void test_format_names(void **state)
{
    (void)state;
    assert_int_equal(hmi_map_format("text"), HMI_MAP_TEXT);
    assert_int_equal(hmi_map_format("csv"), HMI_MAP_CSV);
    assert_int_equal(hmi_map_format("json"), HMI_MAP_JSON);
    assert_int_equal(hmi_map_format("JSON"), -1);
    assert_int_equal(hmi_map_format(""), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_legends_complete),
        cmocka_unit_test(test_map_layout),
        cmocka_unit_test(test_version_register),
        cmocka_unit_test(test_commands_refused_with_writes_off),
        cmocka_unit_test(test_commands),
        cmocka_unit_test(test_format_names),
    };
    return accum_run_tests(tests, NULL, NULL);
}
