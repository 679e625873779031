/* fuzz_hmi.c - the HMI server's request handling: the input is the byte stream of one Modbus
 * TCP connection, framed as the server frames it (hmi_adu_length; a header it cannot frame
 * ends the stream, as the server closes the connection then) and each whole ADU answered by
 * hmi_request, at most 32 per input, against the command handler of a running configuration
 * with hmi.write on, each one first with hmi.write off. Invariants:
 *   - every reply is a Modbus TCP ADU that echoes the transaction and unit ids, its length
 *     field right; an exception is 1, 2 or 3 with its reason, a normal reply has none;
 *   - a read answers the registers asked for, all inside the map, as the bank holds them;
 *   - with hmi.write off, every write (FC 6, FC 16) is exception 1;
 *   - an exception leaves the configuration, the supervisor's requests and what the command
 *     tags read as they were;
 *   - an accepted write changes its own parameter and no other, to the value written; a
 *     command tag's is one register, cmd.ack's 1 (an acknowledgement requested, the tag
 *     reading 0) or cmd.mode's 1 or 2 (standby or run requested, the tag reading it), and
 *     changes no parameter;
 *   - whatever the input, every tag's parameter stays one it takes: an enumeration one of its
 *     choices, a boolean 0 or 1, a number finite and in its range.
 * Each input starts from the same configuration and supervisor. */
#include "fuzz.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <string.h>
#include <unistd.h>

#include "hmi.h"

static struct accum_config base;
static struct supervisor sup;
static struct ctlsock cs;
static struct hmi h;
static bool ready;

/* The loop's side: takes each staged change at once, so that a set does not wait for it. */
static void *loop_thread(void *arg)
{
    (void)arg;
    for (;;) {
        atomic_store(&cs.pending, false);
        usleep(50);
    }
    return NULL;
}

static void setup(void)
{
    char err[256];
    config_defaults(&base);
    base.hmi_write = true;
    FUZZ_CHECK(config_finalize(&base, err, sizeof err) == 0);
    sup_init(&sup, &base.sup, &base.ctl.model);
    FUZZ_CHECK(ctlsock_init(&cs, &base, &sup, NULL, err, sizeof err) == 0);
    FUZZ_CHECK(hmi_init(&h, &base, &cs, err, sizeof err) == 0);
    pthread_t th;
    FUZZ_CHECK(pthread_create(&th, NULL, loop_thread, NULL) == 0);
    pthread_detach(th);
    ready = true;
}

static unsigned u16(const uint8_t *b)
{
    return (unsigned)b[0] << 8 | b[1];
}

static bool tag_param(const struct param_def *p)
{
    return (p->flags & PF_LIVE) && p->type != PT_STRING;
}

/* The tag at holding address a, as the map has them: two registers per live parameter. */
static const struct param_def *tag_at(unsigned a)
{
    unsigned at = 0;
    for (size_t i = 0; i < param_count; i++)
        if (tag_param(&param_table[i])) {
            if (at == a)
                return &param_table[i];
            at += 2;
        }
    return NULL;
}

static double tag_value(const struct accum_config *c, const struct param_def *p)
{
    double v = param_value_si(c, p);
    return p->type == PT_REAL ? v / unit_scale(p->q, p->unit) : v;
}

/* Every tag's parameter is a value it takes. */
static void check_all_valid(const struct accum_config *c)
{
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (!tag_param(p))
            continue;
        double v = tag_value(c, p);
        FUZZ_CHECK(isfinite(v));
        if (p->type == PT_ENUM) {
            int count = 0;
            while (p->enum_names[count])
                count++;
            FUZZ_CHECK(v >= 0 && v < count && v == floor(v));
        } else if (p->type == PT_BOOL) {
            FUZZ_CHECK(v == 0.0 || v == 1.0);
        } else {
            double tol = 1e-9 * (fabs(p->min) > fabs(p->max) ? fabs(p->min) : fabs(p->max));
            FUZZ_CHECK(v >= p->min - tol && v <= p->max + tol);
            if (p->type == PT_INT)
                FUZZ_CHECK(v == floor(v));
        }
    }
}

/* What a request may change besides the configuration. */
struct side {
    bool ack;
    int mode;
    uint16_t cmd[HMI_CMD_COUNT];
};

static void side_now(struct side *s)
{
    s->ack = atomic_load(&sup.req_ack);
    s->mode = atomic_load(&sup.req_mode);
    memcpy(s->cmd, h.cmd, sizeof s->cmd);
}

static void check_side_same(const struct side *before)
{
    struct side now;
    side_now(&now);
    FUZZ_CHECK(now.ack == before->ack && now.mode == before->mode);
    FUZZ_CHECK(!memcmp(now.cmd, before->cmd, sizeof now.cmd));
}

static bool in_cmds(unsigned a)
{
    return a >= HMI_CMD_BASE && a < HMI_CMD_BASE + HMI_CMD_COUNT;
}

static void check_reply(const uint8_t *q, size_t qn, const uint8_t *r, size_t rn, const char *why,
                        const struct accum_config *before, const struct side *side)
{
    FUZZ_CHECK(rn >= 9 && rn <= HMI_ADU_MAX);
    FUZZ_CHECK(r[0] == q[0] && r[1] == q[1]); /* the transaction id */
    FUZZ_CHECK(r[2] == 0 && r[3] == 0);       /* the protocol */
    FUZZ_CHECK(u16(r + 4) == rn - 6);
    FUZZ_CHECK(r[6] == q[6]); /* the unit id */
    int fc = q[7];
    if (r[7] == (fc | 0x80)) {
        FUZZ_CHECK(rn == 9);
        FUZZ_CHECK(r[8] >= 1 && r[8] <= 3);
        FUZZ_CHECK(why[0] != '\0');
        FUZZ_CHECK(!memcmp(cs.cfg, before, sizeof *before));
        check_side_same(side);
        if (!h.writable && (fc == 6 || fc == 16))
            FUZZ_CHECK(r[8] == 1);
        return;
    }
    FUZZ_CHECK(h.writable || (fc != 6 && fc != 16));
    FUZZ_CHECK(r[7] == fc && why[0] == '\0');
    if (fc == 3 || fc == 4) {
        FUZZ_CHECK(qn == 12);
        unsigned a = u16(q + 8), count = u16(q + 10);
        /* the holding bank: the parameters' block, or the commands' */
        const uint16_t *bank = fc == 3 ? h.hr : h.ir;
        unsigned from = 0, size = fc == 3 ? (unsigned)h.hr_count : HMI_IR_COUNT;
        if (fc == 3 && in_cmds(a)) {
            bank = h.cmd;
            from = HMI_CMD_BASE;
            size = HMI_CMD_COUNT;
        }
        FUZZ_CHECK(count >= 1 && count <= 125 && a >= from && a + count <= from + size);
        FUZZ_CHECK(rn == 9 + 2 * count && r[8] == 2 * count);
        for (unsigned i = 0; i < count; i++)
            FUZZ_CHECK(u16(r + 9 + 2 * i) == bank[a - from + i]);
        if (fc == 4 && a <= HMI_IR_MAP_VERSION && a + count > HMI_IR_MAP_VERSION)
            FUZZ_CHECK(u16(r + 9 + 2 * (HMI_IR_MAP_VERSION - a)) == hmi_map_version());
        FUZZ_CHECK(!memcmp(cs.cfg, before, sizeof *before));
        check_side_same(side);
        return;
    }
    if (in_cmds(u16(q + 8))) {
        /* An accepted command: FC 6, or FC 16 of one register. */
        unsigned a = u16(q + 8), v;
        if (fc == 6) {
            FUZZ_CHECK(qn == 12 && rn == 12);
            v = u16(q + 10);
        } else {
            FUZZ_CHECK(fc == 16 && qn == 15 && rn == 12 && u16(q + 10) == 1);
            v = u16(q + 13);
        }
        FUZZ_CHECK(!memcmp(r + 7, q + 7, 5)); /* the echo */
        FUZZ_CHECK(!memcmp(cs.cfg, before, sizeof *before));
        struct side now;
        side_now(&now);
        if (a == HMI_CMD_ACK) {
            FUZZ_CHECK(v == 1 && now.ack && now.mode == side->mode);
            FUZZ_CHECK(now.cmd[0] == 0 && now.cmd[1] == side->cmd[1]);
        } else {
            FUZZ_CHECK((v == SUP_STANDBY || v == SUP_RUN) && now.ack == side->ack);
            FUZZ_CHECK(now.mode == (v == SUP_RUN) && now.cmd[1] == v);
            FUZZ_CHECK(now.cmd[0] == side->cmd[0]);
        }
        return;
    }
    /* An accepted write: FC 16 of one tag's two registers. */
    FUZZ_CHECK(fc == 16 && rn == 12 && qn == 17);
    FUZZ_CHECK(!memcmp(r + 7, q + 7, 5)); /* the address and the count, echoed */
    unsigned a = u16(q + 8);
    const struct param_def *p = tag_at(a);
    FUZZ_CHECK(p && u16(q + 10) == 2);
    uint32_t u = (uint32_t)u16(q + 13) << 16 | u16(q + 15);
    float f;
    memcpy(&f, &u, sizeof f);
    double now = tag_value(cs.cfg, p);
    if (p->type == PT_REAL) {
        /* Through a decimal and the unit and back: a float's rounding. The setter allows for
         * the unit's rounding at a range's end too, and takes a value within 1e-9 of the
         * range's size past it as the end itself (-1e-20 for a minimum of 0 is 0). */
        double tol = 1e-9 * (fabs(p->min) > fabs(p->max) ? fabs(p->min) : fabs(p->max));
        double want = f < p->min ? p->min : f > p->max ? p->max : (double)f;
        FUZZ_CHECK(fabs(want - (double)f) <= tol + fabs((double)f) * 0x1p-22);
        FUZZ_CHECK(fabs(now - want) <= fabs(want) * 0x1p-22 + 1e-30);
    } else
        FUZZ_CHECK(now == (double)f);
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *o = &param_table[i];
        if (o == p)
            continue;
        char was[300], is[300];
        param_format(before, o, was, sizeof was);
        param_format(cs.cfg, o, is, sizeof is);
        FUZZ_CHECK(!strcmp(was, is));
    }
    /* The bank shows it at once. */
    uint32_t shown = (uint32_t)h.hr[a] << 16 | h.hr[a + 1];
    float fs;
    memcpy(&fs, &shown, sizeof fs);
    FUZZ_CHECK(fs == (float)now);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!ready)
        setup();
    *cs.cfg = base;
    sup_init(&sup, &base.sup, &base.ctl.model);
    memset(h.cmd, 0, sizeof h.cmd);
    hmi_refresh(&h);
    static struct accum_config before;
    struct side side;
    size_t pos = 0;
    for (int k = 0; k < 32 && pos < size; k++) {
        int n = hmi_adu_length(data + pos, size - pos);
        if (n < 0 || n == 0 || (size_t)n > size - pos)
            break; /* closed, or the rest of the stream is a request not yet whole */
        FUZZ_CHECK(n >= 8 && n <= HMI_ADU_MAX);
        uint8_t out[HMI_ADU_MAX];
        char why[320];
        for (int writable = 0; writable <= 1; writable++) {
            h.writable = writable;
            before = *cs.cfg;
            side_now(&side);
            size_t rn = hmi_request(&h, data + pos, (size_t)n, out, why, sizeof why);
            check_reply(data + pos, (size_t)n, out, rn, why, &before, &side);
        }
        pos += (size_t)n;
    }
    check_all_valid(cs.cfg);
    return 0;
}
