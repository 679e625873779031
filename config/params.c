/* params.c - the parameter table and what is generated from it. */
#include "params.h"
#include "units.h"

#include "inject.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <errno.h>
#include <ini.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define OFF(field) offsetof(struct accum_config, field)

static const char *const strategy_names[] = {"paper", "pid", "full", NULL};
static const char *const scenario_names[] = {"roll-change", "hold", "step", NULL};
static const char *const tap_names[] = {"cylinder", "valve", NULL};
static const char *const model_names[] = {"average", "spans", NULL};
static const char *const friction_names[] = {"coulomb", "stribeck", "lugre", NULL};
/* The faults sim.fault injects, in the order of inject.h's enum; inject.c names them from here. */
const char *const inj_kind_names[] = {"none",
                                      "load_cell_stale",
                                      "load_cell_nan",
                                      "load_cell_range",
                                      "load_cell_frozen",
                                      "pressure_stale",
                                      "pressure_nan",
                                      "pressure_range",
                                      "pressure_frozen",
                                      "valve",
                                      NULL};

static const char *const heave_load_names[] = {"anchored", "mass", NULL};
static const char *const mb_bus_names[] = {"tcp", "rtu", NULL};
static const char *const mb_parity_names[] = {"none", "even", "odd", NULL};
static const char *const safe_names[] = {"hold", "ramp", "disable", NULL};
static const char *const journal_names[] = {"auto", "on", "off", NULL}; /* eventlog_journal */
static const char *const valve_mode_names[] = {"spool", "pq", NULL};
static const char *const can_fault_names[] = {
    "none", "load_cell_heartbeat", "load_cell_tpdo", "pressure_heartbeat", "pressure_tpdo", NULL};
static const char *const policy_names[] = {"other", "fifo", NULL};
static const char *const lc_reaction_names[] = {"degrade", "ramp", "disable", NULL};
static const char *const mb_kind_names[] = {"holding", "input", NULL};
static const char *const mb_dtype_names[] = {"int16", "uint16", "int32", "uint32", "float32", NULL};
static const char *const mb_order_names[] = {"abcd", "cdab", "badc", "dcba", NULL};
static const char *const mb_device_names[] = {"generic", "keller-30x", "laumas-tlu",
                                              "flintec-ft111", NULL};

/* A device preset fills in the signal's map; later settings still override it. */
static void mb_device_hook(struct accum_config *c, const struct param_def *p, int value)
{
    struct hal_modbus_signal_cfg *s =
        (struct hal_modbus_signal_cfg *)((char *)c + p->offset -
                                         offsetof(struct hal_modbus_signal_cfg, device));
    hal_modbus_apply_device(s, value);
}

/* Whether text is a host name by RFC 1123: labels of letters, digits and '-' (not first or
 * last), 1 .. 63 characters each, 253 in all, the last label not all digits. Returns NULL, or
 * why not. */
static const char *host_name_fault(const char *v, char *buf, size_t len)
{
    size_t n = strlen(v);
    size_t bad = strspn(v, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-.");
    if (bad < n) {
        if ((unsigned char)v[bad] >= 0x80)
            snprintf(buf, len, "a byte 0x%02x is not allowed in one", (unsigned char)v[bad]);
        else
            snprintf(buf, len, "'%c' is not allowed in one", v[bad]);
        return buf;
    }
    if (n > 253)
        return "longer than 253 characters";
    bool last_all_digits = false; /* the last label's */
    for (const char *label = v; *label;) {
        size_t k = strcspn(label, ".");
        if (k == 0)
            return "an empty label: two dots, or a dot first";
        if (k > 63)
            return "a label longer than 63 characters";
        if (label[0] == '-' || label[k - 1] == '-')
            return "a label that starts or ends with '-'";
        last_all_digits = strspn(label, "0123456789") >= k;
        label += k;
        if (*label == '.')
            label++; /* one dot at the end is the root's */
    }
    if (last_all_digits)
        return "its last label is all digits";
    return NULL;
}

/* A Modbus TCP device's host. libmodbus's TCP client (modbus_new_tcp) takes an IPv4 address as
 * inet_pton reads it and resolves no names: a host name or an IPv6 address is refused here with
 * the reason, where it would otherwise be taken and then never connect, silently. */
static int mb_host_check(const char *v, char *err, size_t errlen)
{
    static const char allowed[] = "allowed: an IPv4 address, four numbers 0 .. 255 (e.g. "
                                  "192.168.10.21)";
    struct in_addr a4;
    struct in6_addr a6;
    if (!*v) {
        snprintf(err, errlen, "empty: the Modbus device's address is needed; %s", allowed);
        return -1;
    }
    if (inet_pton(AF_INET, v, &a4) == 1)
        return 0;
    if (inet_pton(AF_INET6, v, &a6) == 1) {
        snprintf(err, errlen,
                 "'%s' is an IPv6 address: the Modbus TCP client connects over IPv4 only; %s", v,
                 allowed);
        return -1;
    }
    if (strspn(v, "0123456789.") == strlen(v)) {
        /* dotted numbers that are no address: say which part */
        char why[96] = "";
        int parts = 0;
        for (const char *c = v;; c++) {
            size_t k = strspn(c, "0123456789");
            parts++;
            if (k == 0)
                snprintf(why, sizeof why, "an empty part");
            else if (k > 3 || (k == 3 && strncmp(c, "255", 3) > 0))
                snprintf(why, sizeof why, "%.*s is above 255", (int)k, c);
            else if (k > 1 && c[0] == '0')
                snprintf(why, sizeof why, "%.*s has a leading zero", (int)k, c);
            if (why[0] || c[k] == '\0')
                break;
            c += k;
        }
        if (!why[0])
            snprintf(why, sizeof why, "%d part%s, not 4", parts, parts == 1 ? "" : "s");
        snprintf(err, errlen, "'%s' is not an IPv4 address: %s; %s", v, why, allowed);
        return -1;
    }
    char buf[96];
    const char *why = host_name_fault(v, buf, sizeof buf);
    if (why) {
        snprintf(err, errlen, "'%s' is neither an address nor a host name (%s); %s", v, why,
                 allowed);
        return -1;
    }
    snprintf(err, errlen,
             "'%s' is a host name: the Modbus TCP client (libmodbus modbus_new_tcp) resolves no "
             "names; %s",
             v, allowed);
    return -1;
}

const char *scenario_name(int s)
{
    return (s >= 0 && s < SCN_COUNT) ? scenario_names[s] : "?";
}

#define REAL(n, f, d, lo, hi, qq, u, fl, h)                                                        \
    {                                                                                              \
        n, PT_REAL, OFF(f), d, lo, hi, &qq, u, fl, NULL, h, NULL, 0, NULL, NULL                    \
    }
#define INT(n, f, d, lo, hi, fl, h)                                                                \
    {                                                                                              \
        n, PT_INT, OFF(f), d, lo, hi, NULL, "", fl, NULL, h, NULL, 0, NULL, NULL                   \
    }
#define BOOL(n, f, d, fl, h)                                                                       \
    {                                                                                              \
        n, PT_BOOL, OFF(f), d, 0, 1, NULL, "", fl, NULL, h, NULL, 0, NULL, NULL                    \
    }
#define ENUM(n, f, d, names, fl, h)                                                                \
    {                                                                                              \
        n, PT_ENUM, OFF(f), d, 0, 0, NULL, "", fl, names, h, NULL, 0, NULL, NULL                   \
    }
#define STR(n, f, d, fl, h)                                                                        \
    {                                                                                              \
        n, PT_STRING, OFF(f), 0, 0, 0, NULL, "", fl, NULL, h, d,                                   \
            sizeof(((struct accum_config *)0)->f), NULL, NULL                                      \
    }
#define STR_CHECK(n, f, d, fl, h, chk)                                                             \
    {                                                                                              \
        n, PT_STRING, OFF(f), 0, 0, 0, NULL, "", fl, NULL, h, d,                                   \
            sizeof(((struct accum_config *)0)->f), NULL, chk                                       \
    }
#define ENUM_HOOK(n, f, d, names, fl, h, hook)                                                     \
    {                                                                                              \
        n, PT_ENUM, OFF(f), d, 0, 0, NULL, "", fl, names, h, NULL, 0, hook, NULL                   \
    }
#define LIVE    PF_LIVE
#define RESTART 0

/* Defaults: the ALCOA exit accumulator of seed 000. Values the paper gives are marked [paper];
 * the rest are documented assumptions (see docs/plant.md). */
const struct param_def param_table[] = {
#include "control/params.def"
#include "plant_model/params.def"
#include "sim/params.def"
#include "plant_model/heave_params.def"
#include "hal/modbus_params.def"
#include "lab/params.def"
#include "firmware/core/supervisor_params.def"
#include "firmware/params.def"
#include "hal/can_params.def"
#include "firmware/core/runner_params.def"
};
const size_t param_count = sizeof param_table / sizeof param_table[0];

/* Names a parameter had before it moved, still taken on the way in (--set, INI files, the
 * socket); everything written names it by its name now. */
static const struct {
    const char *was, *now;
} renamed[] = {{"sim.tick", "loop.period"}, {"sim.csv_decimation", "log.decimation"}};

const struct param_def *param_find(const char *name)
{
    for (size_t i = 0; i < param_count; i++)
        if (strcmp(param_table[i].name, name) == 0)
            return &param_table[i];
    for (size_t k = 0; k < sizeof renamed / sizeof renamed[0]; k++)
        if (strcmp(renamed[k].was, name) == 0)
            return param_find(renamed[k].now);
    return NULL;
}

static double to_si(const struct param_def *p, double v)
{
    if (p->type != PT_REAL)
        return v;
    return v * unit_scale(p->q, p->unit);
}

static void store(struct accum_config *c, const struct param_def *p, double si)
{
    char *base = (char *)c + p->offset;
    switch (p->type) {
    case PT_STRING:
        break;
    case PT_REAL:
        *(double *)base = si;
        break;
    case PT_INT:
    case PT_ENUM:
        *(int *)base = (int)si;
        break;
    case PT_BOOL:
        *(bool *)base = si != 0.0;
        break;
    }
}

static double load(const struct accum_config *c, const struct param_def *p)
{
    const char *base = (const char *)c + p->offset;
    switch (p->type) {
    case PT_STRING:
        return 0.0;
    case PT_REAL:
        return *(const double *)base;
    case PT_INT:
    case PT_ENUM:
        return *(const int *)base;
    case PT_BOOL:
        return *(const bool *)base ? 1.0 : 0.0;
    }
    return 0.0;
}

void config_defaults(struct accum_config *c)
{
    memset(c, 0, sizeof *c);
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (p->type == PT_STRING)
            snprintf((char *)c + p->offset, p->str_size, "%s", p->def_str);
        else
            store(c, p, to_si(p, p->def));
    }
}

/* can.sync_period in loop ticks: 1 for 0 (every tick); config_finalize has checked that a
 * non-zero period is a whole multiple of the tick. */
static uint32_t can_sync_ticks(const struct accum_config *c)
{
    if (!(c->can.sync_period_s > 0.0))
        return 1;
    long n = lround(c->can.sync_period_s / c->loop_period_s);
    return n < 1 ? 1 : (uint32_t)n;
}

struct c408_master_cfg config_can_master(const struct accum_config *c)
{
    struct c408_master_cfg m = c408_master_defaults((uint8_t)c->can.valve_node);
    m.own_node = (uint8_t)c->can.node;
    m.own_hb_ms = (uint16_t)lround(c->can.heartbeat_s * 1e3);
    m.producer_hb_ms = (uint16_t)lround(c->can.valve_heartbeat_s * 1e3);
    m.valve_hb_timeout_ms = (uint16_t)lround(c->can.valve_timeout_s * 1e3);
    m.consumer_hb_ms = (uint16_t)lround(c->can.consumer_timeout_s * 1e3);
    m.step_timeout_s = c->can.step_timeout_s;
    m.sync_every = can_sync_ticks(c);
    m.control_mode = c->valve_mode == VALVE_PQ ? D408_MODE_PQ : D408_MODE_SPOOL;
    m.p_range_pa = c->can.valve_p_range_pa;
    return m;
}

bool config_can_in_use(const struct accum_config *c)
{
    return c->can.ifname[0] != '\0';
}

const char *const can_sensor_names[CAN_SENSOR_COUNT] = {"load cell", "pressure"};

int config_can_sensor(const struct accum_config *c, int which, struct c404_master_cfg *out)
{
    const struct can_timing *k = &c->can;
    int node = which == CAN_SENSOR_LOAD_CELL ? k->load_cell_node : k->pressure_node;
    if (node == 0)
        return 0;
    struct c404_master_cfg m = c404_master_defaults((uint8_t)node);
    m.producer_hb_ms = (uint16_t)lround(k->sensor_heartbeat_s * 1e3);
    m.hb_timeout_ms = (uint16_t)lround(k->sensor_timeout_s * 1e3);
    m.step_timeout_s = k->step_timeout_s;
    m.stale_syncs = (uint16_t)k->sensor_stale_syncs;
    m.scale = which == CAN_SENSOR_LOAD_CELL ? k->load_cell_unit_si : k->pressure_unit_si;
    *out = m;
    return 1;
}

int config_can_budget(const struct accum_config *c, struct can_budget *b, char *err, size_t errlen)
{
    struct can_budget_in in;
    memset(&in, 0, sizeof in);
    in.bitrate_bps = c->can.bitrate_bps;
    in.loop_period_s = c->loop_period_s;
    in.sync_period_s = c->can.sync_period_s;
    in.sync_bytes = 0; /* the master's SYNC carries no counter */
    in.own_node = c->can.node;
    in.heartbeat_s = c->can.heartbeat_s;
    can_budget_valve(&in.dev[in.n_dev++], c->can.valve_node, c->valve_mode == VALVE_PQ,
                     c->can.valve_heartbeat_s);
    /* Each CANopen sensor's TPDO1 as its bring-up maps it. */
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        struct c404_master_cfg sc;
        if (config_can_sensor(c, i, &sc))
            can_budget_sensor(&in.dev[in.n_dev++], can_sensor_names[i], sc.node, c404_tpdo_len(&sc),
                              c->can.sensor_heartbeat_s);
    }
    return can_budget_compute(&in, b, err, errlen);
}

int config_print_can_budget(const struct accum_config *c, FILE *out, char *err, size_t errlen)
{
    struct can_budget b;
    if (config_can_budget(c, &b, err, errlen) != 0)
        return -1;
    fprintf(out,
            "# CAN bus load, worst case: CAN 2.0A frames with worst-case bit stuffing and the\n"
            "# intermission, 47 + 8n + floor((34 + 8n - 1) / 4) bits for n data bytes; the\n"
            "# bring-up (NMT, SDO) and EMCY are not counted\n");
    fprintf(out, "bit rate %d bit/s (can.bitrate), SYNC every %.6g ms (can.sync_period%s)\n",
            c->can.bitrate_bps, b.sync_period_s * 1e3,
            c->can.sync_period_s > 0.0 ? "" : " 0: every loop.period");
    fprintf(out, "%-30s %5s %5s %10s %10s %8s\n", "frame", "bytes", "bits", "period", "bit/s",
            "load");
    for (int i = 0; i < b.n; i++) {
        const struct can_budget_item *it = &b.item[i];
        char per[32];
        snprintf(per, sizeof per, "%.6g ms", it->period_s * 1e3);
        fprintf(out, "%-30s %5d %5d %10s %10.0f %7.2f %%\n", it->what, it->bytes, it->bits, per,
                it->bps, it->share * 100.0);
    }
    bool over = b.load > c->can.max_load;
    fprintf(out, "%-30s %5s %5s %10s %10.0f %7.2f %%\n", "total", "", "", "", b.bps,
            b.load * 100.0);
    fprintf(out, "limit can.max_load %.6g %%: %s\n", c->can.max_load * 100.0,
            !over                  ? "within it"
            : config_can_in_use(c) ? "above it (refused)"
                                   : "above it (accumctl run would refuse it)");
    if (config_can_in_use(c))
        fprintf(out, "CAN in use on %s (can.interface): the limit is enforced\n", c->can.ifname);
    else
        fprintf(out, "CAN not in use (can.interface empty): the limit is enforced with "
                     "can.interface or accumctl run --can\n");
    return 0;
}

static void fmt_num(char *buf, size_t len, double v)
{
    snprintf(buf, len, "%.6g", v);
}

int param_set(struct accum_config *c, const char *name, const char *value, char *err, size_t errlen)
{
    const struct param_def *p = param_find(name);
    if (!p) {
        snprintf(err, errlen, "%s: unknown parameter ('accumctl params' lists them)", name);
        return -1;
    }
    char msg[320];
    double v = 0.0;
    switch (p->type) {
    case PT_REAL: {
        double si;
        if (unit_parse(p->q, p->unit, value, &si, msg, sizeof msg) != 0) {
            snprintf(err, errlen, "%s: %s", name, msg);
            return -1;
        }
        v = si / unit_scale(p->q, p->unit); /* back to the table's unit to check the range */
        /* The value went through the unit and back: allow for the rounding of that trip. */
        double tol = 1e-9 * (fabs(p->min) > fabs(p->max) ? fabs(p->min) : fabs(p->max));
        if (!(v >= p->min - tol && v <= p->max + tol)) {
            char a[32], b[32], x[32];
            fmt_num(a, sizeof a, p->min);
            fmt_num(b, sizeof b, p->max);
            fmt_num(x, sizeof x, v);
            snprintf(err, errlen, "%s: %s %s is out of range: must be %s %s %s (range %s .. %s %s)",
                     name, x, p->unit, v < p->min ? ">=" : "<=", v < p->min ? a : b, p->unit, a, b,
                     p->unit);
            return -1;
        }
        /* Within the rounding, a value past a limit is the limit: none is stored beyond it. */
        if (v < p->min)
            si = to_si(p, p->min);
        else if (v > p->max)
            si = to_si(p, p->max);
        store(c, p, si);
        return 0;
    }
    case PT_INT: {
        char *end;
        errno = 0;
        long l = strtol(value, &end, 10);
        bool overflow = errno == ERANGE;
        while (*end == ' ' || *end == '\t')
            end++;
        if (end == value || *end != '\0') {
            snprintf(err, errlen, "%s: '%s' is not a whole number", name, value);
            return -1;
        }
        if (overflow) { /* whole, but beyond a long: beyond any limit too */
            snprintf(err, errlen, "%s: '%s' is out of range: must be %s %.0f (range %.0f .. %.0f)",
                     name, value, l < 0 ? ">=" : "<=", l < 0 ? p->min : p->max, p->min, p->max);
            return -1;
        }
        if (l < (long)p->min || l > (long)p->max) {
            snprintf(err, errlen, "%s: %ld is out of range: must be %s %.0f (range %.0f .. %.0f)",
                     name, l, l < (long)p->min ? ">=" : "<=", l < (long)p->min ? p->min : p->max,
                     p->min, p->max);
            return -1;
        }
        v = (double)l;
        break;
    }
    case PT_BOOL:
        /* Exactly as written, as a choice is: "ON" or "On" is no more a boolean than "Hold" is
         * a choice of hold. */
        if (!strcmp(value, "1") || !strcmp(value, "true") || !strcmp(value, "on") ||
            !strcmp(value, "yes"))
            v = 1.0;
        else if (!strcmp(value, "0") || !strcmp(value, "false") || !strcmp(value, "off") ||
                 !strcmp(value, "no"))
            v = 0.0;
        else {
            snprintf(err, errlen, "%s: '%s' is not a boolean (use on/off, true/false, 1/0)", name,
                     value);
            return -1;
        }
        break;
    case PT_STRING: {
        size_t n = strlen(value);
        if (n + 1 > p->str_size) {
            snprintf(err, errlen, "%s: '%.40s...' is %zu characters, at most %zu", name, value, n,
                     p->str_size - 1);
            return -1;
        }
        for (size_t k = 0; k < n; k++) {
            if ((unsigned char)value[k] < 0x20 || value[k] == 0x7f) {
                snprintf(err, errlen, "%s: a control character in the value", name);
                return -1;
            }
        }
        if (p->check && p->check(value, msg, sizeof msg) != 0) {
            snprintf(err, errlen, "%s: %s", name, msg);
            return -1;
        }
        snprintf((char *)c + p->offset, p->str_size, "%s", value);
        return 0;
    }
    case PT_ENUM: {
        int found = -1;
        char list[160] = "";
        for (int i = 0; p->enum_names[i]; i++) {
            if (strcmp(p->enum_names[i], value) == 0)
                found = i;
            strncat(list, i ? ", " : "", sizeof list - strlen(list) - 1);
            strncat(list, p->enum_names[i], sizeof list - strlen(list) - 1);
        }
        if (found < 0) {
            snprintf(err, errlen, "%s: '%s' is not one of: %s", name, value, list);
            return -1;
        }
        v = found;
        break;
    }
    }
    store(c, p, v);
    if (p->on_set)
        p->on_set(c, p, (int)v);
    return 0;
}

int param_set_assignment(struct accum_config *c, const char *assignment, char *err, size_t errlen)
{
    const char *eq = strchr(assignment, '=');
    if (!eq || eq == assignment) {
        snprintf(err, errlen, "'%s': expected name=value", assignment);
        return -1;
    }
    char name[128];
    size_t n = (size_t)(eq - assignment);
    if (n >= sizeof name) {
        snprintf(err, errlen, "'%.40s...': parameter name too long", assignment);
        return -1;
    }
    memcpy(name, assignment, n);
    name[n] = '\0';
    return param_set(c, name, eq + 1, err, errlen);
}

bool param_live(const struct param_def *p)
{
    return (p->flags & PF_LIVE) && p->type != PT_STRING;
}

bool param_differs(const struct accum_config *a, const struct accum_config *b,
                   const struct param_def *p)
{
    if (p->type == PT_STRING)
        return strcmp((const char *)a + p->offset, (const char *)b + p->offset) != 0;
    return load(a, p) != load(b, p);
}

int config_reload_merge(const struct accum_config *running, const struct accum_config *fresh,
                        struct accum_config *out, char *err, size_t errlen)
{
    *out = *running;
    int n = 0;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!param_live(p) || !param_differs(running, fresh, p))
            continue;
        store(out, p, load(fresh, p)); /* the value itself, not its 6-digit display */
        n++;
    }
    if (n == 0)
        return 0;
    char msg[400];
    if (config_finalize(out, msg, sizeof msg) != 0) {
        snprintf(err, errlen,
                 "%s (the new live values checked together, with the restart-only ones at "
                 "their running values until a restart)",
                 msg);
        *out = *running;
        return -1;
    }
    return n;
}

double param_value_si(const struct accum_config *c, const struct param_def *p)
{
    return p->type == PT_STRING ? 0.0 : load(c, p);
}

void param_format(const struct accum_config *c, const struct param_def *p, char *buf, size_t len)
{
    double v = load(c, p);
    switch (p->type) {
    case PT_REAL:
        snprintf(buf, len, "%.6g%s%s", v / unit_scale(p->q, p->unit), p->unit[0] ? " " : "",
                 p->unit);
        break;
    case PT_INT:
        snprintf(buf, len, "%d", (int)v);
        break;
    case PT_BOOL:
        snprintf(buf, len, "%s", v != 0.0 ? "on" : "off");
        break;
    case PT_ENUM:
        snprintf(buf, len, "%s", p->enum_names[(int)v]);
        break;
    case PT_STRING:
        snprintf(buf, len, "%s", (const char *)c + p->offset);
        break;
    }
}

/* inih's reader, in place of its fgets: it counts the lines, and a line longer than the
 * parser's buffer or with a NUL byte in it ends the read with an error. (With fgets, inih takes
 * the rest of a long line for a line of its own, so the tail of a long comment can be read as a
 * setting; and a NUL ends a line early, unseen: what follows it is lost.)
 *
 * It also ends the read at an indented line after a key: inih takes such a line for more of the
 * key's value (its multi-line continuation, a build option that Debian's libinih has on), so
 * "safe_pressure = 600 psi" and then "    1200" would set 1200. The rule is inih's own: a line
 * that starts with white space and is no comment, once a key has been read and until the next
 * [section]. */
struct ini_reader {
    FILE *f;
    int line;     /* the lines read so far: the current one */
    int bad_line; /* the first line refused; 0 if none */
    const char *why;
    int max;           /* too long: the longest line the parser takes */
    bool key;          /* a key has been read since the last [section] */
    char section[64];  /* the current [section] */
    char last_key[96]; /* that key, for the message */
    char why_buf[300]; /* a continuation's message */
};

/* Follows the parser's view of the line just read: its section, its last key; refuses a
 * continuation. Returns false for a refused line. */
static bool ini_track(struct ini_reader *r, const char *line)
{
    const char *s = line;
    if (r->line == 1 && !strncmp(s, "\xEF\xBB\xBF", 3))
        s += 3; /* the UTF-8 byte order mark, which inih skips */
    const char *start = s;
    while (isspace((unsigned char)*start))
        start++;
    if (*start == '\0' || *start == ';' || *start == '#')
        return true; /* blank, or a comment: inih keeps its last key over them */
    size_t n = strlen(start);
    while (n > 0 && isspace((unsigned char)start[n - 1]))
        n--;
    if (start > s && r->key) {
        snprintf(r->why_buf, sizeof r->why_buf,
                 "an indented line after the key %s%s%s ('%.*s'): the parser would take it for "
                 "more of that value; a value is one line (remove the indentation)",
                 r->section, r->section[0] ? "." : "", r->last_key, n > 60 ? 60 : (int)n, start);
        r->why = r->why_buf;
        r->bad_line = r->line;
        return false;
    }
    if (*start == '[') {
        size_t k = strcspn(start + 1, "]");
        if (start[1 + k] == ']') {
            snprintf(r->section, sizeof r->section, "%.*s", (int)k, start + 1);
            r->key = false;
        }
        return true;
    }
    size_t k = strcspn(start, "=:");
    if (start[k] == '\0')
        return true; /* no key: the parser's syntax error */
    while (k > 0 && isspace((unsigned char)start[k - 1]))
        k--;
    snprintf(r->last_key, sizeof r->last_key, "%.*s", (int)k, start);
    r->key = true;
    return true;
}

static char *ini_read_line(char *str, int num, void *stream)
{
    struct ini_reader *r = stream;
    if (r->bad_line)
        return NULL;
    int n = 0, c = EOF;
    while (n < num - 1 && (c = getc(r->f)) != EOF) {
        if (c == '\0') {
            r->bad_line = r->line + 1;
            r->why = "a NUL byte in the line";
            return NULL;
        }
        str[n++] = (char)c;
        if (c == '\n')
            break;
    }
    if (n == 0)
        return NULL;
    str[n] = '\0';
    r->line++;
    if (n == num - 1 && str[n - 1] != '\n') {
        int next = getc(r->f); /* the newline just past the buffer is still the same line */
        if (next != '\n' && next != EOF) {
            r->bad_line = r->line;
            r->why = "line too long";
            r->max = num - 1;
            return NULL;
        }
    }
    if (!ini_track(r, str))
        return NULL;
    return str;
}

struct ini_ctx {
    struct accum_config *c;
    char *err;
    size_t errlen;
    const char *path;
    int failed; /* the line of the first value refused, 0 if none */
    const struct ini_reader *rd;
};

static int cfg_ini_handler(void *user, const char *section, const char *name, const char *value
#if INI_HANDLER_LINENO
                           ,
                           int lineno
#endif
)
{
    struct ini_ctx *x = user;
#if INI_HANDLER_LINENO
    (void)lineno;
#endif
    if (x->failed)
        return 0;
    char full[160];
    if (section[0])
        snprintf(full, sizeof full, "%s.%s", section, name);
    else
        snprintf(full, sizeof full, "%s", name);
    char msg[400];
    if (param_set(x->c, full, value, msg, sizeof msg) != 0) {
        snprintf(x->err, x->errlen, "%s:%d: %s", x->path, x->rd->line, msg);
        x->failed = x->rd->line;
        return 0;
    }
    return 1;
}

int config_load_ini(struct accum_config *c, const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open config: %s", path, strerror(errno));
        return -1;
    }
    int rc = config_load_ini_stream(c, f, path, err, errlen);
    fclose(f);
    return rc;
}

int config_load_ini_stream(struct accum_config *c, FILE *f, const char *path, char *err,
                           size_t errlen)
{
    struct ini_reader rd = {.f = f};
    struct ini_ctx x = {c, err, errlen, path, 0, &rd};
    errno = 0;
    int rc = ini_parse_stream(ini_read_line, &rd, cfg_ini_handler, &x);
    if (ferror(f)) {
        /* The parser takes a read error for the end of the file (a directory, an I/O error):
         * what was read is not the whole configuration. */
        snprintf(err, errlen, "%s: cannot read config: %s", path, strerror(errno ? errno : EIO));
        return -1;
    }
    if (x.failed && !(rc > 0 && rc < x.failed)) /* the first error; its message has its line */
        return -1;
    if (rc > 0) {
        snprintf(err, errlen, "%s:%d: syntax error (expected [section] or name = value)", path, rc);
        return -1;
    }
    if (rd.bad_line) {
        if (rd.max)
            snprintf(err, errlen, "%s:%d: %s (at most %d characters a line)", path, rd.bad_line,
                     rd.why, rd.max);
        else
            snprintf(err, errlen, "%s:%d: %s", path, rd.bad_line, rd.why);
        return -1;
    }
    if (rc < 0) {
        snprintf(err, errlen, "%s: cannot read config", path);
        return -1;
    }
    return 0;
}

struct preset {
    const char *name;
    const char *help;
    const char *const *sets;
};

static const char *const preset_alcoa[] = {NULL};
static const char *const preset_hard[] = {"friction.static_ratio_up=1.2",
                                          "friction.static_ratio_down=1.2", NULL};
static const char *const preset_spans[] = {"plant.model=spans", NULL};
/* coil-line-16: a second, smaller exit accumulator: an aluminium coil line with a thinner,
 * narrower strip. The same hydraulic practice as ALCOA's (1200 psi supply, 200 psi return, the
 * paper's 35 Hz valve and oil); every size is its own. Arithmetic (1 ft/min = 0.2 in/s):
 * - Strip 0.020 x 40 in (ALCOA's assumed 0.025 x 50), E = 10e6 psi: A E = 8.0e6 lbf.
 * - N = 16 spans, 17 rolls, 8 on the carriage. Rolls 14 in (R = 7 in): ALCOA's 18 in x 0.8 for the
 *   thinner strip. Carriage: ALCOA's 16,134 lbf / 17 carriage rolls = 949 lbf a roll, x 0.8 (roll
 *   face, 40/50 in) x 14/18 (diameter, same wall) = 590 lbf x 8 = 4,720, so 4,700 lbf. Idler
 *   J = 5 kg m2 x 0.8 x (7/9)^3 = 1.9 kg m2 (face x R^3); bearing B as ALCOA's. Shortest span
 *   24 x 14/18 = 18 in.
 * - Cylinders 6 in bore, 2 in rod: rod side pi/4 (36 - 4) = 25.13 in2 (ALCOA's 71.5 is 10 in x
 *   3 in). p_ref = 720 psi = 60 % of the supply; the set-point is the reflected tension, as the
 *   paper derives ALCOA's: t_ref = (720 x 25.13 - 4700) / 16 = 837.2 lbf (1047 psi in the strip,
 *   ALCOA 933 psi). 60 %, the low end of 60-70 %, because of the seal friction (next): a 2.5 in
 *   rod (23.37 in2) sits at 774 psi (65 %) but rises at 774 + 321 = 1095 psi (91 %), 105 psi
 *   left across the valve; with 6 x 2 in the rise is 720 + 281 = 1001 psi (83 %; ALCOA 939,
 *   78 %), 199 psi across the valve.
 * - Friction, plant truth: seal friction per inch of seal circumference, ALCOA's scaled by
 *   (bore + rod) = (6 + 2) / (10 + 3) = 0.615 (both seals see the rod-side pressure; 720 against
 *   780 psi is ignored, -8 %): up 10,900 -> 6,708 lbf and 150 -> 92.3 lbf s/in, down 800 -> 492
 *   lbf and 100 -> 61.5 lbf s/in; breakaway 1.02 x Coulomb (same seals); LuGre sigma0 = 6,708 lbf
 *   / 0.02 in, sigma1 2500 x 0.615. A small cylinder has more seal friction per psi
 *   (circumference / area ~ 1 / (bore - rod)): 281 psi up at rated speed, ALCOA's 159.
 * - Line 300 ft/min = 60 in/s: exit stopped, the carriage rises at 60 / 16 = 3.75 in/s (ram
 *   1.875 in/s) and each cylinder takes 25.13 x 1.875 = 47.1 in3/s. Valve: q_dp = 1200 - 720 = 480
 *   psi (ALCOA's 420 is 1200 - 780). At the rise's 199 psi across it, 2 x 47.1 in3/s needs
 *   q_full = 94.2 x sqrt(480 / 199) = 146, so 150 in3/s (3.2 x the rated flow at 480 psi).
 * - Pipe 1.0 in bore: both cylinders' 94.2 in3/s at 120 in/s (ALCOA 134 in/s in 1.5 in), Re 1136,
 *   laminar. Lengths ALCOA's x 0.8 (the narrower line): 185 in valve-tee, 220 in tee-cylinder, the
 *   same fittings; 12.2 psi drop at rated flow (accumctl paper). V_in by ALCOA's rule, half the
 *   valve-to-cylinder pipe plus dead volume: pi/4 x 405 / 2 = 159 + ALCOA's 1.4 in of area (100 /
 *   71.5) x 25.13 = 35, so 195 in3. Leakage 2.5 % of rated flow at p_ref - p_r, ALCOA's rule:
 *   0.025 x 47.1 / 520 = 0.0023 in3/(s psi). beta as ALCOA's (same oil and hose).
 * - Roll change: AB and CD 5 s, BC 25 s: rise (2.5 + 25 + 2.5) s x 3.75 in/s = 112.5 in, from
 *   36 in to 148.5 in of a 200 in travel (2 x 100 in ram stroke): 51.5 in to the top stop.
 *   Storage 16 x 200 in = 267 ft, 53 s at 300 ft/min. Overspeed 80 ft/min (27 % of v_p, ALCOA's
 *   150 / 561): down at 1.0 in/s.
 * - Carriage-on-strip mode sqrt((16 x 8e6 / L) / (4700 / 386.09)), L = 18 in + x_c: 70 Hz at the
 *   start, 40 Hz at the top (ALCOA's roll change 66 .. 38 Hz). With the same valve that keeps
 *   comp.ref_model_hz (25 Hz) and comp.valve_lag at their defaults.
 * - boost = 281 psi: the boost that zeroes the load-cell change during the rise, found the way
 *   ALCOA's 165 psi was (Table I): accumctl identify --boost-sweep on paper-strategy roll changes
 *   at 0..350 psi gives 281.0 psi, as (6,708 + 92.3 x 3.75) / 25.13 = 280.7. boost_threshold is
 *   the practice's 25 ft/min.
 * - tension.trim_max 450 psi: ALCOA's 250 psi is 1.57 x its 159 psi of upward loss; 1.6 x 281.
 *   sup.safe_pressure 545 psi: the strip at 67.5 % of t_ref, as ALCOA's 600 psi leaves it: (4700 +
 *   16 x 0.675 x 837.2) / 25.13 = 547. p_ref_min/max as ALCOA's (return + 100, supply - 50).
 * - model.* = the plant above (the nominal case is nominal).
 * - pid.* and tension.*: exactly what `accumctl tune --preset coil-line-16 --loop both` suggests
 *   (its --write output; tune reads none of pid.*, tension.*, comp.*, boost):
 *     pressure relay at 720 psi: Ku 0.0054906 1/psi, Tu 36.5 ms, promised overshoot 9.8 %;
 *     tension relay over x_c = 44.7 .. 148.5 in: Ku 0.1839 psi/lbf at 148.3 in, Tu 26.0 ms.
 * - comp.*: what `accumctl identify` fits from a logged roll change under the pid strategy (the
 *   cascade needs no friction estimate; every tick logged): the commissioning engineer's entry,
 *   the down breakaway as identified (1.149 from its one start, against the plant's 1.02). */
static const char *const preset_coil16[] = {
    /* strip and carriage */
    "plant.n_spans=16", "plant.strip_thickness=0.020in", "plant.strip_width=40in",
    "plant.strip_modulus=10e6psi", "plant.carriage_weight=4700lbf", "plant.roll_radius=7in",
    "plant.roll_inertia=1.9kg*m2", "plant.bearing=0.1", "plant.span_min=18in", "plant.travel=200in",
    /* cylinders, oil, pipe, valve */
    "plant.a_cyl=25.1327in2", "plant.v_in=195in3", "plant.beta=150000psi", "plant.leakage=0.0023",
    "plant.p_supply=1200psi", "plant.p_return=200psi", "pipe.diameter=1.0in",
    "pipe.common_length=185in", "pipe.common_k=3.36", "pipe.branch_length=220in",
    "pipe.branch_k=4.56", "pipe.rated_flow=94.2in3/s", "pump.q_knee=94.2in3/s",
    "valve.q_full=150in3/s", "valve.q_dp=480psi", "valve.fn=35Hz", "valve.zeta=0.7",
    /* friction (the plant's truth) */
    "friction.coulomb_up=6708lbf", "friction.viscous_up=92.3", "friction.static_ratio_up=1.02",
    "friction.coulomb_down=492lbf", "friction.viscous_down=61.5", "friction.static_ratio_down=1.02",
    "friction.lugre_sigma0=335400", "friction.lugre_sigma1=1540",
    /* roll change */
    "profile.v_process=300ft/min", "profile.ab=5s", "profile.bc=25s", "profile.cd=5s",
    "profile.de=3s", "profile.fg=3s", "profile.overspeed=80ft/min", "sim.x_start=36in",
    /* the controller's model: the plant's nominal values */
    "model.n_spans=16", "model.carriage_weight=4700lbf", "model.a_cyl=25.1327in2",
    "model.v_in=195in3", "model.beta=150000psi", "model.leakage=0.0023",
    "model.valve.q_full=150in3/s", "model.valve.q_dp=480psi", "model.valve.fn=35Hz",
    "model.valve.zeta=0.7", "model.p_supply=1200psi", "model.p_return=200psi",
    "model.pressure.latency=0s",
    /* set-points, the paper's practice, limits */
    "t_ref=837.22lbf", "p_ref=720psi", "boost=281psi", "boost_threshold=25ft/min",
    "p_ref_min=300psi", "p_ref_max=1150psi", "tension.trim_max=450psi", "sup.safe_pressure=545psi",
    /* accumctl tune --preset coil-line-16 --loop both --write FILE, as written */
    "pid.x_ref=36in", "pid.kp=0.00151208", "pid.ki=0.00702482", "tension.kp=0.0574593",
    "tension.ki=1.00453",
    /* accumctl identify on a pid-strategy roll change of this preset */
    "comp.coulomb_up=6708.3lbf", "comp.viscous_up=92.20", "comp.static_ratio_up=1.0129",
    "comp.coulomb_down=492.3lbf", "comp.viscous_down=61.08", "comp.static_ratio_down=1.1489", NULL};
static const struct preset presets[] = {
    {"alcoa", "the ALCOA exit accumulator of seed 000 (the defaults)", preset_alcoa},
    {"alcoa-hard-breakaway", "ALCOA with breakaway friction 20% above Coulomb, up and down",
     preset_hard},
    {"alcoa-spans", "ALCOA with every span tension and idler speed (eq. 2-3)", preset_spans},
    {"coil-line-16", "a 16-span coil line, 0.020 x 40 in strip, 720 psi (see params.c)",
     preset_coil16},
};

int config_apply_preset(struct accum_config *c, const char *name, char *err, size_t errlen)
{
    for (size_t i = 0; i < sizeof presets / sizeof presets[0]; i++) {
        if (strcmp(presets[i].name, name) != 0)
            continue;
        for (int j = 0; presets[i].sets[j]; j++)
            if (param_set_assignment(c, presets[i].sets[j], err, errlen) != 0)
                return -1;
        return 0;
    }
    /* The names from the table, so a preset added there is listed here too. */
    char list[256] = "";
    for (size_t i = 0; i < sizeof presets / sizeof presets[0]; i++) {
        strncat(list, i ? ", " : "", sizeof list - strlen(list) - 1);
        strncat(list, presets[i].name, sizeof list - strlen(list) - 1);
    }
    snprintf(err, errlen, "--preset %s: unknown preset (%s)", name, list);
    return -1;
}

int config_preset_count(void)
{
    return (int)(sizeof presets / sizeof presets[0]);
}

const char *config_preset_name(int i)
{
    return i >= 0 && i < config_preset_count() ? presets[i].name : NULL;
}

void config_list_presets(FILE *out)
{
    for (size_t i = 0; i < sizeof presets / sizeof presets[0]; i++)
        fprintf(out, "  %-22s %s\n", presets[i].name, presets[i].help);
}

/* The CAN settings together: the sensors' timeout, the SYNC period on the loop's grid, one
 * node id per device, and the bus's load when the controller is on a bus. */
static int config_finalize_can(struct accum_config *c, char *err, size_t errlen)
{
    struct can_timing *k = &c->can;
    /* A CAN sensor: its PV's unit, and the signal on one bus only. */
    const struct {
        const char *name, *unit, *mb;
        int node, mbs;
        const struct quantity *q;
        double *si;
    } cs[CAN_SENSOR_COUNT] = {{"load_cell", k->load_cell_unit, "load_cell", k->load_cell_node,
                               MBS_LOAD_CELL, &Q_FORCE, &k->load_cell_unit_si},
                              {"pressure", k->pressure_unit, "pressure", k->pressure_node,
                               MBS_PRESSURE, &Q_PRESSURE, &k->pressure_unit_si}};
    for (int i = 0; i < CAN_SENSOR_COUNT; i++) {
        double u = unit_scale(cs[i].q, cs[i].unit);
        *cs[i].si = u > 0.0 ? u : 1.0;
        if (cs[i].node == 0)
            continue;
        if (u == 0.0) {
            char list[256];
            unit_list(cs[i].q, list, sizeof list);
            snprintf(err, errlen, "can.%s.unit: '%s' is not a %s unit (accepted: %s)", cs[i].name,
                     cs[i].unit, cs[i].q->name, list);
            return -1;
        }
        if (c->mb.sig[cs[i].mbs].enabled) {
            snprintf(err, errlen,
                     "can.%s.node %d and modbus.%s.enabled: the %s is read from one bus; set "
                     "can.%s.node = 0 or modbus.%s.enabled = off",
                     cs[i].name, cs[i].node, cs[i].mb, can_sensor_names[i], cs[i].name, cs[i].mb);
            return -1;
        }
    }
    if (!(k->sensor_timeout_s >= 2.0 * k->sensor_heartbeat_s)) {
        snprintf(err, errlen,
                 "can.sensor_timeout %g ms must be at least twice can.sensor_heartbeat %g ms (one "
                 "late heartbeat must not fault the link)",
                 k->sensor_timeout_s * 1e3, k->sensor_heartbeat_s * 1e3);
        return -1;
    }
    if (k->sync_period_s > 0.0 && (k->load_cell_node || k->pressure_node)) {
        snprintf(err, errlen,
                 "can.sync_period %.6g ms with can.%s.node %d: a CAN sensor samples on the SYNC, "
                 "which goes out every tick (loop.period %.6g ms) once a sensor is on the bus; set "
                 "can.sync_period = 0",
                 k->sync_period_s * 1e3, k->load_cell_node ? "load_cell" : "pressure",
                 k->load_cell_node ? k->load_cell_node : k->pressure_node, c->loop_period_s * 1e3);
        return -1;
    }
    const int need[] = {0, k->load_cell_node, k->load_cell_node, k->pressure_node,
                        k->pressure_node};
    if (c->sim.can_fault > 0 && c->sim.can_fault < (int)(sizeof need / sizeof need[0]) &&
        need[c->sim.can_fault] == 0) {
        snprintf(err, errlen, "sim.can_fault %s: the %s is not on CAN (can.%s.node 0)",
                 can_fault_names[c->sim.can_fault],
                 c->sim.can_fault <= SIM_CAN_LOAD_CELL_TPDO ? "load cell" : "pressure",
                 c->sim.can_fault <= SIM_CAN_LOAD_CELL_TPDO ? "load_cell" : "pressure");
        return -1;
    }
    if (k->sync_period_s > 0.0) {
        double n = k->sync_period_s / c->loop_period_s;
        if (!(n >= 1.0 - 1e-9) || fabs(n - nearbyint(n)) > 1e-6 * n) {
            snprintf(err, errlen,
                     "can.sync_period %.6g ms: must be 0 (every tick) or a whole multiple of "
                     "loop.period %.6g ms",
                     k->sync_period_s * 1e3, c->loop_period_s * 1e3);
            return -1;
        }
    }
    const struct {
        const char *name;
        int node;
    } nodes[] = {{"can.node", k->node},
                 {"can.valve.node", k->valve_node},
                 {"can.load_cell.node", k->load_cell_node},
                 {"can.pressure.node", k->pressure_node}};
    const int n_nodes = (int)(sizeof nodes / sizeof nodes[0]);
    for (int i = 0; i < n_nodes; i++) {
        for (int j = i + 1; j < n_nodes; j++) {
            if (nodes[i].node == 0 || nodes[i].node != nodes[j].node)
                continue;
            char list[200] = "";
            for (int m = 0; m < n_nodes; m++) {
                size_t used = strlen(list);
                snprintf(list + used, sizeof list - used, "%s%s %d", m ? ", " : "", nodes[m].name,
                         nodes[m].node);
            }
            snprintf(err, errlen,
                     "%s %d is also %s: each CANopen node on the bus needs its own id (%s; 0 "
                     "for a sensor: not on CAN; --node sets can.valve.node)",
                     nodes[j].name, nodes[j].node, nodes[i].name, list);
            return -1;
        }
    }
    struct can_budget b;
    if (config_can_budget(c, &b, err, errlen) != 0)
        return -1;
    if (config_can_in_use(c) && b.load > k->max_load) {
        int top[3];
        int n = can_budget_top(&b, top, 3);
        char most[200] = "";
        for (int i = 0; i < n; i++) {
            size_t used = strlen(most);
            snprintf(most + used, sizeof most - used, "%s%s %.1f %%", i ? ", " : "",
                     b.item[top[i]].what, b.item[top[i]].share * 100.0);
        }
        snprintf(err, errlen,
                 "CAN bus load %.1f %% (worst case, %.0f bit/s at can.bitrate %d bit/s) is above "
                 "can.max_load %.6g %%; the most: %s (a higher can.bitrate or a longer "
                 "can.sync_period lowers it; accumctl params --can-budget lists every frame)",
                 b.load * 100.0, b.bps, k->bitrate_bps, k->max_load * 100.0, most);
        return -1;
    }
    return 0;
}

/* The plant's derivations from its settings, and the checks on its own settings. */
static int finalize_plant(struct accum_config *c, char *err, size_t errlen)
{
    struct plant_params *p = &c->plant;
    p->m_c_kg = c->carriage_weight_n / p->g_mps2;
    p->strip_ae_n = c->strip_thickness_m * c->strip_width_m * c->strip_modulus_pa;
    p->k_q = c->valve_q_full_m3ps / sqrt(c->valve_q_dp_pa);
    /* Derived from the settings only, never from an earlier derivation: finalising twice is
     * finalising once (a live set re-finalises the running configuration). */
    p->fr = c->plant_fr;
    p->fr.coulomb_up_n *= c->friction_scale;
    p->fr.coulomb_down_n *= c->friction_scale;
    p->fr.static_up_n = p->fr.coulomb_up_n * c->static_ratio_up;
    p->fr.static_down_n = p->fr.coulomb_down_n * c->static_ratio_down;
    p->fr.viscous_up_nspm *= c->friction_scale;
    p->fr.viscous_down_nspm *= c->friction_scale;
    pipe_prepare(&p->pipe);
    if (c->hal.load_cell_span > p->n_spans) {
        snprintf(err, errlen,
                 "sensor.load_cell.span: %d is out of range: must be <= "
                 "plant.n_spans = %d",
                 c->hal.load_cell_span, p->n_spans);
        return -1;
    }
    if (!(p->p_s_pa > p->p_r_pa)) {
        snprintf(err, errlen, "plant.p_supply: must exceed plant.p_return");
        return -1;
    }
    return 0;
}

/* The CAN links' heartbeats and timeouts, then the rest of the CAN settings. */
static int finalize_can(struct accum_config *c, char *err, size_t errlen)
{
    if (!(c->can.valve_timeout_s >= 2.0 * c->can.valve_heartbeat_s) ||
        !(c->can.consumer_timeout_s >= 2.0 * c->can.heartbeat_s)) {
        snprintf(err, errlen,
                 "can.valve_timeout %g ms must be at least twice can.valve_heartbeat %g ms, and "
                 "can.consumer_timeout %g ms at least twice can.heartbeat %g ms (one late "
                 "heartbeat must not fault the link)",
                 c->can.valve_timeout_s * 1e3, c->can.valve_heartbeat_s * 1e3,
                 c->can.consumer_timeout_s * 1e3, c->can.heartbeat_s * 1e3);
        return -1;
    }
    return config_finalize_can(c, err, errlen);
}

/* The controller's pressure reference range. */
static int check_reference_range(const struct accum_config *c, char *err, size_t errlen)
{
    if (!(c->ctl.p_ref_min_pa < c->ctl.p_ref_max_pa)) {
        snprintf(err, errlen, "p_ref_min: must be below p_ref_max");
        return -1;
    }
    return 0;
}

/* The simulated carriage's start within the plant's travel. */
static int check_sim_start(const struct accum_config *c, char *err, size_t errlen)
{
    if (c->sim.x_start_m > c->plant.travel_m) {
        snprintf(err, errlen,
                 "sim.x_start: %.6g in is out of range: must be <= plant.travel = "
                 "%.6g in",
                 c->sim.x_start_m / INCH, c->plant.travel_m / INCH);
        return -1;
    }
    return 0;
}

/* The supervisor's limits: what it takes from the loop and the controller, and the
 * plausible ranges of the readings. */
static int finalize_supervisor(struct accum_config *c, char *err, size_t errlen)
{
    c->sup.dt_s = c->loop_period_s;
    c->sup.t_ref_n = c->ctl.t_ref_n;
    c->sup.rest_v_mps = c->ctl.rest_v_mps;
    c->sup.load_cell.max_age_s = c->max_age_load_cell_s;
    c->sup.pressure.max_age_s = c->max_age_pressure_s;
    if (!(c->sup.load_cell.min < c->sup.load_cell.max) ||
        !(c->sup.pressure.min < c->sup.pressure.max)) {
        snprintf(err, errlen,
                 "sup.load_cell.min %g lbf must be below sup.load_cell.max %g lbf, and "
                 "sup.pressure.min %g psi below sup.pressure.max %g psi",
                 c->sup.load_cell.min / LBF, c->sup.load_cell.max / LBF, c->sup.pressure.min / PSI,
                 c->sup.pressure.max / PSI);
        return -1;
    }
    return 0;
}

/* The controller's model of the plant: the nominal geometry, model.* alone (its friction
 * estimate is separate, comp.*; standard gravity: the weight is what is stated). */
static int finalize_model(struct accum_config *c, char *err, size_t errlen)
{
    const struct model_settings *ms = &c->model;
    c->ctl.model.n_spans = ms->n_spans;
    c->ctl.model.g_mps2 = 9.80665;
    c->ctl.model.m_c_kg = ms->carriage_weight_n / c->ctl.model.g_mps2;
    c->ctl.model.a_cyl_m2 = ms->a_cyl_m2;
    c->ctl.model.v_in_m3 = ms->v_in_m3;
    c->ctl.model.beta_pa = ms->beta_pa;
    c->ctl.model.k_q = ms->valve_q_full_m3ps / sqrt(ms->valve_q_dp_pa);
    c->ctl.model.p_s_pa = ms->p_supply_pa;
    c->ctl.model.p_r_pa = ms->p_return_pa;
    c->ctl.model.c_m = ms->leakage_m3ps_pa;
    c->ctl.model.valve_fn_hz = ms->valve_fn_hz;
    c->ctl.model.valve_zeta = ms->valve_zeta;
    c->ctl.model.pq_kp_per_pa = ms->valve_pq_kp_per_pa;
    c->ctl.model.pq_kd_s_per_pa = ms->valve_pq_kd_s_per_pa;
    {
        /* dp(q) = r_lin q + r_quad q^2 through the two stated points */
        double q = ms->pipe_q_m3ps, dp = ms->pipe_dp_pa, dh = ms->pipe_dp_half_pa;
        if (!(dh >= 0.25 * dp && dh <= 0.5 * dp)) {
            snprintf(err, errlen,
                     "model.pipe.dp_half %g psi must lie between a quarter and a half of "
                     "model.pipe.dp %g psi (all turbulent .. all laminar)",
                     dh / PSI, dp / PSI);
            return -1;
        }
        c->ctl.model.pipe_r_quad = 2.0 * (dp - 2.0 * dh) / (q * q);
        c->ctl.model.pipe_r_lin = (dp - c->ctl.model.pipe_r_quad * q * q) / q;
    }
    c->ctl.model.p_latency_s = ms->pressure_latency_s;
    c->ctl.dp_ref_pa = ms->valve_q_dp_pa;
    if (!(ms->p_supply_pa > ms->p_return_pa)) {
        snprintf(err, errlen, "model.p_supply: must exceed model.p_return");
        return -1;
    }
    return 0;
}

/* The controller's friction estimate's breakaway and its loops' output limits; the sim's seed. */
static void finalize_controller(struct accum_config *c)
{
    c->ctl.fr.static_up_n = c->ctl.fr.coulomb_up_n * c->comp_static_ratio_up;
    c->ctl.fr.static_down_n = c->ctl.fr.coulomb_down_n * c->comp_static_ratio_down;
    c->ctl.tension.out_min = -c->tension_trim_max_pa;
    c->ctl.tension.out_max = c->tension_trim_max_pa;
    c->ctl.pressure.out_min = -c->spool_max;
    c->ctl.pressure.out_max = c->spool_max;
    c->hal.seed = (uint64_t)c->sim.seed;
}

/* The Modbus signals: each device unit must be one of its quantity's. */
static int finalize_modbus(struct accum_config *c, char *err, size_t errlen)
{
    static const struct quantity *const mbq[MBS_COUNT] = {
        &Q_FORCE, &Q_PRESSURE, &Q_LENGTH, &Q_SPEED, &Q_SPEED, &Q_SPEED, &Q_SPEED};
    for (int i = 0; i < MBS_COUNT; i++) {
        struct hal_modbus_signal_cfg *s = &c->mb.sig[i];
        double u = unit_scale(mbq[i], s->unit);
        if (u == 0.0) {
            if (!s->enabled) {
                s->unit_si = 1.0;
                continue;
            }
            char list[256];
            unit_list(mbq[i], list, sizeof list);
            snprintf(err, errlen, "modbus.%s.unit: '%s' is not a %s unit (accepted: %s)",
                     hal_modbus_signal_name(i), s->unit, mbq[i]->name, list);
            return -1;
        }
        s->unit_si = u;
        if (s->enabled && !(s->min_si < s->max_si)) {
            char kmin[64], kmax[64], vmin[64], vmax[64];
            snprintf(kmin, sizeof kmin, "modbus.%s.min", hal_modbus_signal_name(i));
            snprintf(kmax, sizeof kmax, "modbus.%s.max", hal_modbus_signal_name(i));
            param_format(c, param_find(kmin), vmin, sizeof vmin);
            param_format(c, param_find(kmax), vmax, sizeof vmax);
            snprintf(err, errlen, "%s %s must be below %s %s (the plausible range)", kmin, vmin,
                     kmax, vmax);
            return -1;
        }
        if (s->enabled) {
            struct regmap m;
            char msg[200];
            hal_modbus_regmap(s, &m);
            if (regmap_check(&m, msg, sizeof msg) != 0) {
                snprintf(err, errlen, "modbus.%s: %s", hal_modbus_signal_name(i), msg);
                return -1;
            }
        }
    }
    return 0;
}

/* The heave with its gas spring on, the plant and the controller's coefficients, each
 * checked whole by its own module once everything it reads is derived. */
static int check_models(struct accum_config *c, char *err, size_t errlen)
{
    c->heave.gas.enabled = true;
    {
        char hmsg[256];
        if (heave_params_check(&c->heave, hmsg, sizeof hmsg) != 0) {
            snprintf(err, errlen, "%s", hmsg);
            return -1;
        }
    }
    char msg[256];
    if (plant_params_check(&c->plant, msg, sizeof msg) != 0) {
        snprintf(err, errlen, "%s", msg);
        return -1;
    }
    if (ctl_coef_check(&c->ctl, msg, sizeof msg) != 0) {
        snprintf(err, errlen, "%s", msg);
        return -1;
    }
    return 0;
}

/* The stages in this order, each derivation before the checks that read it; the first check
 * that fails is the one reported. */
int config_finalize(struct accum_config *c, char *err, size_t errlen)
{
    /* The simulated plant's binding steps on the loop's period. */
    c->hal.tick_s = c->loop_period_s;
    if (finalize_plant(c, err, errlen) != 0 || finalize_can(c, err, errlen) != 0 ||
        check_reference_range(c, err, errlen) != 0 ||
        recorder_check(&c->rec, c->loop_period_s, err, errlen) != 0 ||
        check_sim_start(c, err, errlen) != 0)
        return -1;
    /* The controller steps on the loop's period; with pq the valve closes the pressure loop. */
    c->ctl.dt_s = c->loop_period_s;
    c->ctl.pq = c->valve_mode == VALVE_PQ;
    if (finalize_supervisor(c, err, errlen) != 0 || finalize_model(c, err, errlen) != 0)
        return -1;
    finalize_controller(c);
    if (finalize_modbus(c, err, errlen) != 0 || check_models(c, err, errlen) != 0)
        return -1;
    return 0;
}

const char *param_group(const struct param_def *p)
{
    static const char *const sim_prefixes[] = {"plant.", "valve.",  "friction.", "pipe.",
                                               "pump.",  "gas.",    "heave.",    "profile.",
                                               "sim.",   "sensor.", NULL};
    const char *n = p->name;
    if (strncmp(n, "model.", 6) == 0)
        return "model";
    /* the age limits and how the valve is driven serve the daemon too */
    if (strstr(n, ".max_age") || !strcmp(n, "valve.control_mode"))
        return "line";
    for (int i = 0; sim_prefixes[i]; i++)
        if (strncmp(n, sim_prefixes[i], strlen(sim_prefixes[i])) == 0)
            return "sim";
    return "line";
}

void param_range_text(const struct param_def *p, const char *sep, const char *chars, char *buf,
                      size_t len)
{
    if (p->type == PT_ENUM) {
        buf[0] = '\0';
        for (int j = 0; p->enum_names[j]; j++) {
            strncat(buf, j ? sep : "", len - strlen(buf) - 1);
            strncat(buf, p->enum_names[j], len - strlen(buf) - 1);
        }
    } else if (p->type == PT_BOOL) {
        snprintf(buf, len, "on%soff", sep);
    } else if (p->type == PT_STRING) {
        snprintf(buf, len, "text, < %zu %s", p->str_size, chars);
    } else {
        snprintf(buf, len, "%.6g .. %.6g%s%s", p->min, p->max, p->unit[0] ? " " : "", p->unit);
    }
}

void params_print(const struct accum_config *c, FILE *out)
{
    fprintf(out,
            "# for: line = the controller and the daemon on a real line; model = the controller's "
            "model of\n# the plant (set it to the line's); sim = the simulated plant and run only "
            "(accumctl sim)\n");
    fprintf(out, "%-30s %-18s %-28s %-7s %-5s %s\n", "name", "value", "range", "set", "for",
            "help");
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        char val[64], range[64];
        param_format(c, p, val, sizeof val);
        param_range_text(p, "|", "chars", range, sizeof range);
        fprintf(out, "%-30s %-18s %-28s %-7s %-5s %s\n", p->name, val, range,
                (p->flags & PF_LIVE) ? "live" : "restart", param_group(p), p->help);
    }
}
