/* hmi.c - see hmi.h. */
#include "hmi.h"

#include <math.h>
#include <modbus/modbus.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "units.h"

/* The input registers (FC 4), float32 unless said, high word first. */
enum {
    IR_STATE = 0,     /* uint16: 0 INIT, 1 STANDBY, 2 RUN, 3 FAULT */
    IR_MODE = 1,      /* uint16: ctl mode */
    IR_FAULTS = 2,    /* uint32: bit f = fault f latched (sup_fault_name) */
    IR_TENSION = 4,   /* lbf */
    IR_PRESSURE = 6,  /* psi */
    IR_P_REF = 8,     /* psi */
    IR_SPOOL = 10,    /* fraction of stroke */
    IR_T_REF = 12,    /* lbf, the set-point */
    IR_TICKS = 14,    /* uint32 */
    IR_OVERRUNS = 16, /* uint32 */
    IR_LAT_MAX = 18,  /* us */
    IR_VALID = 20,    /* uint16: bit 0 tension valid, bit 1 pressure valid */
    IR_COUNT = 21
};

static bool tag_param(const struct param_def *p)
{
    return (p->flags & PF_LIVE) && p->type != PT_STRING;
}

/* The holding address of parameter p (2 per live parameter, in table order), or -1. */
static int tag_address(const struct param_def *p)
{
    int a = 0;
    for (size_t i = 0; i < param_count; i++) {
        if (&param_table[i] == p)
            return tag_param(p) ? a : -1;
        if (tag_param(&param_table[i]))
            a += 2;
    }
    return -1;
}

static const struct param_def *tag_at(int address)
{
    int a = 0;
    for (size_t i = 0; i < param_count; i++)
        if (tag_param(&param_table[i])) {
            if (a == address)
                return &param_table[i];
            a += 2;
        }
    return NULL;
}

static void put_f32(uint16_t *w, double v)
{
    float f = (float)v;
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    w[0] = (uint16_t)(u >> 16);
    w[1] = (uint16_t)u;
}

static double get_f32(const uint16_t *w)
{
    uint32_t u = ((uint32_t)w[0] << 16) | w[1];
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static void put_u32(uint16_t *w, unsigned long v)
{
    w[0] = (uint16_t)(v >> 16);
    w[1] = (uint16_t)v;
}

/* A parameter's value as the tag shows it: its display unit, an enumeration's index, a
 * boolean's 0 or 1. */
static double tag_value(const struct accum_config *c, const struct param_def *p)
{
    double v = param_value_si(c, p);
    return p->type == PT_REAL ? v / unit_scale(p->q, p->unit) : v;
}

static void refresh(struct hmi *h)
{
    struct ctl_status s;
    memset(&s, 0, sizeof s);
    ctlsock_status(h->cs, &s);
    const double lbf = 4.4482216152605, psi = 6894.757293168;
    uint16_t ir[IR_COUNT];
    memset(ir, 0, sizeof ir);
    ir[IR_STATE] = (uint16_t)(s.state < 0 ? 0 : s.state);
    ir[IR_MODE] = (uint16_t)s.mode;
    put_u32(&ir[IR_FAULTS], s.faults);
    put_f32(&ir[IR_TENSION], s.t_meas_n / lbf);
    put_f32(&ir[IR_PRESSURE], s.p_meas_pa / psi);
    put_f32(&ir[IR_P_REF], s.p_ref_pa / psi);
    put_f32(&ir[IR_SPOOL], s.spool_cmd);
    pthread_mutex_lock(&h->cs->cmd_lock);
    put_f32(&ir[IR_T_REF], h->cs->cfg->ctl.t_ref_n / lbf);
    pthread_mutex_unlock(&h->cs->cmd_lock);
    put_u32(&ir[IR_TICKS], s.ticks);
    put_u32(&ir[IR_OVERRUNS], s.overruns);
    put_f32(&ir[IR_LAT_MAX], s.lat_max_ns * 1e-3);
    ir[IR_VALID] = (uint16_t)((s.t_ok ? 1 : 0) | (s.p_ok ? 2 : 0));
    /* Holding: the live parameters, as the server's configuration has them. */
    static uint16_t hr[MB_SLAVE_REGS];
    int n = 0;
    pthread_mutex_lock(&h->cs->cmd_lock);
    for (size_t i = 0; i < param_count && n + 2 <= MB_SLAVE_REGS; i++)
        if (tag_param(&param_table[i])) {
            put_f32(&hr[n], tag_value(h->cs->cfg, &param_table[i]));
            n += 2;
        }
    pthread_mutex_unlock(&h->cs->cmd_lock);
    /* mb_slave_set writes both banks at an address; the input bank first, then the holding
     * bank's words over the same addresses would clash, so the input tags live at 0.. in the
     * input bank and the parameters at 0.. in the holding bank: set each bank on its own. */
    modbus_mapping_t *m = h->sl.map;
    pthread_mutex_lock(&h->sl.lock);
    memcpy(m->tab_input_registers, ir, sizeof ir);
    memcpy(m->tab_registers, hr, (size_t)n * sizeof hr[0]);
    pthread_mutex_unlock(&h->sl.lock);
}

static int on_write(void *user, int address, const uint16_t *w, int n)
{
    struct hmi *h = user;
    if (!h->writable) {
        atomic_fetch_add(&h->refused, 1);
        return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
    }
    const struct param_def *p = tag_at(address);
    if (!p || n != 2) {
        atomic_fetch_add(&h->refused, 1);
        return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS; /* a tag is two registers at its start */
    }
    double v = get_f32(w);
    char line[160], reply[1024];
    if (p->type == PT_ENUM) {
        int k = (int)lround(v), count = 0;
        while (p->enum_names[count])
            count++;
        if (!(k >= 0 && k < count)) {
            atomic_fetch_add(&h->refused, 1);
            return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        }
        snprintf(line, sizeof line, "set %s %s", p->name, p->enum_names[k]);
    } else if (p->type == PT_BOOL) {
        snprintf(line, sizeof line, "set %s %s", p->name, v != 0.0 ? "on" : "off");
    } else if (p->type == PT_INT) {
        snprintf(line, sizeof line, "set %s %ld", p->name, lround(v));
    } else {
        snprintf(line, sizeof line, "set %s %.7g", p->name,
                 v); /* a bare number: the display unit */
    }
    ctlsock_command(h->cs, line, reply, sizeof reply);
    if (strncmp(reply, "ok", 2) != 0) {
        atomic_fetch_add(&h->refused, 1);
        return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    }
    atomic_fetch_add(&h->writes, 1);
    return 0;
}

static void *refresher(void *arg)
{
    struct hmi *h = arg;
    while (!atomic_load(&h->stop)) {
        refresh(h);
        struct timespec ts = {0, 100000000L}; /* 10 Hz */
        nanosleep(&ts, NULL);
    }
    return NULL;
}

int hmi_start(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
              size_t errlen)
{
    memset(h, 0, sizeof *h);
    h->cs = cs;
    h->writable = cfg->hmi_write;
    atomic_init(&h->stop, false);
    atomic_init(&h->writes, 0);
    atomic_init(&h->refused, 0);
    h->sl.tcp = 1;
    snprintf(h->sl.host, sizeof h->sl.host, "%s", cfg->hmi_host);
    h->sl.port = cfg->hmi_port;
    h->sl.on_write = on_write;
    h->sl.write_user = h;
    char e[256];
    if (mb_slave_start(&h->sl, e, sizeof e) != 0) {
        snprintf(err, errlen, "hmi (hmi.host %s, hmi.port %d): %s", cfg->hmi_host, cfg->hmi_port,
                 e);
        return -1;
    }
    refresh(h);
    if (pthread_create(&h->th, NULL, refresher, h) != 0) {
        mb_slave_stop(&h->sl);
        snprintf(err, errlen, "hmi: cannot start its thread");
        return -1;
    }
    h->running = true;
    return 0;
}

void hmi_stop(struct hmi *h)
{
    if (!h->running)
        return;
    atomic_store(&h->stop, true);
    pthread_join(h->th, NULL);
    mb_slave_stop(&h->sl);
    h->running = false;
}

void hmi_print_map(const struct accum_config *cfg, FILE *out)
{
    fprintf(out, "HMI tags on Modbus TCP %s:%d (hmi.host, hmi.port), unit id any; writes %s\n",
            cfg->hmi_host, cfg->hmi_port,
            cfg->hmi_write ? "on (hmi.write)" : "refused (hmi.write off)");
    fprintf(out, "float32 and uint32 are two registers, high word first (mbpoll -B)\n\n");
    fprintf(out, "input registers (FC 4)\n  %-7s %-7s %-8s %s\n", "address", "3xxxx", "type",
            "tag");
    static const struct {
        int a;
        const char *type, *what;
    } ir[] = {
        {IR_STATE, "uint16", "supervisor state: 0 INIT, 1 STANDBY, 2 RUN, 3 FAULT"},
        {IR_MODE, "uint16", "control mode (0 off, 3 cascade, 4 pressure-only, ...)"},
        {IR_FAULTS, "uint32", "latched faults, bit n: see below"},
        {IR_TENSION, "float32", "tension, measured, lbf"},
        {IR_PRESSURE, "float32", "cylinder pressure, measured, psi"},
        {IR_P_REF, "float32", "pressure reference, psi"},
        {IR_SPOOL, "float32", "spool command, fraction of stroke"},
        {IR_T_REF, "float32", "tension set-point, lbf"},
        {IR_TICKS, "uint32", "loop cycles"},
        {IR_OVERRUNS, "uint32", "loop overruns"},
        {IR_LAT_MAX, "float32", "wake-up latency, max, us"},
        {IR_VALID, "uint16", "bit 0 tension valid, bit 1 pressure valid"},
    };
    for (size_t i = 0; i < sizeof ir / sizeof ir[0]; i++)
        fprintf(out, "  %-7d %-7d %-8s %s\n", ir[i].a, 30001 + ir[i].a, ir[i].type, ir[i].what);
    fprintf(out, "  fault bits:");
    for (int f = 0; f < SUPF_COUNT; f++)
        fprintf(out, " %d %s%s", f, sup_fault_name(f), f + 1 < SUPF_COUNT ? "," : "\n");
    fprintf(out, "\nholding registers (FC 3; FC 16 writes two at a tag's address)\n");
    fprintf(out, "  %-7s %-7s %-8s %-32s %s\n", "address", "4xxxx", "type", "parameter", "unit");
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!tag_param(p))
            continue;
        int a = tag_address(p);
        char unit[64];
        if (p->type == PT_REAL)
            snprintf(unit, sizeof unit, "%s", p->unit[0] ? p->unit : "(none)");
        else if (p->type == PT_ENUM) {
            unit[0] = '\0';
            for (int k = 0; p->enum_names[k]; k++) {
                size_t n = strlen(unit);
                snprintf(unit + n, sizeof unit - n, "%s%d %s", k ? ", " : "", k, p->enum_names[k]);
            }
        } else
            snprintf(unit, sizeof unit, "%s", p->type == PT_BOOL ? "0 off, 1 on" : "integer");
        fprintf(out, "  %-7d %-7d %-8s %-32s %s\n", a, 40001 + a, "float32", p->name, unit);
    }
}
