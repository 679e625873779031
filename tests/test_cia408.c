/* CiA 301 / 408: the frames as the standard lays them out, and the master against the valve
 * amplifier's state machine in lock-step (1 ms): bring-up frame by frame (NMT, SDO set-up,
 * start, control words D -> H -> M), set-points reaching the spool, and each fault: the valve's
 * heartbeat lost, an EMCY, an SDO abort named, and the master's own heartbeat lost. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <linux/can.h>
#include <sys/socket.h>
#include <unistd.h>

#include "check.h"
#include "can_valve_dev.h"
#include "cia408.h"
#include "hal_can.h"
#include "units.h"

static void test_frames(void **st)
{
    (void)st;
    struct co_frame f;
    co_nmt(&f, NMT_START, 5);
    assert_int_equal(f.id, 0x000);
    assert_int_equal(f.len, 2);
    assert_int_equal(f.data[0], 0x01);
    assert_int_equal(f.data[1], 5);
    co_sdo_download(&f, 5, 0x1016, 1, 0x000A00FA, 4);
    assert_int_equal(f.id, 0x605);
    assert_int_equal(f.len, 8);
    uint8_t want[8] = {0x23, 0x16, 0x10, 0x01, 0xFA, 0x00, 0x0A, 0x00};
    assert_memory_equal(f.data, want, 8);
    co_sdo_download(&f, 5, 0x6042, 0, 1, 1);
    assert_int_equal(f.data[0], 0x2F);
    co_rpdo1(&f, 5, CW_D | CW_H | CW_M, -8192);
    assert_int_equal(f.id, 0x205);
    assert_int_equal(f.len, 4);
    assert_int_equal(f.data[0], 0x07);
    assert_int_equal(f.data[2], 0x00);
    assert_int_equal(f.data[3], 0xE0);
    co_heartbeat(&f, 5, HB_OPERATIONAL);
    assert_int_equal(f.id, 0x705);
    uint8_t s;
    assert_int_equal(co_heartbeat_of(&f, 5, &s), 0);
    assert_int_equal(co_heartbeat_of(&f, 6, &s), -1);
    co_emcy(&f, 5, 0x8130, 0x11);
    uint16_t code;
    uint8_t reg;
    assert_int_equal(co_emcy_of(&f, 5, &code, &reg), 0);
    assert_int_equal(code, 0x8130);
    assert_string_equal(co_emcy_name(code), "life guard or heartbeat error");
    assert_string_equal(co_sdo_abort_name(0x06020000),
                        "object does not exist in the object dictionary");
    /* status words */
    assert_int_equal(d408_state_of(0x0009), D408_DISABLED);
    assert_int_equal(d408_state_of(0x000B), D408_HOLD);
    assert_int_equal(d408_state_of(0x010F), D408_ACTIVE); /* bit 8 and up are not the state */
    assert_int_equal(d408_state_of(0x0003), D408_FAULT_HOLD);
    assert_int_equal(d408_spool_to_raw(1.0), 16384);
    assert_int_equal(d408_spool_to_raw(-2.0), -16384);
    assert_true(d408_raw_to_spool(8192) == 0.5);
}

/* A lock-step bus: both sides' frames, and a log of every frame in order. */
struct bus {
    struct c408_master m;
    struct c408_valve v;
    struct co_frame to_valve[16], to_master[16];
    int n_tv, n_tm;
    struct co_frame log[4000];
    int n_log;
    uint64_t t;
};

static void bus_init(struct bus *b)
{
    memset(b, 0, sizeof *b);
    struct c408_master_cfg cfg = {.node = 5,
                                  .own_node = 1,
                                  .producer_hb_ms = 50,
                                  .own_hb_ms = 50,
                                  .consumer_hb_ms = 200,
                                  .valve_hb_timeout_ms = 150,
                                  .control_mode = 1,
                                  .step_timeout_s = 0.1,
                                  .sync = true};
    c408_master_init(&b->m, &cfg, 0);
    c408_valve_init(&b->v, 5);
}

static void bus_log(struct bus *b, const struct co_frame *f, int n)
{
    for (int i = 0; i < n && b->n_log < 4000; i++)
        b->log[b->n_log++] = f[i];
}

static void bus_tick(struct bus *b, bool master_alive)
{
    b->t += 1000000ULL;
    struct co_frame out_m[16], out_v[16];
    int nm = master_alive ? c408_master_step(&b->m, b->t, b->to_master, b->n_tm, out_m, 16) : 0;
    int nv = c408_valve_step(&b->v, b->t, 0.001, b->to_valve, b->n_tv, out_v, 16);
    bus_log(b, out_m, nm);
    bus_log(b, out_v, nv);
    memcpy(b->to_valve, out_m, sizeof out_m[0] * (size_t)nm);
    b->n_tv = nm;
    memcpy(b->to_master, out_v, sizeof out_v[0] * (size_t)nv);
    b->n_tm = nv;
}

static struct bus B;

/* A fresh bus brought up: stepped until the master is in RUN (at most 300 steps), then 20 steps
 * more. The step RUN was reached at, or -1. */
static int bring_up(struct bus *b)
{
    bus_init(b);
    int t_run = -1;
    for (int k = 0; k < 300 && t_run < 0; k++) {
        bus_tick(b, true);
        if (b->m.phase == C408_RUN)
            t_run = k;
    }
    for (int k = 0; k < 20; k++)
        bus_tick(b, true);
    return t_run;
}

static void test_bring_up_frame_by_frame(void **st)
{
    (void)st;
    int t_run = bring_up(&B);
    assert_true(t_run > 0 && t_run < 50);
    assert_int_equal(B.v.state, D408_ACTIVE);
    assert_int_equal(B.v.nmt, HB_OPERATIONAL);
    assert_int_equal(B.m.fault, C408_OK);
    /* The traffic, in order: boot-up, NMT pre-operational, four SDO downloads each answered,
     * NMT start, RPDOs with control words D, then D|H, then D|H|M, each answered by a TPDO. */
    int i = 0;
    int seen_boot = 0, seen_preop = -1, seen_start = -1;
    int sdo[4] = {-1, -1, -1, -1}, ans[4] = {-1, -1, -1, -1};
    const uint16_t idx[4] = {0x6042, 0x6043, 0x1017, 0x1016};
    int cw_first[3] = {-1, -1, -1};
    for (i = 0; i < B.n_log; i++) {
        const struct co_frame *f = &B.log[i];
        if (f->id == 0x705 && f->len == 1 && f->data[0] == HB_BOOT)
            seen_boot = 1;
        if (f->id == 0x000 && f->data[0] == NMT_PREOP && seen_preop < 0)
            seen_preop = i;
        if (f->id == 0x000 && f->data[0] == NMT_START && seen_start < 0)
            seen_start = i;
        for (int k = 0; k < 4; k++) {
            uint16_t ix = (uint16_t)(f->data[1] | (f->data[2] << 8));
            if (f->id == 0x605 && ix == idx[k] && sdo[k] < 0)
                sdo[k] = i;
            if (f->id == 0x585 && ix == idx[k] && f->data[0] == 0x60 && ans[k] < 0)
                ans[k] = i;
        }
        if (f->id == 0x205) {
            assert_int_equal(f->len, 4);
            int c = f->data[0] & 0x7;
            int k = c == 0x1 ? 0 : (c == 0x3 ? 1 : (c == 0x7 ? 2 : -1));
            if (k >= 0 && cw_first[k] < 0)
                cw_first[k] = i;
        }
        if (f->id == 0x185)
            assert_int_equal(f->len, 4);
    }
    assert_true(seen_boot);
    assert_true(seen_preop >= 0);
    for (int k = 0; k < 4; k++) {
        assert_true(sdo[k] > seen_preop);
        assert_true(ans[k] > sdo[k]);
        if (k > 0)
            assert_true(sdo[k] > ans[k - 1]); /* one at a time, each confirmed */
    }
    assert_true(seen_start > ans[3]);
    assert_true(cw_first[0] > seen_start && cw_first[1] > cw_first[0] && cw_first[2] > cw_first[1]);
}

static void test_setpoint_reaches_spool(void **st)
{
    (void)st;
    int t_run = bring_up(&B); /* as the bring-up test leaves it */
    assert_true(t_run > 0 && t_run < 50);
    B.m.setpoint = 0.5;
    for (int k = 0; k < 60; k++)
        bus_tick(&B, true);
    assert_near_lt(B.v.actual, 0.5, 0.01);
    assert_near_lt(d408_raw_to_spool(B.m.actual_raw), 0.5, 0.02);
    B.m.setpoint = -0.25;
    for (int k = 0; k < 60; k++)
        bus_tick(&B, true);
    assert_near_lt(B.v.actual, -0.25, 0.01);
}

/* The amplifier limits a set-point to the stroke: an RPDO of 32767 (200 % in the profile's
 * 16384 = 100 %) moves the spool to 100 %, no further (found by fuzz_can). */
static void test_setpoint_beyond_stroke(void **st);

static void run_to(struct bus *b, int phase)
{
    bus_init(b);
    for (int k = 0; k < 300 && b->m.phase != phase && b->m.phase != C408_FAULT; k++)
        bus_tick(b, true);
}

static void test_setpoint_beyond_stroke(void **st)
{
    (void)st;
    run_to(&B, C408_RUN);
    assert_int_equal(B.v.state, D408_ACTIVE);
    struct co_frame f, out[16];
    co_rpdo1(&f, 5, CW_D | CW_H | CW_M, 32767);
    c408_valve_step(&B.v, B.t, 0.001, &f, 1, out, 16);
    assert_true(c408_valve_target(&B.v) == 1.0);
    co_rpdo1(&f, 5, CW_D | CW_H | CW_M, -32768);
    c408_valve_step(&B.v, B.t, 0.001, &f, 1, out, 16);
    assert_true(c408_valve_target(&B.v) == -1.0);
    co_rpdo1(&f, 5, CW_D | CW_H | CW_M, 8192);
    c408_valve_step(&B.v, B.t, 0.001, &f, 1, out, 16);
    assert_true(c408_valve_target(&B.v) == 0.5);
}

/* A SYNC period of 4 steps: SYNC and RPDO1 together on every 4th step from the first in RUN,
 * nothing of them between, and the set-point still reaches the spool. */
static void test_sync_every_nth_step(void **st)
{
    (void)st;
    bus_init(&B);
    B.m.cfg.sync_every = 4;
    for (int k = 0; k < 300 && B.m.phase != C408_RUN; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.phase, C408_RUN);
    B.m.setpoint = 0.5;
    int steps = 0, syncs = 0, rpdos = 0, last_sync = -1;
    for (; steps < 200; steps++) {
        int before = B.n_log;
        bus_tick(&B, true);
        bool sync = false, rpdo = false;
        for (int i = before; i < B.n_log; i++) {
            sync = sync || B.log[i].id == CO_SYNC;
            rpdo = rpdo || B.log[i].id == CO_RPDO1 + 5;
        }
        assert_true(sync == rpdo);
        if (sync) {
            if (last_sync >= 0)
                assert_int_equal(steps - last_sync, 4);
            last_sync = steps;
            syncs++;
        }
        rpdos += rpdo;
    }
    assert_int_equal(syncs, 50);
    assert_int_equal(rpdos, 50);
    assert_int_equal(B.m.fault, C408_OK);
    assert_near_lt(B.v.actual, 0.5, 0.01);
    /* the defaults: both on every step */
    assert_int_equal(c408_master_defaults(5).sync_every, 1);
}

static void test_valve_heartbeat_lost(void **st)
{
    (void)st;
    run_to(&B, C408_RUN);
    assert_int_equal(B.m.phase, C408_RUN);
    B.v.stop_heartbeat = true;
    int k = 0;
    for (; k < 400 && B.m.phase != C408_FAULT; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.fault, C408_HEARTBEAT_LOST);
    assert_true(k <= 150 + 50 + 2); /* within the timeout after the last beat */
    /* In fault the master holds the valve disabled. */
    bus_tick(&B, true);
    bus_tick(&B, true);
    assert_int_equal(B.v.state, D408_DISABLED);
}

static void test_emcy(void **st)
{
    (void)st;
    run_to(&B, C408_RUN);
    B.v.emcy_pending = true;
    B.v.emcy_code = 0x4210; /* device temperature */
    for (int k = 0; k < 5; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.fault, C408_EMCY);
    assert_int_equal(B.m.emcy_code, 0x4210);
    assert_string_equal(co_emcy_name(B.m.emcy_code), "device temperature");
}

/* A valve that is not there yet: the first requests go unanswered, are resent, and the
 * bring-up completes once it answers; one that never answers is an SDO timeout. */
static void test_sdo_retry_then_timeout(void **st)
{
    (void)st;
    bus_init(&B);
    for (int k = 0; k < 150; k++) {
        /* the valve is off for the first 150 ms: nothing reaches it */
        B.t += 1000000ULL;
        struct co_frame out[16];
        c408_master_step(&B.m, B.t, NULL, 0, out, 16);
    }
    assert_true(B.m.phase == C408_SDO && B.m.retries >= 1);
    B.n_tv = 0;
    for (int k = 0; k < 300 && B.m.phase != C408_RUN; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.phase, C408_RUN);
    bus_init(&B);
    for (int k = 0; k < 1000 && B.m.phase != C408_FAULT; k++) {
        B.t += 1000000ULL;
        struct co_frame out[16];
        c408_master_step(&B.m, B.t, NULL, 0, out, 16);
    }
    assert_int_equal(B.m.fault, C408_SDO_TIMEOUT);
    assert_int_equal(B.m.retries, 3);
}

static void test_sdo_abort_named(void **st)
{
    (void)st;
    bus_init(&B);
    B.m.cfg.control_mode = 13; /* flow control: this valve does spool only */
    for (int k = 0; k < 50 && B.m.phase != C408_FAULT; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.fault, C408_SDO_ABORT);
    assert_int_equal(B.m.abort_code, 0x06090030);
    assert_string_equal(co_sdo_abort_name(B.m.abort_code), "invalid value for parameter");
}

static void test_master_heartbeat_lost(void **st)
{
    (void)st;
    run_to(&B, C408_RUN);
    /* Monitoring starts at the first heartbeat (CiA 301): let the master beat a few times. */
    for (int k = 0; k < 120; k++)
        bus_tick(&B, true);
    assert_true(B.v.consumer_seen);
    /* The master stops (its process dies): the valve's consumer faults it and sends EMCY. */
    for (int k = 0; k < 260; k++)
        bus_tick(&B, false);
    assert_int_equal(B.v.state, D408_FAULT_HOLD);
    int emcy = 0;
    for (int i = 0; i < B.n_log; i++)
        if (B.log[i].id == 0x085 && B.log[i].data[0] == 0x30 && B.log[i].data[1] == 0x81)
            emcy = 1;
    assert_true(emcy);
    /* The master back: it reads the EMCY and reports it. */
    for (int k = 0; k < 3; k++)
        bus_tick(&B, true);
    assert_true(B.m.phase == C408_FAULT);
}

/* Opening the SocketCAN backend: on a kernel without CAN (as on these machines) it refuses
 * with a message that says so; with CAN but no such interface, it names the interface. */
static void test_can_open_refuses_clearly(void **st)
{
    (void)st;
    struct hal_can c;
    struct c408_master_cfg cfg = {.node = 5,
                                  .own_node = 1,
                                  .producer_hb_ms = 50,
                                  .own_hb_ms = 50,
                                  .consumer_hb_ms = 200,
                                  .valve_hb_timeout_ms = 150,
                                  .control_mode = 1,
                                  .step_timeout_s = 0.1};
    char err[256];
    assert_int_equal(hal_can_open(&c, "accumtest0", &cfg, err, sizeof err), -1);
    printf("# %s\n", err);
    assert_true(strstr(err, "no CAN support") != NULL || strstr(err, "no interface accumtest0"));
}

/* One tick of the master alone, given one received frame. */
static void master_rx(struct bus *b, const struct co_frame *f)
{
    struct co_frame out[16];
    b->t += 1000000ULL;
    c408_master_step(&b->m, b->t, f, f ? 1 : 0, out, 16);
}

static struct co_frame raw_frame(uint32_t id, uint8_t len, const uint8_t *data)
{
    struct co_frame f = {.id = id, .len = len};
    memcpy(f.data, data, len);
    return f;
}

/* Malformed and unexpected frames from the valve, running: a TPDO with a short DLC or for
 * another node is not taken; an EMCY without its 8 bytes but with its code is a fault all the
 * same; a heartbeat whose state is not OPERATIONAL (boot-up, pre-operational, an unknown
 * byte) is a fault. During the bring-up, an SDO answer for another object does not advance
 * it (the request times out, is resent, and ends in an SDO timeout); one with a short DLC is
 * not taken either. */
static void test_malformed_frames(void **st)
{
    (void)st;
    static const uint8_t fault_sw[8] = {0x03, 0x00, 0x00, 0x40}; /* FAULT_HOLD, spool 1.0 */
    run_to(&B, C408_RUN);
    assert_int_equal(B.m.phase, C408_RUN);
    int16_t act = B.m.actual_raw;
    unsigned long rx = B.m.frames_rx;
    struct co_frame f = raw_frame(0x185, 2, fault_sw); /* TPDO1, DLC 2 of 4 */
    master_rx(&B, &f);
    f = raw_frame(0x186, 4, fault_sw); /* TPDO1 of node 6 */
    master_rx(&B, &f);
    assert_int_equal(B.m.frames_rx, rx + 2);
    assert_int_equal(B.m.phase, C408_RUN);
    assert_int_equal(B.m.valve_state, D408_ACTIVE);
    assert_int_equal(B.m.actual_raw, act);
    f = raw_frame(0x085, 0, fault_sw); /* EMCY, DLC 0: no code to report */
    master_rx(&B, &f);
    assert_int_equal(B.m.phase, C408_RUN);
    static const uint8_t emcy[2] = {0x10, 0x42}; /* 0x4210 device temperature, DLC 2 */
    f = raw_frame(0x085, 2, emcy);
    master_rx(&B, &f);
    assert_int_equal(B.m.fault, C408_EMCY);
    assert_int_equal(B.m.emcy_code, 0x4210);

    static const uint8_t states[3] = {HB_BOOT, HB_PREOP, 0x42};
    for (int k = 0; k < 3; k++) {
        run_to(&B, C408_RUN);
        assert_int_equal(B.m.phase, C408_RUN);
        f = raw_frame(0x705, 1, &states[k]);
        master_rx(&B, &f);
        assert_int_equal(B.m.fault, C408_NOT_OPERATIONAL);
        assert_int_equal(B.m.hb_state, states[k]);
        assert_string_equal(c408_fault_name(B.m.fault), "valve left OPERATIONAL (heartbeat state)");
    }

    /* The bring-up: the first request is the download of 0x6042 sub 0. */
    bus_init(&B);
    master_rx(&B, NULL);
    assert_int_equal(B.m.phase, C408_SDO);
    assert_int_equal(B.m.step, 1);
    static const uint8_t wrong[8] = {0x60, 0x43, 0x60, 0x00}; /* confirms 0x6043 instead */
    static const uint8_t right[8] = {0x60, 0x42, 0x60, 0x00};
    for (int k = 0; k < 1000 && B.m.phase != C408_FAULT; k++) {
        f = k % 2 ? raw_frame(0x585, 8, wrong) : raw_frame(0x585, 4, right);
        master_rx(&B, &f);
        assert_true(B.m.step <= 1); /* never past the first object */
    }
    assert_int_equal(B.m.fault, C408_SDO_TIMEOUT);
    assert_int_equal(B.m.retries, 3);
}

/* The amplifier side of a lock-step rig (accum_devsim --lockstep): can_valve_dev_tick_sync takes
 * the frames only up to the next SYNC, so a backlog of SYNCs is stepped one per call, each with
 * the set-point of the RPDO before it; the plain tick drains everything. */
static void send_frame(int fd, const struct co_frame *f)
{
    struct can_frame c;
    memset(&c, 0, sizeof c);
    c.can_id = f->id;
    c.can_dlc = f->len;
    memcpy(c.data, f->data, 8);
    assert_int_equal(send(fd, &c, sizeof c, 0), (ssize_t)sizeof c);
}

static void test_lockstep_sync_drain(void **st)
{
    (void)st;
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
    static struct can_valve_dev dev;
    can_valve_dev_attach(&dev, sv[1], 5);
    struct co_frame f;
    can_valve_dev_tick(&dev, 0, 0.001); /* boot-up */
    co_nmt(&f, NMT_START, 5);
    send_frame(sv[0], &f);
    co_sdo_download(&f, 5, 0x6042, 0, 1, 1); /* device mode: set-point from the bus */
    send_frame(sv[0], &f);
    can_valve_dev_tick(&dev, 1000000, 0.001);
    assert_int_equal(dev.v.nmt, HB_OPERATIONAL);
    const uint16_t cw = CW_D | CW_H | CW_M;
    /* The master's RUN traffic of three ticks, arrived at once: SYNC, RPDO each tick. */
    const int16_t sp[3] = {1000, 2000, 3000};
    for (int k = 0; k < 3; k++) {
        co_sync(&f);
        send_frame(sv[0], &f);
        co_rpdo1(&f, 5, cw, sp[k]);
        send_frame(sv[0], &f);
    }
    /* The first SYNC: nothing before it but the set-up. */
    assert_int_equal(can_valve_dev_tick_sync(&dev, 2000000, 0.0), 1);
    assert_int_equal(dev.syncs, 1);
    assert_int_equal(dev.v.state, D408_DISABLED);
    /* Each next SYNC with the set-point sent before it. */
    assert_int_equal(can_valve_dev_tick_sync(&dev, 2000000, 0.0), 1);
    assert_int_equal(dev.v.state, D408_ACTIVE);
    assert_int_equal(dev.v.setpoint_raw, sp[0]);
    assert_int_equal(can_valve_dev_tick_sync(&dev, 2000000, 0.0), 1);
    assert_int_equal(dev.v.setpoint_raw, sp[1]);
    /* The last RPDO has no SYNC after it yet: taken, but no step. */
    assert_int_equal(can_valve_dev_tick_sync(&dev, 2000000, 0.0), 0);
    assert_int_equal(dev.v.setpoint_raw, sp[2]);
    assert_int_equal(dev.syncs, 3);
    assert_int_equal(can_valve_dev_tick_sync(&dev, 2000000, 0.0), 0);
    /* The plain tick drains SYNCs and all. */
    for (int k = 0; k < 2; k++) {
        co_sync(&f);
        send_frame(sv[0], &f);
        co_rpdo1(&f, 5, cw, (int16_t)(sp[k] + 1));
        send_frame(sv[0], &f);
    }
    can_valve_dev_tick(&dev, 3000000, 0.001);
    assert_int_equal(dev.v.setpoint_raw, sp[1] + 1);
    assert_int_equal(dev.syncs, 3);
    assert_int_equal(can_valve_dev_tick_sync(&dev, 3000000, 0.0), 0);
    can_valve_dev_close(&dev);
    close(sv[0]);
}

/* p/Q control: the master brings the valve up in control mode 5 and remaps both PDOs by SDO,
 * each the CiA 301 way (not valid, count 0, the entries, the count, valid); then the pressure
 * set-point and the flow limit reach the valve's loop, and its actual pressure comes back in the
 * 6-byte TPDO1. */
static void test_pq_bring_up(void **st)
{
    (void)st;
    bus_init(&B);
    B.m.cfg.control_mode = D408_MODE_PQ;
    B.m.cfg.p_range_pa = 5000 * PSI;
    B.v.p_range_pa = B.m.cfg.p_range_pa;
    for (int k = 0; k < 300 && B.m.phase != C408_RUN && B.m.phase != C408_FAULT; k++)
        bus_tick(&B, true);
    assert_int_equal(B.m.fault, C408_OK);
    assert_int_equal(B.m.phase, C408_RUN);
    assert_int_equal(B.v.control_mode, D408_MODE_PQ);
    /* the downloads, in order, each confirmed */
    static const struct {
        uint16_t idx;
        uint8_t sub;
        uint32_t val;
    } want[] = {
        {0x6042, 0, 1},          {0x6043, 0, 5},          {0x1017, 0, 50},
        {0x1016, 1, 0x000100C8}, {0x1400, 1, 0x80000205}, {0x1600, 0, 0},
        {0x1600, 1, 0x60400010}, {0x1600, 2, 0x63000110}, {0x1600, 3, 0x63800110},
        {0x1600, 0, 3},          {0x1400, 1, 0x205},      {0x1800, 1, 0x80000185},
        {0x1A00, 0, 0},          {0x1A00, 1, 0x60410010}, {0x1A00, 2, 0x63010110},
        {0x1A00, 3, 0x63810110}, {0x1A00, 0, 3},          {0x1800, 1, 0x185},
    };
    const int n_want = (int)(sizeof want / sizeof want[0]);
    int k = 0, answered = 0;
    for (int i = 0; i < B.n_log; i++) {
        const struct co_frame *f = &B.log[i];
        if (f->id == 0x605 && k < n_want) {
            uint16_t idx = (uint16_t)(f->data[1] | (f->data[2] << 8));
            uint32_t val = (uint32_t)f->data[4] | ((uint32_t)f->data[5] << 8) |
                           ((uint32_t)f->data[6] << 16) | ((uint32_t)f->data[7] << 24);
            assert_int_equal(idx, want[k].idx);
            assert_int_equal(f->data[3], want[k].sub);
            assert_int_equal(val, want[k].val);
            k++;
        } else if (f->id == 0x585 && f->data[0] == 0x60) {
            answered++;
        }
    }
    assert_int_equal(k, n_want);
    assert_int_equal(answered, n_want);
    assert_true(B.v.rpdo_valid && B.v.tpdo_valid);
    assert_int_equal(B.v.rpdo_n, 3);
    assert_int_equal(B.v.tpdo_n, 3);

    /* Running: 900 psi and a flow limit of 0.8 reach the valve's loop; 880 psi measured by its
     * transducer comes back. */
    B.m.p_setpoint_pa = 900 * PSI;
    B.m.setpoint = 0.8;
    B.v.p_actual_pa = 880 * PSI;
    for (int i = 0; i < 5; i++)
        bus_tick(&B, true);
    double p_set = 0.0, q = 0.0;
    assert_int_equal(c408_valve_pq(&B.v, &p_set, &q), 1);
    double lsb = B.m.cfg.p_range_pa / 16384.0;
    assert_near(p_set, 900 * PSI, lsb);
    assert_near(q, 0.8, 1.0 / 16384.0);
    assert_true(c408_valve_target(&B.v) == 0.0); /* the spool is the valve's own loop's */
    assert_near(d408_raw_to_pressure(B.m.p_actual_raw, B.m.cfg.p_range_pa), 880 * PSI, lsb);
    int pq_frames = 0;
    for (int i = 0; i < B.n_log; i++)
        if ((B.log[i].id == 0x205 || B.log[i].id == 0x185) && B.log[i].len == 6)
            pq_frames++;
    assert_true(pq_frames >= 10);
}

/* The valve refuses a mapping it cannot carry, and a remap of a PDO still valid, with the abort
 * codes CiA 301 has for them; a spool-mode master's valve keeps its default 4-byte PDOs. */
static void test_pq_mapping_refused(void **st)
{
    (void)st;
    struct c408_valve v;
    c408_valve_init(&v, 5);
    struct co_frame f, out[4];
    /* the mapping of a valid PDO */
    co_sdo_download(&f, 5, 0x1600, 0, 0, 1);
    int n = c408_valve_step(&v, 1000000, 0.001, &f, 1, out, 4);
    uint16_t idx;
    uint8_t sub;
    uint32_t ab = 0;
    int got = -1;
    for (int i = 0; i < n; i++)
        if (co_sdo_answer(&out[i], 5, &idx, &sub, &ab) >= 0)
            got = co_sdo_answer(&out[i], 5, &idx, &sub, &ab);
    assert_int_equal(got, 1);
    assert_int_equal(ab, 0x08000022);
    /* not valid, count 0, then an object this valve does not map */
    co_sdo_download(&f, 5, 0x1400, 1, 0x80000205, 4);
    c408_valve_step(&v, 2000000, 0.001, &f, 1, out, 4);
    co_sdo_download(&f, 5, 0x1600, 0, 0, 1);
    c408_valve_step(&v, 3000000, 0.001, &f, 1, out, 4);
    co_sdo_download(&f, 5, 0x1600, 1, 0x63010110, 4); /* the spool's actual value, an output */
    n = c408_valve_step(&v, 4000000, 0.001, &f, 1, out, 4);
    got = -1;
    for (int i = 0; i < n; i++)
        if (co_sdo_answer(&out[i], 5, &idx, &sub, &ab) >= 0)
            got = co_sdo_answer(&out[i], 5, &idx, &sub, &ab);
    assert_int_equal(got, 1);
    assert_int_equal(ab, 0x06040041);
    assert_string_equal(co_sdo_abort_name(ab), "object cannot be mapped to the PDO");
    /* a COB-ID other than its own */
    co_sdo_download(&f, 5, 0x1400, 1, 0x206, 4);
    n = c408_valve_step(&v, 5000000, 0.001, &f, 1, out, 4);
    got = -1;
    for (int i = 0; i < n; i++)
        if (co_sdo_answer(&out[i], 5, &idx, &sub, &ab) >= 0)
            got = co_sdo_answer(&out[i], 5, &idx, &sub, &ab);
    assert_int_equal(got, 1);
    assert_int_equal(ab, 0x06090030);
    /* spool mode: the default PDOs, 4 bytes each way */
    run_to(&B, C408_RUN);
    assert_int_equal(B.v.rpdo_n, 2);
    int four = 0, six = 0;
    for (int i = 0; i < B.n_log; i++)
        if (B.log[i].id == 0x205 || B.log[i].id == 0x185)
            B.log[i].len == 4 ? four++ : (B.log[i].len == 6 ? six++ : 0);
    assert_true(four > 0);
    assert_int_equal(six, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frames),
        cmocka_unit_test(test_bring_up_frame_by_frame),
        cmocka_unit_test(test_setpoint_reaches_spool),
        cmocka_unit_test(test_setpoint_beyond_stroke),
        cmocka_unit_test(test_sync_every_nth_step),
        cmocka_unit_test(test_valve_heartbeat_lost),
        cmocka_unit_test(test_emcy),
        cmocka_unit_test(test_sdo_retry_then_timeout),
        cmocka_unit_test(test_sdo_abort_named),
        cmocka_unit_test(test_master_heartbeat_lost),
        cmocka_unit_test(test_can_open_refuses_clearly),
        cmocka_unit_test(test_malformed_frames),
        cmocka_unit_test(test_lockstep_sync_drain),
        cmocka_unit_test(test_pq_bring_up),
        cmocka_unit_test(test_pq_mapping_refused),
    };
    return accum_run_tests(tests, NULL, NULL);
}
