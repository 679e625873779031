/* fuzz_hmi.c - the HMI server's request handling: the input is the byte stream of one Modbus
 * TCP connection, framed as the server frames it (hmi_adu_length; a header it cannot frame
 * ends the stream, as the server closes the connection then) and each whole ADU answered by
 * hmi_request, at most 32 per input, against the command handler of a running configuration
 * with hmi.write on. Invariants:
 *   - every reply is a Modbus TCP ADU that echoes the transaction and unit ids, its length
 *     field right; an exception is 1, 2 or 3 with its reason, a normal reply has none;
 *   - a read answers the registers asked for, all inside the map, as the bank holds them;
 *   - an exception leaves the configuration as it was;
 *   - an accepted write changes its own parameter and no other, to the value written;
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

static void check_reply(const uint8_t *q, size_t qn, const uint8_t *r, size_t rn, const char *why,
                        const struct accum_config *before)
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
        return;
    }
    FUZZ_CHECK(r[7] == fc && why[0] == '\0');
    if (fc == 3 || fc == 4) {
        FUZZ_CHECK(qn == 12);
        unsigned a = u16(q + 8), count = u16(q + 10);
        unsigned size = fc == 3 ? (unsigned)h.hr_count : HMI_IR_COUNT;
        FUZZ_CHECK(count >= 1 && count <= 125 && a + count <= size);
        FUZZ_CHECK(rn == 9 + 2 * count && r[8] == 2 * count);
        const uint16_t *bank = fc == 3 ? h.hr : h.ir;
        for (unsigned i = 0; i < count; i++)
            FUZZ_CHECK(u16(r + 9 + 2 * i) == bank[a + i]);
        FUZZ_CHECK(!memcmp(cs.cfg, before, sizeof *before));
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
        /* Through a decimal and the unit and back: a float's rounding. A value past a limit by
         * no more than the unit's rounding is taken as the limit. */
        double want = (double)f < p->min ? p->min : ((double)f > p->max ? p->max : (double)f);
        FUZZ_CHECK(fabs(now - want) <= fabs((double)f) * 0x1p-22 + 1e-30);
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
    hmi_refresh(&h);
    static struct accum_config before;
    size_t pos = 0;
    for (int k = 0; k < 32 && pos < size; k++) {
        int n = hmi_adu_length(data + pos, size - pos);
        if (n < 0 || n == 0 || (size_t)n > size - pos)
            break; /* closed, or the rest of the stream is a request not yet whole */
        FUZZ_CHECK(n >= 8 && n <= HMI_ADU_MAX);
        before = *cs.cfg;
        uint8_t out[HMI_ADU_MAX];
        char why[320];
        size_t rn = hmi_request(&h, data + pos, (size_t)n, out, why, sizeof why);
        check_reply(data + pos, (size_t)n, out, rn, why, &before);
        pos += (size_t)n;
    }
    check_all_valid(cs.cfg);
    return 0;
}
