/* hmi.c - see hmi.h. */
#define _GNU_SOURCE
#include "hmi.h"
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
_Static_assert(IR_COUNT == HMI_IR_COUNT, "hmi.h's HMI_IR_COUNT is the input map's size");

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
    const double lbf = 4.4482216152605, psi = 6894.757293168;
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
    ctlsock_command(h->cs, line, reply, sizeof reply);
    if (strncmp(reply, "ok", 2) != 0) {
        const char *r = strncmp(reply, "error: ", 7) ? reply : reply + 7;
        snprintf(why, whylen, "%.*s", (int)strcspn(r, "\n"), r);
        return EX_VALUE;
    }
    return 0;
}

static void outside(char *why, size_t whylen, const char *bank, unsigned a, unsigned count,
                    unsigned size)
{
    if (count == 1)
        snprintf(why, whylen, "%s register %u: outside the map (0 .. %u)", bank, a, size - 1);
    else
        snprintf(why, whylen, "%s registers %u .. %u: outside the map (0 .. %u)", bank, a,
                 a + count - 1, size - 1);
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
        const uint16_t *bank = fc == 3 ? h->hr : h->ir;
        unsigned size = fc == 3 ? (unsigned)h->hr_count : HMI_IR_COUNT;
        if (a + count > size) {
            outside(why, whylen, fc == 3 ? "holding" : "input", a, count, size);
            return EX_ADDRESS;
        }
        r[0] = (uint8_t)fc;
        r[1] = (uint8_t)(2 * count);
        for (unsigned i = 0; i < count; i++) {
            r[2 + 2 * i] = (uint8_t)(bank[a + i] >> 8);
            r[3 + 2 * i] = (uint8_t)bank[a + i];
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
        if (a + count > (unsigned)h->hr_count) {
            outside(why, whylen, "holding", a, count, (unsigned)h->hr_count);
            return EX_ADDRESS;
        }
        const struct param_def *p = tag_at((int)a);
        if (!p || count != 2) {
            snprintf(why, whylen,
                     "FC %d of %u register%s at %u: a write is one tag's two registers at its "
                     "address",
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
        snprintf(why, whylen, "FC %d: not served (FC 3 and 4 read, FC 16 writes)", fc);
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

void hmi_print_map(const struct accum_config *cfg, FILE *out)
{
    fprintf(out, "HMI tags on Modbus TCP %s:%d (hmi.host, hmi.port), unit id any; writes %s\n",
            cfg->hmi_host, cfg->hmi_port,
            cfg->hmi_write ? "on (hmi.write)" : "refused (hmi.write off)");
    fprintf(out,
            "up to %d connections at once (hmi.max_clients); one idle %g s is closed "
            "(hmi.idle_timeout)\n",
            cfg->hmi_max_clients, cfg->hmi_idle_s);
    fprintf(out, "outside the map: exception 2 (ILLEGAL DATA ADDRESS); a value the tag does not "
                 "take: exception 3 (ILLEGAL DATA VALUE)\n");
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
