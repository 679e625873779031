/* hmi.c - see hmi.h. */
#define _GNU_SOURCE
#include "hmi.h"
#include "units.h"
#include "rt.h"

#include <errno.h>
#include <math.h>
#include <modbus/modbus.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "unit_parse.h"

/* The input registers (FC 4), float32 unless said, high word first. The layout is fixed: a
 * new tag goes at the end (hmi_map_tag names and describes each). */
enum {
    IR_STATE = 0,        /* uint16: the supervisor's state (sup_state_name) */
    IR_MODE = 1,         /* uint16: the control mode (ctl_mode_name) */
    IR_FAULTS = 2,       /* uint32: bit f = fault f latched (sup_fault_name) */
    IR_TENSION = 4,      /* lbf */
    IR_PRESSURE = 6,     /* psi */
    IR_P_REF = 8,        /* psi */
    IR_SPOOL = 10,       /* fraction of stroke */
    IR_T_REF = 12,       /* lbf, the set-point */
    IR_TICKS = 14,       /* uint32 */
    IR_OVERRUNS = 16,    /* uint32 */
    IR_LAT_MAX = 18,     /* us */
    IR_VALID = 20,       /* uint16: bit 0 tension valid, bit 1 pressure valid */
    IR_MAP_VERSION = 21, /* uint16: hmi_map_version */
    IR_COUNT = 22
};
_Static_assert(IR_COUNT == HMI_IR_COUNT, "hmi.h's HMI_IR_COUNT is the input map's size");
_Static_assert(IR_MAP_VERSION == HMI_IR_MAP_VERSION, "hmi.h names the version's register");
_Static_assert(HMI_HR_MAX <= HMI_CMD_BASE, "the command tags are past the parameters' room");

/* The mode request's values are the states asked for, as IR_STATE shows them. */
enum { MODE_NONE = 0, MODE_STANDBY = SUP_STANDBY, MODE_RUN = SUP_RUN };

enum {
    EX_FUNCTION = MODBUS_EXCEPTION_ILLEGAL_FUNCTION,
    EX_ADDRESS = MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS,
    EX_VALUE = MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE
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

static void put_u32(uint16_t *w, unsigned long v)
{
    w[0] = (uint16_t)(v >> 16);
    w[1] = (uint16_t)v;
}

static unsigned get_u16(const uint8_t *b)
{
    return (unsigned)b[0] << 8 | b[1];
}

/* A parameter's value as the tag shows it: its display unit, an enumeration's index, a
 * boolean's 0 or 1. */
static double tag_value(const struct accum_config *c, const struct param_def *p)
{
    double v = param_value_si(c, p);
    return p->type == PT_REAL ? v / unit_scale(p->q, p->unit) : v;
}

void hmi_refresh(struct hmi *h)
{
    struct ctl_status s;
    memset(&s, 0, sizeof s);
    ctlsock_status(h->cs, &s);
    const double lbf = LBF, psi = PSI;
    uint16_t *ir = h->ir;
    memset(h->ir, 0, sizeof h->ir);
    ir[IR_STATE] = (uint16_t)(s.state < 0 ? 0 : s.state);
    ir[IR_MODE] = (uint16_t)s.mode;
    put_u32(&ir[IR_FAULTS], s.faults);
    put_f32(&ir[IR_TENSION], s.t_meas_n / lbf);
    put_f32(&ir[IR_PRESSURE], s.p_meas_pa / psi);
    put_f32(&ir[IR_P_REF], s.p_ref_pa / psi);
    put_f32(&ir[IR_SPOOL], s.spool_cmd);
    put_u32(&ir[IR_TICKS], s.ticks);
    put_u32(&ir[IR_OVERRUNS], s.overruns);
    put_f32(&ir[IR_LAT_MAX], s.lat_max_ns * 1e-3);
    ir[IR_VALID] = (uint16_t)((s.t_ok ? 1 : 0) | (s.p_ok ? 2 : 0));
    ir[IR_MAP_VERSION] = h->map_version;
    /* Holding: the live parameters, as the server's configuration has them. */
    int n = 0;
    pthread_mutex_lock(&h->cs->cmd_lock);
    put_f32(&ir[IR_T_REF], h->cs->cfg->ctl.t_ref_n / lbf);
    for (size_t i = 0; i < param_count && n + 2 <= h->hr_count; i++)
        if (tag_param(&param_table[i])) {
            put_f32(&h->hr[n], tag_value(h->cs->cfg, &param_table[i]));
            n += 2;
        }
    pthread_mutex_unlock(&h->cs->cmd_lock);
}

int hmi_init(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
             size_t errlen)
{
    memset(h, 0, sizeof *h);
    h->cs = cs;
    h->writable = cfg->hmi_write;
    h->max_clients = cfg->hmi_max_clients;
    h->idle_s = cfg->hmi_idle_s;
    h->listen_fd = -1;
    for (int i = 0; i < HMI_CLIENTS_MAX; i++)
        h->client[i].fd = -1;
    atomic_init(&h->stop, false);
    atomic_init(&h->requests, 0);
    atomic_init(&h->writes, 0);
    atomic_init(&h->refused, 0);
    atomic_init(&h->clients_refused, 0);
    for (size_t i = 0; i < param_count; i++)
        if (tag_param(&param_table[i]))
            h->hr_count += 2;
    h->map_version = hmi_map_version();
    if (h->hr_count > HMI_HR_MAX) {
        snprintf(err, errlen, "hmi: %d holding registers, more than the %d it has room for",
                 h->hr_count, HMI_HR_MAX);
        return -1;
    }
    if (h->max_clients < 1 || h->max_clients > HMI_CLIENTS_MAX) {
        snprintf(err, errlen, "hmi.max_clients %d is out of range: must be 1 .. %d", h->max_clients,
                 HMI_CLIENTS_MAX);
        return -1;
    }
    hmi_refresh(h);
    return 0;
}

int hmi_adu_length(const uint8_t *buf, size_t have)
{
    if (have >= 4 && get_u16(buf + 2) != 0)
        return -1; /* the protocol id: 0 is Modbus */
    if (have < 6)
        return 0;
    unsigned len = get_u16(buf + 4); /* the unit id and the PDU */
    if (len < 2 || len > HMI_ADU_MAX - 6)
        return -1;
    return (int)(6 + len);
}

/* The shortest decimal that reads back as the same float32: what the panel wrote, no more
 * digits and none fewer (0.1f is "0.1", not "0.100000001", which the range check of a parameter
 * whose maximum is 0.1 would refuse). */
static void fmt_f32(char *buf, size_t len, float f)
{
    for (int prec = 1; prec <= 9; prec++) {
        snprintf(buf, len, "%.*g", prec, (double)f);
        if (strtof(buf, NULL) == f)
            return;
    }
}

static void enum_list(const struct param_def *p, char *buf, size_t len)
{
    buf[0] = '\0';
    for (int k = 0; p->enum_names[k]; k++) {
        size_t n = strlen(buf);
        snprintf(buf + n, len - n, "%s%d %s", k ? ", " : "", k, p->enum_names[k]);
    }
}

/* A tag's write: the value must be exactly one the parameter takes, else nothing is set (a NaN
 * or an index past the end is no choice at all, and must not become choice 0); then the set
 * goes through the command handler, whose checks (range, cross-parameter limits) are the live
 * setter's own. Returns 0 or the Modbus exception. */
static int write_tag(struct hmi *h, const struct param_def *p, float f, char *why, size_t whylen)
{
    double v = f;
    char shown[32], value[48];
    if (v == floor(v) && fabs(v) < 1e15)
        snprintf(shown, sizeof shown, "%.0f", v); /* 4294967296, not 4.2949673e+09 */
    else
        fmt_f32(shown, sizeof shown, f);
    switch (p->type) {
    case PT_ENUM: {
        int count = 0;
        while (p->enum_names[count])
            count++;
        if (!(v >= 0.0 && v < count && v == floor(v))) {
            char list[160];
            enum_list(p, list, sizeof list);
            snprintf(why, whylen, "%s: %s is not one of its choices (%s)", p->name, shown, list);
            return EX_VALUE;
        }
        snprintf(value, sizeof value, "%s", p->enum_names[(int)v]);
        break;
    }
    case PT_BOOL:
        if (!(v == 0.0 || v == 1.0)) {
            snprintf(why, whylen, "%s: %s is not a boolean (0 off, 1 on)", p->name, shown);
            return EX_VALUE;
        }
        snprintf(value, sizeof value, "%s", v == 1.0 ? "on" : "off");
        break;
    case PT_INT:
        if (!(isfinite(v) && v == floor(v))) {
            snprintf(why, whylen, "%s: %s is not a whole number", p->name, shown);
            return EX_VALUE;
        }
        if (v < p->min || v > p->max) {
            snprintf(why, whylen, "%s: %s is out of range: must be %s %.0f (range %.0f .. %.0f)",
                     p->name, shown, v < p->min ? ">=" : "<=", v < p->min ? p->min : p->max, p->min,
                     p->max);
            return EX_VALUE;
        }
        snprintf(value, sizeof value, "%.0f", v);
        break;
    default:
        if (!isfinite(v)) {
            snprintf(why, whylen, "%s: %s is not a finite number", p->name, shown);
            return EX_VALUE;
        }
        fmt_f32(value, sizeof value, f); /* a bare number: the display unit */
        break;
    }
    char line[160], reply[1024];
    snprintf(line, sizeof line, "set %s %s", p->name, value);
    ctlsock_command_from(h->cs, h->source[0] ? h->source : "HMI", line, reply, sizeof reply);
    if (strncmp(reply, "ok", 2) != 0) {
        const char *r = strncmp(reply, "error: ", 7) ? reply : reply + 7;
        snprintf(why, whylen, "%.*s", (int)strcspn(r, "\n"), r);
        return EX_VALUE;
    }
    return 0;
}

static void outside(struct hmi *h, char *why, size_t whylen, bool holding, unsigned a,
                    unsigned count)
{
    char map[64];
    if (holding)
        snprintf(map, sizeof map, "0 .. %d, %d .. %d", h->hr_count - 1, HMI_CMD_BASE,
                 HMI_CMD_BASE + HMI_CMD_COUNT - 1);
    else
        snprintf(map, sizeof map, "0 .. %d", HMI_IR_COUNT - 1);
    const char *bank = holding ? "holding" : "input";
    if (count == 1)
        snprintf(why, whylen, "%s register %u: outside the map (%s)", bank, a, map);
    else
        snprintf(why, whylen, "%s registers %u .. %u: outside the map (%s)", bank, a, a + count - 1,
                 map);
}

/* A command tag's write: the same command as the socket's (the supervisor takes it at the next
 * tick boundary, and logs it). Returns 0 or the Modbus exception. */
static int write_cmd(struct hmi *h, unsigned a, unsigned v, char *why, size_t whylen)
{
    const char *line;
    if (a == HMI_CMD_ACK) {
        if (v != 1) {
            snprintf(why, whylen, "cmd.ack: %u is not 1 (acknowledge), the only value it takes", v);
            return EX_VALUE;
        }
        line = "ack";
    } else {
        if (v != MODE_STANDBY && v != MODE_RUN) {
            snprintf(why, whylen, "cmd.mode: %u is not one of its choices (%d standby, %d run)", v,
                     MODE_STANDBY, MODE_RUN);
            return EX_VALUE;
        }
        line = v == MODE_RUN ? "mode run" : "mode standby";
    }
    char reply[256];
    ctlsock_command_from(h->cs, h->source[0] ? h->source : "HMI", line, reply, sizeof reply);
    if (strncmp(reply, "ok", 2) != 0) {
        const char *r = strncmp(reply, "error: ", 7) ? reply : reply + 7;
        snprintf(why, whylen, "%.*s", (int)strcspn(r, "\n"), r);
        return EX_VALUE;
    }
    /* An acknowledgement is an event, not a state: it reads 0 again (the faults show in
     * IR_FAULTS); the mode request reads what was asked for last. */
    h->cmd[a - HMI_CMD_BASE] = (uint16_t)(a == HMI_CMD_ACK ? 0 : v);
    return 0;
}

static bool in_cmds(unsigned a)
{
    return a >= HMI_CMD_BASE && a < HMI_CMD_BASE + HMI_CMD_COUNT;
}

/* The PDU's answer into r (its length to *rn), or the exception to refuse it with. */
static int serve_pdu(struct hmi *h, const uint8_t *q, size_t n, uint8_t *r, size_t *rn, char *why,
                     size_t whylen)
{
    int fc = q[0];
    switch (fc) {
    case 1: /* coils */
    case 2: /* discrete inputs */
    case 3: /* holding registers */
    case 4: /* input registers */ {
        if (n != 5) {
            snprintf(why, whylen, "FC %d: a request of %zu bytes, not 5", fc, n);
            return EX_VALUE;
        }
        unsigned a = get_u16(q + 1), count = get_u16(q + 3);
        unsigned most = fc <= 2 ? 2000 : 125;
        if (count < 1 || count > most) {
            snprintf(why, whylen, "FC %d: %u items: must be 1 .. %u", fc, count, most);
            return EX_VALUE;
        }
        if (fc <= 2) {
            snprintf(why, whylen, "FC %d: the map has no %s", fc,
                     fc == 1 ? "coils" : "discrete inputs");
            return EX_ADDRESS;
        }
        /* The holding bank is two blocks, the parameters' and the commands': a read is within
         * one of them. */
        const uint16_t *bank = fc == 3 ? h->hr : h->ir;
        unsigned base = 0, size = fc == 3 ? (unsigned)h->hr_count : HMI_IR_COUNT;
        if (fc == 3 && in_cmds(a)) {
            bank = h->cmd;
            base = HMI_CMD_BASE;
            size = HMI_CMD_COUNT;
        }
        if (a + count > base + size) {
            outside(h, why, whylen, fc == 3, a, count);
            return EX_ADDRESS;
        }
        r[0] = (uint8_t)fc;
        r[1] = (uint8_t)(2 * count);
        for (unsigned i = 0; i < count; i++) {
            r[2 + 2 * i] = (uint8_t)(bank[a - base + i] >> 8);
            r[3 + 2 * i] = (uint8_t)bank[a - base + i];
        }
        *rn = 2 + 2 * count;
        return 0;
    }
    case 6:
    case 16: {
        if (!h->writable) {
            snprintf(why, whylen, "FC %d: writes are off (hmi.write)", fc);
            return EX_FUNCTION;
        }
        unsigned a = n >= 3 ? get_u16(q + 1) : 0, count = 1;
        if (fc == 6 && n != 5) {
            snprintf(why, whylen, "FC 6: a request of %zu bytes, not 5", n);
            return EX_VALUE;
        }
        if (fc == 16) {
            count = n >= 6 ? get_u16(q + 3) : 0;
            if (n < 6 || count < 1 || count > 123 || q[5] != 2 * count || n != 6 + (size_t)q[5]) {
                snprintf(why, whylen,
                         "FC 16: %u registers in a request of %zu bytes: must be 1 .. 123, "
                         "2 bytes each",
                         count, n);
                return EX_VALUE;
            }
        }
        if (in_cmds(a)) {
            if (count != 1) {
                snprintf(why, whylen,
                         "FC 16 of %u registers at %u: a command's write is its one register",
                         count, a);
                return EX_ADDRESS;
            }
            int ex = write_cmd(h, a, get_u16(q + (fc == 6 ? 3 : 6)), why, whylen);
            if (ex)
                return ex;
            atomic_fetch_add(&h->writes, 1);
            memcpy(r, q, 5);
            *rn = 5;
            return 0;
        }
        if (a + count > (unsigned)h->hr_count) {
            outside(h, why, whylen, true, a, count);
            return EX_ADDRESS;
        }
        const struct param_def *p = tag_at((int)a);
        if (!p || count != 2) {
            snprintf(why, whylen,
                     "FC %d of %u register%s at %u: a parameter's write is its tag's two "
                     "registers at its address",
                     fc, count, count == 1 ? "" : "s", a);
            return EX_ADDRESS;
        }
        uint32_t u = (uint32_t)get_u16(q + 6) << 16 | get_u16(q + 8);
        float f;
        memcpy(&f, &u, sizeof f);
        int ex = write_tag(h, p, f, why, whylen);
        if (ex)
            return ex;
        atomic_fetch_add(&h->writes, 1);
        hmi_refresh(h); /* a read straight after shows the value set */
        memcpy(r, q, 5);
        *rn = 5;
        return 0;
    }
    default:
        snprintf(why, whylen, "FC %d: not served (FC 3 and 4 read, FC 16 writes, FC 6 a command)",
                 fc);
        return EX_FUNCTION;
    }
}

size_t hmi_request(struct hmi *h, const uint8_t *adu, size_t len, uint8_t *out, char *why,
                   size_t whylen)
{
    why[0] = '\0';
    if (len > HMI_ADU_MAX || hmi_adu_length(adu, len) != (int)len)
        return 0;
    atomic_fetch_add(&h->requests, 1);
    memcpy(out, adu, 7); /* the transaction id, the protocol, the unit id: echoed */
    uint8_t *r = out + 7;
    size_t rn = 0;
    int ex = serve_pdu(h, adu + 7, len - 7, r, &rn, why, whylen);
    if (ex) {
        r[0] = (uint8_t)(adu[7] | 0x80);
        r[1] = (uint8_t)ex;
        rn = 2;
        atomic_fetch_add(&h->refused, 1);
    }
    out[4] = (uint8_t)((rn + 1) >> 8);
    out[5] = (uint8_t)(rn + 1);
    return 7 + rn;
}

/* --- the server ---------------------------------------------------------------------------- */

static double since(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec) * 1e-9;
}

/* A line to stderr for each refusal and each closed connection: a few a second, the rest
 * counted, so a client that sends nothing but bad requests cannot flood the journal. */
static void note(struct hmi *h, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void note(struct hmi *h, const char *fmt, ...)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (since(&h->note_window, &now) >= 1.0) {
        if (h->notes_dropped)
            fprintf(stderr, "accumctl: hmi: %lu more notes not shown\n", h->notes_dropped);
        h->note_window = now;
        h->notes_in_window = 0;
        h->notes_dropped = 0;
    }
    if (h->notes_in_window >= 10) {
        h->notes_dropped++;
        return;
    }
    h->notes_in_window++;
    va_list ap;
    va_start(ap, fmt);
    fputs("accumctl: hmi: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void drop(struct hmi_client *c)
{
    close(c->fd);
    c->fd = -1;
    c->have = 0;
}

static void accept_one(struct hmi *h)
{
    struct sockaddr_storage sa;
    socklen_t salen = sizeof sa;
    int fd = accept4(h->listen_fd, (struct sockaddr *)&sa, &salen, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0)
        return;
    char host[48] = "?", serv[8] = "?";
    getnameinfo((struct sockaddr *)&sa, salen, host, sizeof host, serv, sizeof serv,
                NI_NUMERICHOST | NI_NUMERICSERV);
    struct hmi_client *c = NULL;
    for (int i = 0; i < h->max_clients && !c; i++)
        if (h->client[i].fd < 0)
            c = &h->client[i];
    if (!c) {
        /* Refused at once rather than left waiting: the panel sees its connection closed (the
         * note first, so that it is written by the time the client sees the close). */
        atomic_fetch_add(&h->clients_refused, 1);
        note(h, "refused a connection from %s:%s: %d connected, the most (hmi.max_clients)", host,
             serv, h->max_clients);
        close(fd);
        return;
    }
    int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    c->fd = fd;
    c->have = 0;
    clock_gettime(CLOCK_MONOTONIC, &c->last);
    snprintf(c->peer, sizeof c->peer, "%s:%s", host, serv);
}

/* What the client has sent: each whole request answered, the rest kept for later. */
static void read_client(struct hmi *h, struct hmi_client *c)
{
    ssize_t got = recv(c->fd, c->buf + c->have, sizeof c->buf - c->have, MSG_DONTWAIT);
    if (got == 0 || (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        drop(c);
        return;
    }
    if (got < 0)
        return;
    snprintf(h->source, sizeof h->source, "HMI %s", c->peer);
    c->have += (size_t)got;
    for (;;) {
        int n = hmi_adu_length(c->buf, c->have);
        if (n < 0) {
            note(h, "%s: not a Modbus TCP request (protocol id %u, length %u): closed", c->peer,
                 get_u16(c->buf + 2), c->have >= 6 ? get_u16(c->buf + 4) : 0);
            drop(c);
            return;
        }
        if (n == 0 || c->have < (size_t)n)
            return;
        uint8_t out[HMI_ADU_MAX];
        char why[320];
        size_t rn = hmi_request(h, c->buf, (size_t)n, out, why, sizeof why);
        if (why[0])
            note(h, "%s: refused: %s", c->peer, why);
        /* Never waits: a client that does not read its replies has its connection closed. */
        if (send(c->fd, out, rn, MSG_NOSIGNAL | MSG_DONTWAIT) != (ssize_t)rn) {
            note(h, "%s: does not take its replies: closed", c->peer);
            drop(c);
            return;
        }
        memmove(c->buf, c->buf + n, c->have - (size_t)n);
        c->have -= (size_t)n;
        clock_gettime(CLOCK_MONOTONIC, &c->last);
    }
}

static void *server(void *arg)
{
    struct hmi *h = arg;
    struct timespec next_refresh;
    clock_gettime(CLOCK_MONOTONIC, &next_refresh);
    while (!atomic_load(&h->stop)) {
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        if (since(&next_refresh, &now) >= 0.0) {
            hmi_refresh(h); /* 10 Hz */
            next_refresh = now;
            next_refresh.tv_nsec += 100000000L;
            if (next_refresh.tv_nsec >= 1000000000L) {
                next_refresh.tv_sec++;
                next_refresh.tv_nsec -= 1000000000L;
            }
        }
        struct pollfd pf[1 + HMI_CLIENTS_MAX];
        struct hmi_client *of[1 + HMI_CLIENTS_MAX];
        int np = 0;
        pf[np] = (struct pollfd){h->listen_fd, POLLIN, 0};
        of[np++] = NULL;
        for (int i = 0; i < h->max_clients; i++) {
            struct hmi_client *c = &h->client[i];
            if (c->fd < 0)
                continue;
            if (since(&c->last, &now) >= h->idle_s) {
                note(h, "%s: no whole request in %g s (hmi.idle_timeout): closed", c->peer,
                     h->idle_s);
                drop(c);
                continue;
            }
            pf[np] = (struct pollfd){c->fd, POLLIN, 0};
            of[np++] = c;
        }
        int wait_ms = (int)(since(&now, &next_refresh) * 1e3) + 1;
        if (poll(pf, (nfds_t)np, wait_ms < 1 ? 1 : wait_ms) <= 0)
            continue;
        for (int i = 1; i < np; i++)
            if (pf[i].revents & (POLLIN | POLLHUP | POLLERR))
                read_client(h, of[i]);
        if (pf[0].revents & POLLIN)
            accept_one(h);
    }
    for (int i = 0; i < HMI_CLIENTS_MAX; i++)
        if (h->client[i].fd >= 0)
            drop(&h->client[i]);
    return NULL;
}

static int listen_on(const struct accum_config *cfg, char *err, size_t errlen)
{
    struct addrinfo hints = {.ai_family = AF_UNSPEC,
                             .ai_socktype = SOCK_STREAM,
                             .ai_flags = AI_PASSIVE | AI_NUMERICSERV};
    struct addrinfo *ai = NULL;
    char port[16];
    snprintf(port, sizeof port, "%d", cfg->hmi_port);
    int g = getaddrinfo(cfg->hmi_host[0] ? cfg->hmi_host : NULL, port, &hints, &ai);
    if (g != 0) {
        snprintf(err, errlen, "hmi (hmi.host %s, hmi.port %d): cannot listen on %s:%d: %s",
                 cfg->hmi_host, cfg->hmi_port, cfg->hmi_host, cfg->hmi_port, gai_strerror(g));
        return -1;
    }
    int fd = -1, e = 0;
    for (struct addrinfo *a = ai; a && fd < 0; a = a->ai_next) {
        fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
        if (fd < 0) {
            e = errno;
            continue;
        }
        int one = 1;
        setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || listen(fd, 16) != 0) {
            e = errno;
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(ai);
    if (fd < 0)
        snprintf(err, errlen, "hmi (hmi.host %s, hmi.port %d): cannot listen on %s:%d: %s",
                 cfg->hmi_host, cfg->hmi_port, cfg->hmi_host, cfg->hmi_port, strerror(e));
    return fd;
}

int hmi_start(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
              size_t errlen)
{
    if (hmi_init(h, cfg, cs, err, errlen) != 0)
        return -1;
    h->listen_fd = listen_on(cfg, err, errlen);
    if (h->listen_fd < 0)
        return -1;
    if (rt_thread_create(&h->th, "accum-hmi", server, h) != 0) {
        close(h->listen_fd);
        h->listen_fd = -1;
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
    close(h->listen_fd);
    h->listen_fd = -1;
    h->running = false;
}

/* --- the map ------------------------------------------------------------------------------- */

static void legend_add(char *buf, size_t len, int value, const char *name)
{
    size_t n = strlen(buf);
    snprintf(buf + n, len - n, "%s%d %s", n ? ", " : "", value, name);
}

static const struct {
    int a;
    const char *name, *type, *unit, *desc;
} ir_tags[] = {
    {IR_STATE, "state", "uint16", "", "supervisor state"},
    {IR_MODE, "mode", "uint16", "", "control mode"},
    {IR_FAULTS, "faults", "uint32", "", "latched faults (bit n set: fault n latched)"},
    {IR_TENSION, "tension", "float32", "lbf", "tension, measured"},
    {IR_PRESSURE, "pressure", "float32", "psi", "cylinder pressure, measured"},
    {IR_P_REF, "pressure_ref", "float32", "psi", "pressure reference"},
    {IR_SPOOL, "spool", "float32", "", "spool command, fraction of stroke"},
    {IR_T_REF, "tension_setpoint", "float32", "lbf", "tension set-point"},
    {IR_TICKS, "ticks", "uint32", "", "loop cycles"},
    {IR_OVERRUNS, "overruns", "uint32", "", "loop overruns"},
    {IR_LAT_MAX, "latency_max", "float32", "us", "wake-up latency, max"},
    {IR_VALID, "valid", "uint16", "", "measurements valid (bit n set: measurement n valid)"},
    {IR_MAP_VERSION, "map_version", "uint16", "",
     "the map's version, from its layout (a different number: a different map)"},
};
enum { IR_TAGS = sizeof ir_tags / sizeof ir_tags[0] };

static const struct {
    int a;
    const char *name, *desc;
} cmd_tags[] = {
    {HMI_CMD_ACK, "cmd.ack",
     "acknowledge the latched faults, as accumctl ack does (a fault whose cause is gone clears "
     "at the next tick): write 1, no other value; reads 0"},
    {HMI_CMD_MODE, "cmd.mode",
     "ask for RUN or STANDBY, as accumctl mode does: write the state asked for, as the state "
     "tag shows it (1 or 2, no other value); reads the last one asked for here, 0 before one"},
};
_Static_assert(sizeof cmd_tags / sizeof cmd_tags[0] == HMI_CMD_COUNT, "every command has a tag");

/* desc: the description too (the version's hash leaves it out). */
static bool map_tag(size_t k, struct hmi_tag *t, bool desc)
{
    memset(t, 0, sizeof *t);
    t->unit = "";
    if (k < IR_TAGS) {
        t->bank = "input";
        t->address = ir_tags[k].a;
        t->name = ir_tags[k].name;
        t->type = ir_tags[k].type;
        t->unit = ir_tags[k].unit;
        t->access = "r";
        if (desc && t->address == IR_MAP_VERSION)
            snprintf(t->desc, sizeof t->desc, "%s: %u for this map", ir_tags[k].desc,
                     hmi_map_version());
        else if (desc)
            snprintf(t->desc, sizeof t->desc, "%s", ir_tags[k].desc);
        char *l = t->legend;
        size_t ll = sizeof t->legend;
        switch (t->address) {
        case IR_STATE:
            for (int v = 0; strcmp(sup_state_name(v), "?") != 0; v++)
                legend_add(l, ll, v, sup_state_name(v));
            break;
        case IR_MODE:
            /* every mode the control law has a name for (the enumeration ends unmarked) */
            for (int v = 0; v < 64; v++)
                if (strcmp(ctl_mode_name(v), "?") != 0)
                    legend_add(l, ll, v, ctl_mode_name(v));
            break;
        case IR_FAULTS:
            for (int f = 0; f < SUPF_COUNT; f++)
                legend_add(l, ll, f, sup_fault_name(f));
            break;
        case IR_VALID:
            legend_add(l, ll, 0, "tension");
            legend_add(l, ll, 1, "pressure");
            break;
        }
        return true;
    }
    k -= IR_TAGS;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!tag_param(p) || k-- != 0)
            continue;
        t->bank = "holding";
        t->address = tag_address(p);
        t->name = p->name;
        t->type = "float32";
        t->unit = p->type == PT_REAL || p->type == PT_INT ? p->unit : "";
        t->access = "rw";
        if (desc)
            snprintf(t->desc, sizeof t->desc, "%s", p->help);
        if (p->type == PT_ENUM)
            for (int v = 0; p->enum_names[v]; v++)
                legend_add(t->legend, sizeof t->legend, v, p->enum_names[v]);
        else if (p->type == PT_BOOL)
            snprintf(t->legend, sizeof t->legend, "0 off, 1 on");
        return true;
    }
    if (k >= HMI_CMD_COUNT)
        return false;
    t->bank = "holding";
    t->address = cmd_tags[k].a;
    t->name = cmd_tags[k].name;
    t->type = "uint16";
    t->access = "rw";
    if (desc)
        snprintf(t->desc, sizeof t->desc, "%s", cmd_tags[k].desc);
    if (t->address == HMI_CMD_ACK)
        snprintf(t->legend, sizeof t->legend, "0 none, 1 acknowledge");
    else
        snprintf(t->legend, sizeof t->legend, "%d none, %d standby, %d run", MODE_NONE,
                 MODE_STANDBY, MODE_RUN);
    return true;
}

bool hmi_map_tag(size_t k, struct hmi_tag *t)
{
    return map_tag(k, t, true);
}

static const char *const scale = "1"; /* every tag carries its value in its unit */

static uint32_t fnv1a(uint32_t h, const char *s)
{
    for (; *s; s++) {
        h ^= (uint8_t)*s;
        h *= 16777619u;
    }
    return h;
}

uint16_t hmi_map_version(void)
{
    uint32_t h = 2166136261u;
    struct hmi_tag t;
    for (size_t k = 0; map_tag(k, &t, false); k++) {
        char address[16];
        snprintf(address, sizeof address, "%d", t.address);
        const char *field[] = {t.bank, address, t.name, t.type, t.unit, scale, t.access, t.legend};
        for (size_t f = 0; f < sizeof field / sizeof field[0]; f++) {
            h = fnv1a(h, field[f]);
            h = fnv1a(h, f + 1 < sizeof field / sizeof field[0] ? "\t" : "\n");
        }
    }
    return (uint16_t)((h >> 16) ^ (h & 0xFFFFu));
}

int hmi_map_format(const char *name)
{
    static const char *const names[] = {
        [HMI_MAP_TEXT] = "text", [HMI_MAP_CSV] = "csv", [HMI_MAP_JSON] = "json"};
    for (int i = 0; i < (int)(sizeof names / sizeof names[0]); i++)
        if (!strcmp(name, names[i]))
            return i;
    return -1;
}

/* RFC 4180: a field with a comma, a quote or a line break is quoted, its quotes doubled. */
static void csv_field(FILE *out, const char *s, bool last)
{
    if (strpbrk(s, ",\"\r\n")) {
        fputc('"', out);
        for (; *s; s++) {
            if (*s == '"')
                fputc('"', out);
            fputc(*s, out);
        }
        fputc('"', out);
    } else {
        fputs(s, out);
    }
    fputs(last ? "\r\n" : ",", out);
}

static void json_str(FILE *out, const char *s)
{
    fputc('"', out);
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(out, "\\%c", c);
        else if (c < 0x20)
            fprintf(out, "\\u%04x", c);
        else
            fputc(c, out);
    }
    fputc('"', out);
}

static void print_csv(FILE *out)
{
    fputs("address,register_type,name,data_type,unit,scale,access,description,legend\r\n", out);
    struct hmi_tag t;
    for (size_t k = 0; hmi_map_tag(k, &t); k++) {
        char address[16];
        snprintf(address, sizeof address, "%d", t.address);
        csv_field(out, address, false);
        csv_field(out, t.bank, false);
        csv_field(out, t.name, false);
        csv_field(out, t.type, false);
        csv_field(out, t.unit, false);
        csv_field(out, scale, false);
        csv_field(out, t.access, false);
        csv_field(out, t.desc, false);
        csv_field(out, t.legend, true);
    }
}

static void print_json(const struct accum_config *cfg, FILE *out)
{
    fprintf(out, "{\n  \"map_version\": %u,\n  \"word_order\": \"high word first\",\n",
            hmi_map_version());
    fprintf(out, "  \"writes\": %s,\n  \"tags\": [\n", cfg->hmi_write ? "true" : "false");
    struct hmi_tag t;
    for (size_t k = 0; hmi_map_tag(k, &t); k++) {
        fprintf(out, "%s    {\"address\": %d, \"register_type\": ", k ? ",\n" : "", t.address);
        json_str(out, t.bank);
        fputs(", \"name\": ", out);
        json_str(out, t.name);
        fputs(", \"data_type\": ", out);
        json_str(out, t.type);
        fputs(", \"unit\": ", out);
        json_str(out, t.unit);
        fprintf(out, ", \"scale\": %s, \"access\": ", scale);
        json_str(out, t.access);
        fputs(", \"description\": ", out);
        json_str(out, t.desc);
        fputs(", \"legend\": ", out);
        json_str(out, t.legend);
        fputs("}", out);
    }
    fputs("\n  ]\n}\n", out);
}

static void print_text(const struct accum_config *cfg, FILE *out)
{
    fprintf(out, "HMI tags on Modbus TCP %s:%d (hmi.host, hmi.port), unit id any; writes %s\n",
            cfg->hmi_host, cfg->hmi_port,
            cfg->hmi_write ? "on (hmi.write)"
                           : "refused, exception 1 (ILLEGAL FUNCTION): hmi.write off");
    fprintf(out,
            "up to %d connections at once (hmi.max_clients); one idle %g s is closed "
            "(hmi.idle_timeout)\n",
            cfg->hmi_max_clients, cfg->hmi_idle_s);
    fprintf(out, "outside the map: exception 2 (ILLEGAL DATA ADDRESS); a value the tag does not "
                 "take: exception 3 (ILLEGAL DATA VALUE)\n");
    fprintf(out, "float32 and uint32 are two registers, high word first (mbpoll -B)\n");
    fprintf(out, "map version %u (input register %d)\n", hmi_map_version(), IR_MAP_VERSION);
    struct hmi_tag t;
    const char *section = "";
    for (size_t k = 0; hmi_map_tag(k, &t); k++) {
        const char *now = t.bank[0] == 'i'             ? "input"
                          : !strcmp(t.type, "float32") ? "holding"
                                                       : "command";
        if (strcmp(now, section) != 0) {
            section = now;
            if (now[0] == 'i')
                fprintf(out, "\ninput registers (FC 4)\n  %-7s %-7s %-8s %-18s %s\n", "address",
                        "3xxxx", "type", "name", "tag");
            else if (now[0] == 'h')
                fprintf(out,
                        "\nholding registers (FC 3; FC 16 writes two at a tag's address)\n"
                        "  %-7s %-7s %-8s %-32s %s\n",
                        "address", "4xxxx", "type", "parameter", "unit");
            else
                fprintf(out,
                        "\ncommand tags (holding registers, FC 3; FC 6, or FC 16 of one "
                        "register, writes one)\n  %-7s %-7s %-8s %-32s %s\n",
                        "address", "4xxxx", "type", "command", "what (values)");
        }
        int ref = (now[0] == 'i' ? 30001 : 40001) + t.address;
        if (now[0] == 'i')
            fprintf(out, "  %-7d %-7d %-8s %-18s %s%s%s%s%s\n", t.address, ref, t.type, t.name,
                    t.desc, t.unit[0] ? ", " : "", t.unit, t.legend[0] ? ": " : "", t.legend);
        else if (now[0] == 'h') {
            const struct param_def *p = param_find(t.name);
            fprintf(out, "  %-7d %-7d %-8s %-32s %s\n", t.address, ref, t.type, t.name,
                    t.legend[0]              ? t.legend
                    : t.unit[0]              ? t.unit
                    : p && p->type == PT_INT ? "integer"
                                             : "(none)");
        } else
            fprintf(out, "  %-7d %-7d %-8s %-32s %s (%s)\n", t.address, ref, t.type, t.name, t.desc,
                    t.legend);
    }
}

void hmi_print_map(const struct accum_config *cfg, int format, FILE *out)
{
    if (format == HMI_MAP_CSV)
        print_csv(out);
    else if (format == HMI_MAP_JSON)
        print_json(cfg, out);
    else
        print_text(cfg, out);
}
