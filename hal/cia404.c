/* cia404.c - see cia404.h. */
#include "cia404.h"
#include "co_util.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

uint32_t c404_map_entry(uint16_t index, uint8_t sub, uint8_t bits)
{
    return ((uint32_t)index << 16) | ((uint32_t)sub << 8) | bits;
}

void co_sync_counter(struct co_frame *f, uint8_t counter)
{
    frame(f, CO_SYNC, 1);
    f->data[0] = counter;
}

int co_sync_of(const struct co_frame *f, uint8_t *counter)
{
    if (f->id != CO_SYNC || f->len > 1)
        return -1;
    if (f->len == 0)
        return 0;
    *counter = f->data[0];
    return 1;
}

/* The host's float is IEEE 754 single on every target this builds for; only the byte order is
 * the wire's business. */
void co_put_real32(uint8_t *p, float v)
{
    uint32_t b;
    memcpy(&b, &v, sizeof b);
    put32(p, b);
}

float co_get_real32(const uint8_t *p)
{
    uint32_t b = get32(p);
    float v;
    memcpy(&v, &b, sizeof v);
    return v;
}

int co_sync_producer_init(struct co_sync_producer *p, uint8_t overflow, char *err, size_t errlen)
{
    memset(p, 0, sizeof *p);
    if (overflow == 1 || overflow > 240) {
        snprintf(err, errlen,
                 "SYNC counter overflow %u: 0 (no counter) or 2..240 (CiA 301 0x1019; 1 and "
                 "241..255 are reserved)",
                 (unsigned)overflow);
        return -1;
    }
    p->overflow = overflow;
    return 0;
}

void co_sync_produce(struct co_sync_producer *p, uint64_t now_ns, struct co_frame *f)
{
    p->last.seq++;
    p->last.t_ns = now_ns;
    if (p->overflow) {
        /* 1..overflow, then 1 again */
        p->last.counter = (uint8_t)(p->last.counter >= p->overflow ? 1 : p->last.counter + 1);
        co_sync_counter(f, p->last.counter);
    } else {
        p->last.counter = 0;
        co_sync(f);
    }
}

/* --- master --- */

static const char *const fault_names[] = {"ok",
                                          "SDO answer timed out",
                                          "SDO aborted by the sensor",
                                          "sensor heartbeat lost",
                                          "sensor left OPERATIONAL (heartbeat state)",
                                          "EMCY from the sensor",
                                          "CAN bus error"};

const char *c404_fault_name(int fault)
{
    return fault >= 0 && fault <= C404_BUS ? fault_names[fault] : "?";
}

uint8_t c404_tpdo_len(const struct c404_master_cfg *cfg)
{
    /* the 32-bit PV, then the 8-bit AI status when it is mapped */
    return cfg->map_status ? 5 : 4;
}

struct c404_master_cfg c404_master_defaults(uint8_t node)
{
    return (struct c404_master_cfg){.node = node,
                                    .pv_type = C404_PV_REAL32,
                                    .channel = 1,
                                    .decimal_digits = 0,
                                    .map_status = true,
                                    .producer_hb_ms = 50,
                                    .hb_timeout_ms = 400,
                                    .step_timeout_s = 0.3,
                                    .sync_overflow = 0,
                                    .stale_syncs = 2,
                                    .scale = 1.0,
                                    .offset = 0.0};
}

int c404_cfg_check(const struct c404_master_cfg *c, char *err, size_t errlen)
{
    if (c->node < 1 || c->node > 127)
        snprintf(err, errlen, "CAN sensor node %u: a CANopen node id is 1..127", (unsigned)c->node);
    else if (c->pv_type != C404_PV_REAL32 && c->pv_type != C404_PV_INT32)
        snprintf(err, errlen,
                 "CAN sensor node %u: PV type %u unknown (0 REAL32 0x6130, 1 INT32 "
                 "0x9130)",
                 (unsigned)c->node, (unsigned)c->pv_type);
    else if (c->channel < 1 || c->channel > 254)
        snprintf(err, errlen, "CAN sensor node %u: channel %u: a sub-index 1..254",
                 (unsigned)c->node, (unsigned)c->channel);
    else if (c->decimal_digits > 9)
        snprintf(err, errlen,
                 "CAN sensor node %u: decimal digits %u: at most 9 (an INTEGER32 has 10 digits)",
                 (unsigned)c->node, (unsigned)c->decimal_digits);
    else if (c->producer_hb_ms < 1)
        snprintf(err, errlen,
                 "CAN sensor node %u: heartbeat 0 ms: at least 1 ms (0 would turn "
                 "its heartbeat off, and its loss could not be seen)",
                 (unsigned)c->node);
    else if (c->hb_timeout_ms < 2u * c->producer_hb_ms)
        snprintf(err, errlen,
                 "CAN sensor node %u: heartbeat timeout %u ms must be at least twice its "
                 "heartbeat %u ms (one late beat is not a loss)",
                 (unsigned)c->node, (unsigned)c->hb_timeout_ms, (unsigned)c->producer_hb_ms);
    else if (!(c->step_timeout_s > 0.0 && c->step_timeout_s <= 60.0))
        snprintf(err, errlen, "CAN sensor node %u: SDO step timeout %g s: 0 < t <= 60 s",
                 (unsigned)c->node, c->step_timeout_s);
    else if (c->sync_overflow == 1 || c->sync_overflow > 240)
        snprintf(err, errlen,
                 "CAN sensor node %u: SYNC counter overflow %u: 0 (no counter) or 2..240",
                 (unsigned)c->node, (unsigned)c->sync_overflow);
    else if (c->stale_syncs < 1 || c->stale_syncs > 1000)
        snprintf(err, errlen,
                 "CAN sensor node %u: stale after %u unanswered SYNCs: 1..1000 (0 would call a "
                 "sample stale while its SYNC is still in flight)",
                 (unsigned)c->node, (unsigned)c->stale_syncs);
    else if (!isfinite(c->scale) || c->scale == 0.0 || !isfinite(c->offset))
        snprintf(err, errlen, "CAN sensor node %u: scale %g and offset %g: finite, scale not 0",
                 (unsigned)c->node, c->scale, c->offset);
    else
        return 0;
    return -1;
}

static void plan_add(struct c404_master *m, uint16_t index, uint8_t sub, uint32_t value, int size)
{
    int k = m->n_plan++;
    m->plan[k].index = index;
    m->plan[k].sub = sub;
    m->plan[k].value = value;
    m->plan[k].size = (uint8_t)size;
}

void c404_master_init(struct c404_master *m, const struct c404_master_cfg *cfg, uint64_t now)
{
    memset(m, 0, sizeof *m);
    m->cfg = *cfg;
    m->phase = C404_RESET;
    m->step_t_ns = now;
    const uint8_t ch = cfg->channel;
    const uint32_t cobid = CO_TPDO1 + cfg->node;
    /* The device's own settings first, then the PDO remapped as CiA 301 has it: not valid,
     * synchronous on every SYNC, the mapping emptied, filled, counted, valid again; the
     * heartbeat last, so that its supervision starts with the running device. */
    if (cfg->pv_type == C404_PV_INT32)
        plan_add(m, C404_IDX_AI_DECIMALS, ch, cfg->decimal_digits, 1);
    if (cfg->sync_overflow)
        plan_add(m, C404_IDX_SYNC_OVERFLOW, 0, cfg->sync_overflow, 1);
    plan_add(m, C404_IDX_TPDO1_COMM, 1, C404_COBID_INVALID | cobid, 4);
    plan_add(m, C404_IDX_TPDO1_COMM, 2, 1, 1);
    plan_add(m, C404_IDX_TPDO1_MAP, 0, 0, 1);
    uint16_t pv = cfg->pv_type == C404_PV_INT32 ? C404_IDX_AI_PV_INT32 : C404_IDX_AI_PV_REAL32;
    plan_add(m, C404_IDX_TPDO1_MAP, 1, c404_map_entry(pv, ch, 32), 4);
    if (cfg->map_status)
        plan_add(m, C404_IDX_TPDO1_MAP, 2, c404_map_entry(C404_IDX_AI_STATUS, ch, 8), 4);
    plan_add(m, C404_IDX_TPDO1_MAP, 0, cfg->map_status ? 2 : 1, 1);
    plan_add(m, C404_IDX_TPDO1_COMM, 1, cobid, 4);
    plan_add(m, C404_IDX_HB_PRODUCER, 0, cfg->producer_hb_ms, 2);
    m->tpdo_len = c404_tpdo_len(cfg);
}

static void go_fault(struct c404_master *m, int fault)
{
    if (m->phase == C404_FAULT)
        return;
    m->phase = C404_FAULT;
    m->fault = fault;
}

void c404_master_bus_fault(struct c404_master *m)
{
    go_fault(m, C404_BUS);
}

/* The TPDO's PV in SI. */
static double decode_pv(const struct c404_master *m, uint32_t raw)
{
    double pv;
    if (m->cfg.pv_type == C404_PV_INT32) {
        static const double p10[10] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9};
        pv = (double)(int32_t)raw / p10[m->cfg.decimal_digits];
    } else {
        uint8_t b[4];
        put32(b, raw);
        pv = (double)co_get_real32(b);
    }
    return pv * m->cfg.scale + m->cfg.offset;
}

/* What this step's frames brought: the SDO answer's verdict and object, and the TPDO1 to take
 * (the last of the batch answers the last SYNC). */
struct c404_rx {
    bool sdo_ok, sdo_abort;
    uint16_t sdo_index;
    uint8_t sdo_sub;
    const struct co_frame *tpdo;
};

/* One received frame: the sensor's heartbeat, an EMCY, its TPDO1 or an SDO answer. */
static void master_frame(struct c404_master *m, uint64_t now, const struct co_frame *f,
                         struct c404_rx *s)
{
    const uint8_t node = m->cfg.node;
    m->frames_rx++;
    uint8_t hb, reg;
    uint16_t code, ix = 0;
    uint8_t sb = 0;
    uint32_t ab = 0;
    int r;
    if (co_heartbeat_of(f, node, &hb) == 0) {
        m->hb_rx_ns = now;
        m->hb_state = hb;
        /* Running, it beats OPERATIONAL; a boot-up means it reset (its PDO set-up is
         * gone), pre-operational or stopped that it sends no PDO. The first beats after our
         * start may still be the pre-operational ones it sent before the start reached it
         * (one in flight, or queued behind a slow bus): those are taken until its first
         * OPERATIONAL beat, for at most the heartbeat timeout. */
        if (m->phase == C404_RUN) {
            bool early = !m->beat_running && hb == HB_PREOP &&
                         (double)(now - m->run_t_ns) * 1e-6 <= m->cfg.hb_timeout_ms;
            if (hb == HB_OPERATIONAL)
                m->beat_running = true;
            else if (!early)
                go_fault(m, C404_NOT_OPERATIONAL);
        }
    } else if (co_emcy_of(f, node, &code, &reg) == 0) {
        m->emcy_count++;
        if (code != 0x0000) {
            m->emcy_code = code;
            go_fault(m, C404_EMCY);
        }
    } else if (f->id == (uint32_t)(CO_TPDO1 + node)) {
        if (f->len != m->tpdo_len)
            m->tpdo_malformed++;
        else if (m->phase == C404_RUN)
            s->tpdo = f; /* the last of the batch answers the last SYNC */
    } else if ((r = co_sdo_answer(f, node, &ix, &sb, &ab)) >= 0) {
        s->sdo_index = ix;
        s->sdo_sub = sb;
        if (r == 0)
            s->sdo_ok = true;
        else {
            s->sdo_abort = true;
            m->abort_code = ab;
            m->abort_index = ix;
            m->abort_sub = sb;
        }
    }
}

/* The TPDO1 taken as the sample of the SYNC it answers. */
static void take_tpdo(struct c404_master *m, const struct co_sync_info *sync,
                      const struct co_frame *tpdo)
{
    m->tpdo_rx++;
    /* A synchronous TPDO answers a SYNC; one before any SYNC has no time to stamp. */
    if (!sync || sync->seq == 0 || sync->seq <= m->run_sync_seq) {
        m->tpdo_unsynced++;
        return;
    }
    uint32_t raw = get32(tpdo->data);
    m->raw = raw;
    m->value = decode_pv(m, raw);
    m->ai_status = m->cfg.map_status ? tpdo->data[4] : 0;
    m->bad = !isfinite(m->value) || (m->ai_status & C404_AI_STATUS_BAD);
    m->sample_seq = sync->seq;
    m->sample_t_ns = sync->t_ns;
    m->sample_counter = sync->counter;
    m->have = true;
}

/* Download k of the plan. */
static void send_plan(const struct c404_master *m, int k, struct txq *q)
{
    struct co_frame *f;
    if ((f = emit(q)))
        co_sdo_download(f, m->cfg.node, m->plan[k].index, m->plan[k].sub, m->plan[k].value,
                        m->plan[k].size);
}

/* The bring-up's downloads, one at a time: even steps send a request, odd ones wait for its
 * answer; all confirmed, the sensor is started and the run begins. */
static void master_sdo(struct c404_master *m, uint64_t now, const struct co_sync_info *sync,
                       const struct c404_rx *s, struct txq *q)
{
    struct co_frame *f;
    if (s->sdo_abort) {
        go_fault(m, C404_SDO_ABORT);
        return;
    }
    int k = m->step / 2;
    if ((m->step & 1) && s->sdo_ok && s->sdo_index == m->plan[k].index &&
        s->sdo_sub == m->plan[k].sub) {
        m->step++;
        m->step_t_ns = now;
        m->retries = 0;
        k++;
    }
    if (k >= m->n_plan) {
        if ((f = emit(q)))
            co_nmt(f, NMT_START, m->cfg.node);
        m->phase = C404_RUN;
        m->run_t_ns = now;
        m->beat_running = false;
        /* The start counts as a beat: a sensor that never beats faults after the
         * timeout, one that does is watched from its first beat. */
        m->hb_rx_ns = now;
        m->run_sync_seq = sync ? sync->seq : 0;
        return;
    }
    if (!(m->step & 1)) {
        send_plan(m, k, q);
        m->step++;
        m->step_t_ns = now;
    } else if ((double)(now - m->step_t_ns) * 1e-9 > m->cfg.step_timeout_s) {
        /* A request can be lost (a sensor still booting): resend it a few times. */
        if (m->retries < 3) {
            m->retries++;
            m->step--;
            send_plan(m, k, q);
            m->step++;
            m->step_t_ns = now;
        } else {
            go_fault(m, C404_SDO_TIMEOUT);
        }
    }
}

/* Staleness: each SYNC sent after the sample's (or after the start, before any sample) is one
 * the sensor has not answered yet. The SYNC sent on the last tick is answered by now on time,
 * so a fresh sample has lag 0. The count is the master's own, not the wire's 1-byte counter, so
 * a sensor silent for a whole counter cycle does not look fresh again. */
static void judge_staleness(struct c404_master *m, const struct co_sync_info *sync)
{
    uint64_t ref = m->have ? m->sample_seq : m->run_sync_seq;
    m->lag_syncs = sync->seq > ref ? sync->seq - ref : 0;
    m->stale = m->lag_syncs > m->cfg.stale_syncs;
}

int c404_master_step(struct c404_master *m, uint64_t now, const struct co_sync_info *sync,
                     const struct co_frame *rx, int n_rx, struct co_frame *tx, int max_tx)
{
    struct txq q = {.tx = tx, .n = 0, .max = max_tx};
    struct c404_rx s = {0};
    struct co_frame *f;
    for (int i = 0; i < n_rx; i++)
        master_frame(m, now, &rx[i], &s);
    if (s.tpdo)
        take_tpdo(m, sync, s.tpdo);
    if (m->phase == C404_RUN && (double)(now - m->hb_rx_ns) * 1e-6 > m->cfg.hb_timeout_ms)
        go_fault(m, C404_HEARTBEAT_LOST);
    switch (m->phase) {
    case C404_RESET:
        if ((f = emit(&q)))
            co_nmt(f, NMT_PREOP, m->cfg.node);
        m->phase = C404_SDO;
        m->step = 0;
        m->step_t_ns = now;
        master_sdo(m, now, sync, &s, &q); /* the first request on this same tick */
        break;
    case C404_SDO:
        master_sdo(m, now, sync, &s, &q);
        break;
    default:
        break;
    }
    if (m->phase == C404_RUN && sync)
        judge_staleness(m, sync);
    m->frames_tx += (unsigned long)q.n;
    return q.n;
}

void c404_reason(const struct c404_master *m, char *buf, size_t len)
{
    const unsigned node = m->cfg.node;
    if (m->phase == C404_FAULT) {
        switch (m->fault) {
        case C404_SDO_ABORT:
            snprintf(buf, len, "node %u: SDO download to 0x%04X:%u aborted: %s (0x%08X)", node,
                     (unsigned)m->abort_index, (unsigned)m->abort_sub,
                     co_sdo_abort_name(m->abort_code), (unsigned)m->abort_code);
            return;
        case C404_SDO_TIMEOUT: {
            int k = m->step / 2 < m->n_plan ? m->step / 2 : m->n_plan - 1;
            snprintf(buf, len,
                     "node %u: SDO download to 0x%04X:%u unanswered after %d resends "
                     "of %.0f ms each",
                     node, (unsigned)m->plan[k].index, (unsigned)m->plan[k].sub, m->retries,
                     m->cfg.step_timeout_s * 1e3);
            return;
        }
        case C404_HEARTBEAT_LOST:
            snprintf(buf, len, "node %u: sensor heartbeat lost: none for more than %u ms", node,
                     (unsigned)m->cfg.hb_timeout_ms);
            return;
        case C404_NOT_OPERATIONAL:
            snprintf(buf, len, "node %u: sensor left OPERATIONAL: heartbeat state 0x%02X", node,
                     (unsigned)m->hb_state);
            return;
        case C404_EMCY:
            snprintf(buf, len, "node %u: EMCY 0x%04X: %s", node, (unsigned)m->emcy_code,
                     co_emcy_name(m->emcy_code));
            return;
        default:
            snprintf(buf, len, "node %u: %s", node, c404_fault_name(m->fault));
            return;
        }
    }
    if (m->phase != C404_RUN)
        snprintf(buf, len, "node %u: bring-up, SDO step %d of %d", node, m->step / 2 + 1,
                 m->n_plan);
    else if (m->stale)
        snprintf(buf, len, "node %u: stale: %llu SYNCs unanswered since %s (limit %u)", node,
                 (unsigned long long)m->lag_syncs, m->have ? "its last TPDO's" : "the start",
                 (unsigned)m->cfg.stale_syncs);
    else if (!m->have)
        snprintf(buf, len, "node %u: no TPDO yet", node);
    else if (m->bad)
        snprintf(buf, len, "node %u: value flagged bad (AI status 0x%02X, value %g)", node,
                 (unsigned)m->ai_status, m->value);
    else
        snprintf(buf, len, "ok");
}

/* --- the measuring device --- */

static void device_comm_defaults(struct c404_device *d)
{
    d->tpdo_cobid = CO_TPDO1 + d->node;
    d->tpdo_type = 254;
    d->n_map = 1;
    memset(d->map, 0, sizeof d->map);
    d->map[0] = c404_map_entry(C404_IDX_AI_PV_INT32, 1, 32);
    d->producer_hb_ms = 0;
    d->sync_overflow = 0;
    d->syncs = 0;
}

void c404_device_init(struct c404_device *d, uint8_t node)
{
    memset(d, 0, sizeof *d);
    d->node = node;
    d->nmt = HB_BOOT;
    d->channels = 1;
    device_comm_defaults(d);
}

/* A mapping entry this device can take: the PV (either type) or the status of a channel it has,
 * at their own lengths. */
static bool mappable(const struct c404_device *d, uint32_t e)
{
    uint16_t ix = (uint16_t)(e >> 16);
    uint8_t sub = (uint8_t)(e >> 8), bits = (uint8_t)e;
    if (sub < 1 || sub > d->channels)
        return false;
    if (ix == C404_IDX_AI_PV_REAL32 || ix == C404_IDX_AI_PV_INT32)
        return bits == 32;
    return ix == C404_IDX_AI_STATUS && bits == 8;
}

static uint32_t device_write(struct c404_device *d, uint16_t index, uint8_t sub, uint32_t val,
                             int size)
{
    const bool valid = !(d->tpdo_cobid & C404_COBID_INVALID);
    switch (index) {
    case C404_IDX_TPDO1_COMM:
        if (sub == 1) {
            if (size != 4)
                return 0x06070010;
            /* The COB-ID changes only while the PDO is not valid. */
            if (valid && !(val & C404_COBID_INVALID) && (val & 0x7FF) != (d->tpdo_cobid & 0x7FF))
                return 0x06090030;
            if ((val & 0x7FF) < 0x181 || (val & 0x7FF) > 0x57F || (val & 0x20000000))
                return 0x06090030; /* a TPDO's range, 11-bit */
            d->tpdo_cobid = val & (C404_COBID_INVALID | 0x7FF);
            return 0;
        }
        if (sub == 2) {
            if (size != 1)
                return 0x06070010;
            if (val > 240 && val < 254)
                return 0x06090030;
            d->tpdo_type = (uint8_t)val;
            return 0;
        }
        return 0x06090011;
    case C404_IDX_TPDO1_MAP:
        if (sub > 4)
            return 0x06090011;
        if (valid)
            return 0x08000022; /* the mapping changes only while the PDO is not valid */
        if (sub == 0) {
            if (size != 1)
                return 0x06070010;
            if (val > 4)
                return 0x06090031;
            unsigned bits = 0;
            for (unsigned k = 0; k < val; k++) {
                if (!mappable(d, d->map[k]))
                    return 0x06040041;
                bits += d->map[k] & 0xFF;
            }
            if (bits > 64)
                return 0x06040042;
            d->n_map = (uint8_t)val;
            return 0;
        }
        if (size != 4)
            return 0x06070010;
        if (d->n_map != 0)
            return 0x08000022; /* entries change only with sub-index 0 at 0 */
        if (!mappable(d, val))
            return 0x06040041;
        d->map[sub - 1] = val;
        return 0;
    case C404_IDX_HB_PRODUCER:
        if (sub != 0)
            return 0x06090011;
        if (size != 2)
            return 0x06070010;
        d->producer_hb_ms = (uint16_t)val;
        d->hb_tx_ns = 0;
        return 0;
    case C404_IDX_SYNC_OVERFLOW:
        if (sub != 0)
            return 0x06090011;
        if (size != 1)
            return 0x06070010;
        if (val == 1 || val > 240)
            return 0x06090030;
        d->sync_overflow = (uint8_t)val;
        return 0;
    case C404_IDX_AI_DECIMALS:
        if (sub < 1 || sub > d->channels)
            return 0x06090011;
        if (size != 1)
            return 0x06070010;
        if (val > 9)
            return 0x06090031;
        d->decimal_digits = (uint8_t)val;
        return 0;
    case C404_IDX_AI_PV_REAL32:
    case C404_IDX_AI_PV_INT32:
    case C404_IDX_AI_STATUS:
        return 0x06010002; /* measured values are read only */
    }
    return 0x06020000;
}

/* The PV as INTEGER32 in 10^-decimal_digits device units, saturated. */
static int32_t pv_int32(const struct c404_device *d)
{
    double r = nearbyint(d->pv * pow(10.0, d->decimal_digits));
    if (!(r == r))
        return 0;
    return r > 2147483647.0 ? INT32_MAX : (r < -2147483648.0 ? INT32_MIN : (int32_t)r);
}

static void build_tpdo(const struct c404_device *d, struct co_frame *t)
{
    frame(t, d->tpdo_cobid & 0x7FF, 0);
    unsigned pos = 0;
    for (unsigned k = 0; k < d->n_map; k++) {
        uint16_t ix = (uint16_t)(d->map[k] >> 16);
        if (ix == C404_IDX_AI_PV_REAL32)
            co_put_real32(&t->data[pos], (float)d->pv);
        else if (ix == C404_IDX_AI_PV_INT32)
            put32(&t->data[pos], (uint32_t)pv_int32(d));
        else
            t->data[pos] = d->ai_status;
        pos += (d->map[k] & 0xFF) / 8;
    }
    t->len = (uint8_t)pos;
}

int c404_device_step(struct c404_device *d, uint64_t now, const struct co_frame *rx, int n_rx,
                     struct co_frame *tx, int max_tx)
{
    int n = 0;
    if (!d->booted) {
        if (n < max_tx)
            co_heartbeat(&tx[n++], d->node, HB_BOOT);
        d->booted = true;
        d->nmt = HB_PREOP;
        d->hb_tx_ns = now;
    }
    for (int i = 0; i < n_rx; i++) {
        uint16_t index;
        uint8_t sub;
        uint32_t val;
        int size;
        const struct co_frame *f = &rx[i];
        uint8_t counter = 0;
        int s;
        if (f->id == CO_NMT && f->len == 2 && (f->data[1] == d->node || f->data[1] == 0)) {
            switch (f->data[0]) {
            case NMT_START:
                d->nmt = HB_OPERATIONAL;
                break;
            case NMT_STOP:
                d->nmt = HB_STOPPED;
                break;
            case NMT_PREOP:
                d->nmt = HB_PREOP;
                break;
            case NMT_RESET_NODE:
            case NMT_RESET_COMM: {
                /* Either way the communication settings go back to their defaults and it
                 * boots again; the measured values stay the simulator's. */
                double pv = d->pv;
                uint8_t st = d->ai_status, ch = d->channels;
                c404_device_init(d, d->node);
                d->pv = pv;
                d->ai_status = st;
                d->channels = ch;
                if (n < max_tx)
                    co_heartbeat(&tx[n++], d->node, HB_BOOT);
                d->booted = true;
                d->nmt = HB_PREOP;
                d->hb_tx_ns = now;
                break;
            }
            }
        } else if (d->nmt != HB_STOPPED &&
                   co_sdo_download_of(f, d->node, &index, &sub, &val, &size) == 0) {
            uint32_t abort = size ? device_write(d, index, sub, val, size) : 0x05040001;
            if (n < max_tx)
                co_sdo_reply(&tx[n++], d->node, index, sub, abort);
        } else if ((s = co_sync_of(f, &counter)) >= 0) {
            d->syncs++;
            d->last_sync_counter = s ? counter : 0;
            /* Transmission type n: the value sampled at every n-th SYNC, sent right after it. */
            bool due = d->tpdo_type >= 1 && d->tpdo_type <= 240 && d->syncs % d->tpdo_type == 0;
            if (d->answer_every > 1 && d->syncs % d->answer_every != 0)
                due = false;
            if (due && d->nmt == HB_OPERATIONAL && !(d->tpdo_cobid & C404_COBID_INVALID) &&
                d->n_map > 0 && !d->stop_tpdo && n < max_tx) {
                build_tpdo(d, &tx[n++]);
                d->tpdo_sent++;
            }
        }
    }
    if (d->producer_hb_ms && !d->stop_heartbeat &&
        (double)(now - d->hb_tx_ns) * 1e-6 >= d->producer_hb_ms && n < max_tx) {
        co_heartbeat(&tx[n++], d->node, d->nmt);
        d->hb_tx_ns = now;
    }
    return n;
}
