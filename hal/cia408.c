/* cia408.c - see cia408.h. */
#include "cia408.h"
#include "co_util.h"
#include "units.h"

#include <math.h>
#include <string.h>

static const char *const state_names[] = {"INIT",           "DISABLED",       "HOLD",
                                          "ACTIVE",         "FAULT_DISABLED", "FAULT_HOLD",
                                          "FAULT_REACTION", "UNKNOWN"};

const char *d408_state_name(int s)
{
    return s >= 0 && s <= D408_UNKNOWN ? state_names[s] : "UNKNOWN";
}

/* Status word bits 0-3: INIT 1000, DISABLED 1001, HOLD 1011, ACTIVE 1111, FAULT_DISABLED 0001,
 * FAULT_HOLD 0011, FAULT_REACTION 0111. */
int d408_state_of(uint16_t sw)
{
    switch (sw & 0xF) {
    case 0x8:
        return D408_INIT;
    case 0x9:
        return D408_DISABLED;
    case 0xB:
        return D408_HOLD;
    case 0xF:
        return D408_ACTIVE;
    case 0x1:
        return D408_FAULT_DISABLED;
    case 0x3:
        return D408_FAULT_HOLD;
    case 0x7:
        return D408_FAULT_REACTION;
    }
    return D408_UNKNOWN;
}

uint16_t d408_status_bits(int s)
{
    static const uint16_t bits[] = {0x8, 0x9, 0xB, 0xF, 0x1, 0x3, 0x7, 0x0};
    return s >= 0 && s <= D408_UNKNOWN ? bits[s] : 0;
}

void co_nmt(struct co_frame *f, uint8_t cs, uint8_t node)
{
    frame(f, CO_NMT, 2);
    f->data[0] = cs;
    f->data[1] = node;
}

void co_sync(struct co_frame *f)
{
    frame(f, CO_SYNC, 0);
}

void co_sdo_download(struct co_frame *f, uint8_t node, uint16_t index, uint8_t sub, uint32_t value,
                     int size)
{
    frame(f, CO_SDO_RX + node, 8);
    /* ccs 1, expedited, size indicated: 0x2F one byte, 0x2B two, 0x23 four */
    f->data[0] = size == 1 ? 0x2F : (size == 2 ? 0x2B : 0x23);
    put16(&f->data[1], index);
    f->data[3] = sub;
    for (int i = 0; i < 4; i++)
        f->data[4 + i] = (uint8_t)(value >> (8 * i));
}

int co_sdo_download_of(const struct co_frame *f, uint8_t node, uint16_t *index, uint8_t *sub,
                       uint32_t *value, int *size)
{
    if (f->id != (uint32_t)(CO_SDO_RX + node) || f->len != 8)
        return -1;
    uint8_t cmd = f->data[0];
    *size = cmd == 0x2F ? 1 : (cmd == 0x2B ? 2 : (cmd == 0x23 ? 4 : 0));
    *index = get16(&f->data[1]);
    *sub = f->data[3];
    uint32_t v = get32(&f->data[4]);
    *value = *size == 1 ? v & 0xFF : (*size == 2 ? v & 0xFFFF : v);
    return 0;
}

void co_sdo_reply(struct co_frame *f, uint8_t node, uint16_t index, uint8_t sub, uint32_t abort)
{
    frame(f, CO_SDO_TX + node, 8);
    f->data[0] = abort ? 0x80 : 0x60;
    put16(&f->data[1], index);
    f->data[3] = sub;
    for (int k = 0; k < 4; k++)
        f->data[4 + k] = (uint8_t)(abort >> (8 * k));
}

int co_sdo_answer(const struct co_frame *f, uint8_t node, uint16_t *index, uint8_t *sub,
                  uint32_t *abort)
{
    if (f->id != (uint32_t)(CO_SDO_TX + node) || f->len != 8)
        return -1;
    *index = get16(&f->data[1]);
    *sub = f->data[3];
    if (f->data[0] == 0x60)
        return 0;
    if (f->data[0] == 0x80) {
        *abort = get32(&f->data[4]);
        return 1;
    }
    return -1;
}

const char *co_sdo_abort_name(uint32_t code)
{
    switch (code) {
    case 0x05030000:
        return "toggle bit not alternated";
    case 0x05040000:
        return "SDO protocol timed out";
    case 0x05040001:
        return "command specifier not valid or unknown";
    case 0x06010000:
        return "unsupported access to an object";
    case 0x06010002:
        return "attempt to write a read only object";
    case 0x06020000:
        return "object does not exist in the object dictionary";
    case 0x06040041:
        return "object cannot be mapped to the PDO";
    case 0x06040042:
        return "the number and length of the objects to be mapped would exceed the PDO length";
    case 0x06060000:
        return "access failed due to a hardware error";
    case 0x06070010:
        return "data type does not match, length of service parameter does not match";
    case 0x06090011:
        return "sub-index does not exist";
    case 0x06090030:
        return "invalid value for parameter";
    case 0x06090031:
        return "value of parameter written too high";
    case 0x06090032:
        return "value of parameter written too low";
    case 0x08000000:
        return "general error";
    case 0x08000020:
        return "data cannot be transferred or stored to the application";
    case 0x08000022:
        return "data cannot be transferred because of the present device state";
    }
    return "unknown abort code";
}

void co_rpdo1(struct co_frame *f, uint8_t node, uint16_t control_word, int16_t setpoint)
{
    frame(f, CO_RPDO1 + node, CO_RPDO1_LEN);
    put16(&f->data[0], control_word);
    put16(&f->data[2], (uint16_t)setpoint);
}

int co_tpdo1(const struct co_frame *f, uint8_t node, uint16_t *status_word, int16_t *actual)
{
    if (f->id != (uint32_t)(CO_TPDO1 + node) || f->len != CO_TPDO1_LEN)
        return -1;
    *status_word = get16(&f->data[0]);
    *actual = (int16_t)get16(&f->data[2]);
    return 0;
}

void co_rpdo1_pq(struct co_frame *f, uint8_t node, uint16_t control_word, int16_t spool,
                 int16_t pressure)
{
    frame(f, CO_RPDO1 + node, CO_RPDO1_PQ_LEN);
    put16(&f->data[0], control_word);
    put16(&f->data[2], (uint16_t)spool);
    put16(&f->data[4], (uint16_t)pressure);
}

int co_tpdo1_pq(const struct co_frame *f, uint8_t node, uint16_t *status_word, int16_t *spool,
                int16_t *pressure)
{
    if (f->id != (uint32_t)(CO_TPDO1 + node) || f->len != CO_TPDO1_PQ_LEN)
        return -1;
    *status_word = get16(&f->data[0]);
    *spool = (int16_t)get16(&f->data[2]);
    *pressure = (int16_t)get16(&f->data[4]);
    return 0;
}

void co_heartbeat(struct co_frame *f, uint8_t node, uint8_t state)
{
    frame(f, CO_HB + node, 1);
    f->data[0] = state;
}

int co_heartbeat_of(const struct co_frame *f, uint8_t node, uint8_t *state)
{
    if (f->id != (uint32_t)(CO_HB + node) || f->len != 1)
        return -1;
    *state = f->data[0];
    return 0;
}

void co_emcy(struct co_frame *f, uint8_t node, uint16_t code, uint8_t reg)
{
    frame(f, CO_EMCY + node, 8);
    put16(&f->data[0], code);
    f->data[2] = reg;
}

int co_emcy_of(const struct co_frame *f, uint8_t node, uint16_t *code, uint8_t *reg)
{
    /* CiA 301 has 8 bytes; a shorter EMCY that still carries its error code is a fault report
     * all the same, not a frame to drop. */
    if (f->id != (uint32_t)(CO_EMCY + node) || f->len < 2 || f->len > 8)
        return -1;
    *code = get16(&f->data[0]);
    *reg = f->len >= 3 ? f->data[2] : 0;
    return 0;
}

const char *co_emcy_name(uint16_t code)
{
    switch (code & 0xFF00) {
    case 0x0000:
        return "error reset or no error";
    case 0x1000:
        return "generic error";
    case 0x2300:
        return "output current";
    case 0x3100:
        return "mains voltage";
    case 0x3200:
        return "voltage inside the device";
    case 0x4200:
        return "device temperature";
    case 0x5000:
        return "device hardware";
    case 0x6100:
        return "internal software";
    case 0x8100:
        return code == 0x8130 ? "life guard or heartbeat error" : "communication";
    case 0x8200:
        return "protocol error";
    case 0xFF00:
        return "device specific";
    }
    return "unknown error code";
}

int16_t d408_spool_to_raw(double spool)
{
    double r = nearbyint(spool * 16384.0);
    r = r < -16384.0 ? -16384.0 : (r > 16384.0 ? 16384.0 : r);
    return (int16_t)r;
}

double d408_raw_to_spool(int16_t raw)
{
    return (double)raw / 16384.0;
}

/* --- master --- */

static const char *const fault_names[] = {"ok",
                                          "SDO answer timed out",
                                          "SDO aborted by the valve",
                                          "enable step timed out",
                                          "valve heartbeat lost",
                                          "EMCY from the valve",
                                          "valve in a fault state",
                                          "CAN bus error",
                                          "valve left OPERATIONAL (heartbeat state)"};

const char *c408_fault_name(int fault)
{
    return fault >= 0 && fault <= C408_NOT_OPERATIONAL ? fault_names[fault] : "?";
}

int16_t d408_pressure_to_raw(double p_pa, double range_pa)
{
    if (!isfinite(p_pa) || !(range_pa > 0.0))
        return 0;
    double r = nearbyint(p_pa / range_pa * 16384.0);
    return (int16_t)(r > 32767.0 ? 32767.0 : (r < -32768.0 ? -32768.0 : r));
}

double d408_raw_to_pressure(int16_t raw, double range_pa)
{
    return (double)raw / 16384.0 * range_pa;
}

struct c408_master_cfg c408_master_defaults(uint8_t node)
{
    return (struct c408_master_cfg){.node = node,
                                    .own_node = 1,
                                    .producer_hb_ms = 50,
                                    .own_hb_ms = 50,
                                    .consumer_hb_ms = 600,
                                    .valve_hb_timeout_ms = 400,
                                    .control_mode = 1,
                                    .p_range_pa = 5000.0 * PSI,
                                    .step_timeout_s = 0.3,
                                    .sync = true,
                                    .sync_every = 1};
}

void c408_master_init(struct c408_master *m, const struct c408_master_cfg *cfg, uint64_t now)
{
    memset(m, 0, sizeof *m);
    m->cfg = *cfg;
    m->phase = C408_RESET;
    m->step_t_ns = now;
    m->hb_tx_ns = now;
    m->valve_state = D408_UNKNOWN;
}

static void plan_sdo(struct c408_master *m)
{
    /* The bring-up's downloads: device mode 1 (set-points from the bus), the control mode, the
     * valve's heartbeat, its consumption of ours; in p/Q the PDOs remapped to carry the
     * pressure, each the CiA 301 way: the PDO made not valid, its mapping count 0, the entries,
     * the count, the PDO valid again. */
    const struct c408_master_cfg *cfg = &m->cfg;
    const uint8_t n = cfg->node;
    struct c408_sdo *q = m->sdo;
    *q++ = (struct c408_sdo){0x6042, 0, 1, 1};
    *q++ = (struct c408_sdo){0x6043, 0, 1, cfg->control_mode};
    *q++ = (struct c408_sdo){0x1017, 0, 2, cfg->producer_hb_ms};
    *q++ = (struct c408_sdo){0x1016, 1, 4, ((uint32_t)cfg->own_node << 16) | cfg->consumer_hb_ms};
    if (cfg->control_mode == D408_MODE_PQ) {
        const uint32_t rmap[3] = {D408_MAP_CONTROL_WORD, D408_MAP_SPL_SETPOINT,
                                  D408_MAP_PRS_SETPOINT};
        const uint32_t tmap[3] = {D408_MAP_STATUS_WORD, D408_MAP_SPL_ACTUAL, D408_MAP_PRS_ACTUAL};
        for (int pdo = 0; pdo < 2; pdo++) {
            uint16_t comm = pdo ? 0x1800 : 0x1400, map = pdo ? 0x1A00 : 0x1600;
            uint32_t cob = (uint32_t)(pdo ? CO_TPDO1 : CO_RPDO1) + n;
            const uint32_t *e = pdo ? tmap : rmap;
            *q++ = (struct c408_sdo){comm, 1, 4, 0x80000000u | cob};
            *q++ = (struct c408_sdo){map, 0, 1, 0};
            for (int k = 0; k < 3; k++)
                *q++ = (struct c408_sdo){map, (uint8_t)(k + 1), 4, e[k]};
            *q++ = (struct c408_sdo){map, 0, 1, 3};
            *q++ = (struct c408_sdo){comm, 1, 4, cob};
        }
    }
    m->n_sdo = (int)(q - m->sdo);
}

static void go_fault(struct c408_master *m, int fault)
{
    if (m->phase == C408_FAULT)
        return;
    m->phase = C408_FAULT;
    m->fault = fault;
}

static bool timed_out(const struct c408_master *m, uint64_t now)
{
    return (double)(now - m->step_t_ns) * 1e-9 > m->cfg.step_timeout_s;
}

/* The master's RPDO1 in the valve's control mode: the spool set-point, or in p/Q the flow limit
 * with the pressure set-point. */
static void rpdo(const struct c408_master *m, struct co_frame *f, uint16_t cw, double spool)
{
    if (m->cfg.control_mode == D408_MODE_PQ)
        co_rpdo1_pq(f, m->cfg.node, cw, d408_spool_to_raw(spool),
                    d408_pressure_to_raw(m->p_setpoint_pa, m->cfg.p_range_pa));
    else
        co_rpdo1(f, m->cfg.node, cw, d408_spool_to_raw(spool));
}

/* What this step's frames said of the SDO request in flight: confirmed or aborted, and the
 * object the (last) answer named. */
struct sdo_rx {
    bool ok, abort;
    uint16_t index;
    uint8_t sub;
};

/* One received frame: the valve's heartbeat, an EMCY, its TPDO1 or an SDO answer. */
static void master_frame(struct c408_master *m, uint64_t now, const struct co_frame *f,
                         struct sdo_rx *s)
{
    const uint8_t node = m->cfg.node;
    m->frames_rx++;
    uint8_t hb;
    uint16_t code, sw;
    uint8_t reg;
    int16_t act, prs = 0;
    uint32_t ab = 0;
    int r;
    if (co_heartbeat_of(f, node, &hb) == 0) {
        m->hb_rx_ns = now;
        m->hb_seen = true;
        m->hb_state = hb;
        /* Running, the valve beats OPERATIONAL; anything else (a boot-up: it reset;
         * pre-operational, stopped, or no NMT state at all) means it does not take the
         * set-points. */
        if (m->phase == C408_RUN && hb != HB_OPERATIONAL)
            go_fault(m, C408_NOT_OPERATIONAL);
    } else if (co_emcy_of(f, node, &code, &reg) == 0) {
        m->emcy_count++;
        if (code != 0x0000) {
            m->emcy_code = code;
            go_fault(m, C408_EMCY);
        }
    } else if (m->cfg.control_mode != D408_MODE_PQ && co_tpdo1(f, node, &sw, &act) == 0) {
        m->status_word = sw;
        m->valve_state = d408_state_of(sw);
        m->actual_raw = act;
        m->actual_t_ns = now;
    } else if (m->cfg.control_mode == D408_MODE_PQ &&
               (co_tpdo1_pq(f, node, &sw, &act, &prs) == 0 ||
                (m->phase < C408_START && co_tpdo1(f, node, &sw, &act) == 0))) {
        /* (before the remap is through the valve still sends its default TPDO) */
        m->status_word = sw;
        m->valve_state = d408_state_of(sw);
        m->actual_raw = act;
        if (f->len == CO_TPDO1_PQ_LEN)
            m->p_actual_raw = prs;
        m->actual_t_ns = now;
    } else if ((r = co_sdo_answer(f, node, &s->index, &s->sub, &ab)) >= 0) {
        if (r == 0)
            s->ok = true;
        else {
            s->abort = true;
            m->abort_code = ab;
        }
    }
}

/* The valve's heartbeat once it has been started, and its state while running. */
static void master_supervise(struct c408_master *m, uint64_t now)
{
    /* (Monitoring starts at the first heartbeat, as CiA 301 has it; before it, the enable
     * steps' timeout covers a valve that never answers.) */
    if (m->phase >= C408_START && m->phase != C408_FAULT && m->hb_seen &&
        (double)(now - m->hb_rx_ns) * 1e-6 > m->cfg.valve_hb_timeout_ms)
        go_fault(m, C408_HEARTBEAT_LOST);
    if (m->phase == C408_RUN &&
        (m->valve_state == D408_FAULT_DISABLED || m->valve_state == D408_FAULT_HOLD ||
         m->valve_state == D408_FAULT_REACTION))
        go_fault(m, C408_DEVICE_FAULT);
}

/* The start: the downloads planned, the valve to pre-operational for them. */
static void master_reset(struct c408_master *m, uint64_t now, struct txq *q)
{
    struct co_frame *f;
    plan_sdo(m);
    if ((f = emit(q)))
        co_nmt(f, NMT_PREOP, m->cfg.node);
    m->phase = C408_SDO;
    m->step = 0;
    m->step_t_ns = now;
}

/* The bring-up's downloads, one at a time: even steps send a request, odd ones wait for its
 * answer; all confirmed, the valve is started. */
static void master_sdo(struct c408_master *m, uint64_t now, const struct sdo_rx *s, struct txq *q)
{
    const uint8_t node = m->cfg.node;
    const int n_steps = 2 * m->n_sdo;
    struct co_frame *f;
    if (s->abort) {
        go_fault(m, C408_SDO_ABORT);
        return;
    }
    if (s->ok && m->step < n_steps && (m->step & 1) && s->index == m->sdo[m->step / 2].index &&
        s->sub == m->sdo[m->step / 2].sub) {
        m->step++; /* confirmed: on to the next object */
        m->step_t_ns = now;
        m->retries = 0;
    }
    if (m->step >= n_steps) {
        if ((f = emit(q)))
            co_nmt(f, NMT_START, node);
        m->phase = C408_ENABLE;
        m->step = 0;
        m->step_t_ns = now;
        return;
    }
    if (!(m->step & 1)) {
        const struct c408_sdo *d = &m->sdo[m->step / 2];
        if ((f = emit(q)))
            co_sdo_download(f, node, d->index, d->sub, d->value, d->size);
        m->step++; /* sent: wait for the answer */
        m->step_t_ns = now;
    } else if (timed_out(m, now)) {
        /* A request can be lost (a valve still booting, a busy bus): resend it a few
         * times before calling it a fault. */
        if (m->retries < 3) {
            m->retries++;
            m->step--;
        } else {
            go_fault(m, C408_SDO_TIMEOUT);
        }
    }
}

/* Running: the set-point goes with the SYNC, once a SYNC period: a synchronous RPDO takes
 * effect at the next SYNC, so more between two would only load the bus. */
static void master_run(struct c408_master *m, struct txq *q)
{
    struct co_frame *f;
    const uint32_t every = m->cfg.sync_every > 1 ? m->cfg.sync_every : 1;
    if (m->sync_phase == 0) {
        if (m->cfg.sync && (f = emit(q)))
            co_sync(f);
        if ((f = emit(q)))
            rpdo(m, f, CW_D | CW_H | CW_M, m->setpoint);
    }
    if (++m->sync_phase >= every)
        m->sync_phase = 0;
}

/* The enable steps: DISABLED, HOLD, ACTIVE, each control word sent until the valve's TPDO1
 * reports its state; on ACTIVE the run begins on this same tick. */
static void master_enable(struct c408_master *m, uint64_t now, struct txq *q)
{
    static const uint16_t cw[3] = {CW_D, CW_D | CW_H, CW_D | CW_H | CW_M};
    static const int want[3] = {D408_DISABLED, D408_HOLD, D408_ACTIVE};
    struct co_frame *f;
    if (m->valve_state == want[m->step] && m->actual_t_ns > m->step_t_ns) {
        m->step++;
        m->step_t_ns = now;
        if (m->step == 3) {
            m->phase = C408_RUN;
            master_run(m, q);
            return;
        }
    } else if (timed_out(m, now)) {
        go_fault(m, C408_ENABLE_TIMEOUT);
        return;
    }
    if ((f = emit(q)))
        rpdo(m, f, cw[m->step], 0.0);
}

int c408_master_step(struct c408_master *m, uint64_t now, const struct co_frame *rx, int n_rx,
                     struct co_frame *tx, int max_tx)
{
    struct txq q = {.tx = tx, .n = 0, .max = max_tx};
    struct sdo_rx s = {0};
    struct co_frame *f;
    for (int i = 0; i < n_rx; i++)
        master_frame(m, now, &rx[i], &s);
    master_supervise(m, now);
    switch (m->phase) {
    case C408_RESET:
        master_reset(m, now, &q);
        master_sdo(m, now, &s, &q); /* the first request on this same tick */
        break;
    case C408_SDO:
        master_sdo(m, now, &s, &q);
        break;
    case C408_ENABLE:
        master_enable(m, now, &q);
        break;
    case C408_RUN:
        master_run(m, &q);
        break;
    case C408_FAULT:
        /* Report and keep the valve disabled (spool to its fail-safe position); what the plant
         * does about it is the supervisor's decision. */
        if ((f = emit(&q)))
            rpdo(m, f, CW_D, 0.0);
        break;
    default:
        break;
    }
    /* Our own heartbeat, which the valve consumes. */
    if ((double)(now - m->hb_tx_ns) * 1e-6 >= m->cfg.own_hb_ms && (f = emit(&q))) {
        co_heartbeat(f, m->cfg.own_node, HB_OPERATIONAL);
        m->hb_tx_ns = now;
    }
    m->frames_tx += (unsigned long)q.n;
    return q.n;
}

/* --- the valve amplifier --- */

void c408_valve_init(struct c408_valve *v, uint8_t node)
{
    memset(v, 0, sizeof *v);
    v->node = node;
    v->nmt = HB_BOOT;
    v->state = D408_INIT;
    v->p_range_pa = 5000.0 * PSI;
    /* The default PDOs: control word and spool set-point in, status word and spool out. */
    v->rpdo_valid = v->tpdo_valid = true;
    v->rpdo_n = v->tpdo_n = 2;
    v->rpdo_map[0] = D408_MAP_CONTROL_WORD;
    v->rpdo_map[1] = D408_MAP_SPL_SETPOINT;
    v->tpdo_map[0] = D408_MAP_STATUS_WORD;
    v->tpdo_map[1] = D408_MAP_SPL_ACTUAL;
}

/* An SDO download to a PDO's communication (0x1400/0x1800 sub 1) or mapping (0x1600/0x1A00)
 * object, the CiA 301 way: the COB-ID only this node's default, with bit 31 for not valid; the
 * mapping written only while the PDO is not valid, entries only while the count is 0, and only
 * the objects this valve maps; a count only up to the entries written and 8 bytes. Returns the
 * abort code, 0 if done. */
static uint32_t pdo_sdo(struct c408_valve *v, bool tx_pdo, bool comm, uint8_t sub, uint32_t val,
                        int size)
{
    bool *valid = tx_pdo ? &v->tpdo_valid : &v->rpdo_valid;
    uint8_t *n = tx_pdo ? &v->tpdo_n : &v->rpdo_n;
    uint32_t *map = tx_pdo ? v->tpdo_map : v->rpdo_map;
    if (comm) {
        if (sub != 1)
            return 0x06090011; /* sub-index does not exist (only the COB-ID is writable here) */
        if (size != 4)
            return 0x06070010;
        uint32_t cob = (uint32_t)(tx_pdo ? CO_TPDO1 : CO_RPDO1) + v->node;
        if ((val & 0x7FFFFFFFu) != cob)
            return 0x06090030; /* only this node's default COB-ID */
        *valid = !(val & 0x80000000u);
        return 0;
    }
    if (*valid)
        return 0x08000022; /* a valid PDO's mapping cannot change */
    if (sub == 0) {
        if (size != 1)
            return 0x06070010;
        int bits = 0;
        for (uint32_t k = 0; k < val && k < 4; k++)
            bits += (int)(map[k] & 0xFF);
        if (val > 4 || bits > 64)
            return 0x06040042;
        for (uint32_t k = 0; k < val; k++)
            if (map[k] == 0)
                return 0x06090030; /* a count beyond the entries written */
        *n = (uint8_t)val;
        return 0;
    }
    if (sub > 4)
        return 0x06090011;
    if (size != 4)
        return 0x06070010;
    if (*n != 0)
        return 0x08000022; /* entries only while the count is 0 */
    static const uint32_t rx_ok[3] = {D408_MAP_CONTROL_WORD, D408_MAP_SPL_SETPOINT,
                                      D408_MAP_PRS_SETPOINT};
    static const uint32_t tx_ok[3] = {D408_MAP_STATUS_WORD, D408_MAP_SPL_ACTUAL,
                                      D408_MAP_PRS_ACTUAL};
    const uint32_t *ok = tx_pdo ? tx_ok : rx_ok;
    if (val != ok[0] && val != ok[1] && val != ok[2])
        return 0x06040041; /* object cannot be mapped */
    map[sub - 1] = val;
    return 0;
}

static int pdo_len(const uint32_t *map, int n)
{
    int bits = 0;
    for (int k = 0; k < n; k++)
        bits += (int)(map[k] & 0xFF);
    return bits / 8;
}

static void valve_fault(struct c408_valve *v, uint16_t code, struct txq *q)
{
    if (v->state == D408_FAULT_HOLD || v->state == D408_FAULT_DISABLED)
        return;
    v->state = D408_FAULT_HOLD; /* fault reaction done: hold the hold set-point */
    struct co_frame *f = emit(q);
    if (f)
        co_emcy(f, v->node, code, 0x01);
}

int c408_valve_pq(const struct c408_valve *v, double *p_set_pa, double *q_limit)
{
    if (v->control_mode != D408_MODE_PQ || v->state != D408_ACTIVE)
        return 0;
    double q = fabs(d408_raw_to_spool(v->setpoint_raw));
    *q_limit = q > 1.0 ? 1.0 : q;
    *p_set_pa = d408_raw_to_pressure(v->p_setpoint_raw, v->p_range_pa);
    return 1;
}

double c408_valve_target(const struct c408_valve *v)
{
    /* (in p/Q the spool is the valve's own pressure loop's: see c408_valve_pq) */
    if (v->state != D408_ACTIVE || v->control_mode == D408_MODE_PQ)
        return 0.0;
    /* An amplifier limits its set-point to the stroke: 16384 is 100 %, the int16 reaches 200 %. */
    double s = d408_raw_to_spool(v->setpoint_raw);
    return s > 1.0 ? 1.0 : (s < -1.0 ? -1.0 : s);
}

/* An NMT command addressed to this node or to all. */
static void valve_nmt(struct c408_valve *v, uint8_t cs)
{
    switch (cs) {
    case NMT_START:
        v->nmt = HB_OPERATIONAL;
        break;
    case NMT_STOP:
        v->nmt = HB_STOPPED;
        break;
    case NMT_PREOP:
        v->nmt = HB_PREOP;
        break;
    case NMT_RESET_NODE:
    case NMT_RESET_COMM: {
        double range = v->p_range_pa; /* the valve's, not its communication's */
        c408_valve_init(v, v->node);
        v->p_range_pa = range;
        break;
    }
    }
}

/* An expedited SDO download to the objects this valve has (device and control mode, the PDOs,
 * the heartbeats): the abort code, 0 if written. */
static uint32_t valve_sdo(struct c408_valve *v, uint16_t index, uint8_t sub, uint32_t val, int size)
{
    uint32_t abort = 0;
    if (size == 0)
        abort = 0x05040001;
    else if (index == 0x6042 && sub == 0)
        size == 1 ? (void)(v->device_mode = (uint8_t)val) : (void)(abort = 0x06070010);
    else if (index == 0x6043 && sub == 0) {
        if (size != 1)
            abort = 0x06070010;
        else if (val != D408_MODE_SPOOL && val != D408_MODE_SPOOL_CLOSED && val != D408_MODE_PQ)
            abort = 0x06090030; /* spool control and p/Q here */
        else
            v->control_mode = (uint8_t)val;
    } else if (index == 0x1400 || index == 0x1800 || index == 0x1600 || index == 0x1A00)
        abort = pdo_sdo(v, index == 0x1800 || index == 0x1A00, index == 0x1400 || index == 0x1800,
                        sub, val, size);
    else if (index == 0x1017 && sub == 0)
        size == 2 ? (void)(v->producer_hb_ms = (uint16_t)val) : (void)(abort = 0x06070010);
    else if (index == 0x1016 && sub == 1) {
        if (size != 4)
            abort = 0x06070010;
        else {
            v->consumer_node = (uint8_t)((val >> 16) & 0x7F);
            v->consumer_hb_ms = (uint16_t)(val & 0xFFFF);
            v->consumer_seen = false;
        }
    } else
        abort = 0x06020000;
    return abort;
}

/* TPDO1 in the valve's mapping: its status word, spool and pressure actual values. */
static void valve_tpdo(const struct c408_valve *v, struct co_frame *t)
{
    frame(t, CO_TPDO1 + v->node, (uint8_t)pdo_len(v->tpdo_map, v->tpdo_n));
    for (int k = 0, at = 0; k < v->tpdo_n; k++, at += 2) {
        uint16_t w = 0;
        if (v->tpdo_map[k] == D408_MAP_STATUS_WORD)
            w = d408_status_bits(v->state);
        else if (v->tpdo_map[k] == D408_MAP_SPL_ACTUAL)
            w = (uint16_t)d408_spool_to_raw(v->actual);
        else if (v->tpdo_map[k] == D408_MAP_PRS_ACTUAL)
            w = (uint16_t)d408_pressure_to_raw(v->p_actual_pa, v->p_range_pa);
        put16(&t->data[at], w);
    }
}

/* RPDO1 in the valve's mapping: the control word moves the state machine, the set-points are
 * taken, and TPDO1 answers it. */
static void valve_rpdo(struct c408_valve *v, const struct co_frame *f, struct txq *q)
{
    uint16_t cw = v->control_word;
    int16_t sp = v->setpoint_raw;
    for (int k = 0, at = 0; k < v->rpdo_n; k++, at += 2) {
        uint16_t w = get16(&f->data[at]);
        if (v->rpdo_map[k] == D408_MAP_CONTROL_WORD)
            cw = w;
        else if (v->rpdo_map[k] == D408_MAP_SPL_SETPOINT)
            sp = (int16_t)w;
        else if (v->rpdo_map[k] == D408_MAP_PRS_SETPOINT)
            v->p_setpoint_raw = (int16_t)w;
    }
    bool fault = v->state == D408_FAULT_HOLD || v->state == D408_FAULT_DISABLED;
    if (fault) {
        if ((cw & CW_R) && !(v->control_word & CW_R))
            v->state = D408_DISABLED; /* rising edge of R resets the fault */
    } else if ((cw & (CW_D | CW_H | CW_M)) == (CW_D | CW_H | CW_M) && v->device_mode == 1) {
        v->state = D408_ACTIVE;
    } else if ((cw & (CW_D | CW_H)) == (CW_D | CW_H)) {
        v->state = D408_HOLD;
    } else if (cw & CW_D) {
        v->state = D408_DISABLED;
    }
    v->control_word = cw;
    v->setpoint_raw = sp;
    struct co_frame *t;
    if (v->tpdo_valid && (t = emit(q)))
        valve_tpdo(v, t);
}

int c408_valve_step(struct c408_valve *v, uint64_t now, double dt_s, const struct co_frame *rx,
                    int n_rx, struct co_frame *tx, int max_tx)
{
    struct txq q = {.tx = tx, .n = 0, .max = max_tx};
    struct co_frame *t;
    if (!v->booted) {
        /* Boot-up message, then pre-operational; the hardware enable is present: DISABLED. */
        if ((t = emit(&q)))
            co_heartbeat(t, v->node, HB_BOOT);
        v->booted = true;
        v->nmt = HB_PREOP;
        v->state = D408_DISABLED;
        v->hb_tx_ns = now;
    }
    for (int i = 0; i < n_rx; i++) {
        uint16_t index;
        uint8_t sub;
        uint32_t val;
        int size;
        const struct co_frame *f = &rx[i];
        if (f->id == CO_NMT && f->len == 2 && (f->data[1] == v->node || f->data[1] == 0)) {
            valve_nmt(v, f->data[0]);
        } else if (v->nmt != HB_STOPPED &&
                   co_sdo_download_of(f, v->node, &index, &sub, &val, &size) == 0) {
            uint32_t abort = valve_sdo(v, index, sub, val, size);
            if ((t = emit(&q)))
                co_sdo_reply(t, v->node, index, sub, abort);
        } else if (f->id == (uint32_t)(CO_HB + v->consumer_node) && f->len == 1 &&
                   v->consumer_hb_ms) {
            v->consumer_rx_ns = now;
            v->consumer_seen = true;
        } else if (f->id == (uint32_t)(CO_RPDO1 + v->node) && v->rpdo_valid &&
                   f->len == pdo_len(v->rpdo_map, v->rpdo_n) && v->nmt == HB_OPERATIONAL) {
            valve_rpdo(v, f, &q);
        }
    }
    /* The consumer heartbeat: the master gone means a fault. */
    if (v->consumer_hb_ms && v->consumer_seen &&
        (double)(now - v->consumer_rx_ns) * 1e-6 > v->consumer_hb_ms)
        valve_fault(v, 0x8130, &q);
    if (v->emcy_pending) {
        v->emcy_pending = false;
        valve_fault(v, v->emcy_code, &q);
    }
    if (v->go_fault_hold) {
        v->go_fault_hold = false;
        valve_fault(v, 0x5000, &q);
    }
    /* The spool: the set-point in ACTIVE, centre (its fail-safe here) otherwise. */
    double target = c408_valve_target(v);
    double tau = 1.0 / (2.0 * M_PI * 35.0);
    v->actual += dt_s / (tau + dt_s) * (target - v->actual);
    if (v->producer_hb_ms && !v->stop_heartbeat &&
        (double)(now - v->hb_tx_ns) * 1e-6 >= v->producer_hb_ms && (t = emit(&q))) {
        co_heartbeat(t, v->node, v->nmt);
        v->hb_tx_ns = now;
    }
    return q.n;
}
