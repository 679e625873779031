/* CiA 301 / 404 sensors on SYNC: the frames as the standard lays them out; the master of one
 * sensor against the measuring device's state machine in lock-step (1 ms, synthetic time):
 * bring-up with the exact SDO sequence (PDO remapped by SDO, transmission type 1), the TPDO on
 * each SYNC decoded to SI and stamped with that SYNC's time, staleness on the SYNC count, a lost
 * heartbeat, SDO aborts and timeouts named; malformed frames; the bus (hal_can) with the valve
 * and two sensors on one SYNC; the HAL backend over a socketpair that carries CAN frames. */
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
#include "can_sensor_dev.h"
#include "cia404.h"
#include "cia408.h"
#include "hal_can.h"
#include "hal_cansensor.h"

#define NODE 3
#define MS   1000000ULL

static void test_frames(void **st)
{
    (void)st;
    struct co_frame f;
    uint8_t c = 0;
    co_sync(&f);
    assert_int_equal(co_sync_of(&f, &c), 0);
    co_sync_counter(&f, 7);
    assert_int_equal(f.id, 0x080);
    assert_int_equal(f.len, 1);
    assert_int_equal(co_sync_of(&f, &c), 1);
    assert_int_equal(c, 7);
    f.len = 2;
    assert_int_equal(co_sync_of(&f, &c), -1);
    f.id = 0x081;
    f.len = 0;
    assert_int_equal(co_sync_of(&f, &c), -1);
    /* the counter runs 1..overflow, then 1 again; the sequence never wraps */
    struct co_sync_producer p;
    char err[200];
    assert_int_equal(co_sync_producer_init(&p, 3, err, sizeof err), 0);
    const uint8_t want[7] = {1, 2, 3, 1, 2, 3, 1};
    for (int k = 0; k < 7; k++) {
        co_sync_produce(&p, (uint64_t)(k + 1) * MS, &f);
        assert_int_equal(f.len, 1);
        assert_int_equal(f.data[0], want[k]);
        assert_int_equal(p.last.counter, want[k]);
        assert_int_equal(p.last.seq, k + 1);
        assert_true(p.last.t_ns == (uint64_t)(k + 1) * MS);
    }
    assert_int_equal(co_sync_producer_init(&p, 0, err, sizeof err), 0);
    co_sync_produce(&p, 5, &f);
    assert_int_equal(f.len, 0);
    assert_int_equal(co_sync_producer_init(&p, 1, err, sizeof err), -1);
    assert_non_null(strstr(err, "SYNC counter overflow 1: 0 (no counter) or 2..240"));
    assert_int_equal(co_sync_producer_init(&p, 241, err, sizeof err), -1);
    /* REAL32, least significant byte first: 1.0f is 0x3F800000; -2.5f 0xC0200000 */
    uint8_t b[4];
    co_put_real32(b, 1.0f);
    const uint8_t one[4] = {0x00, 0x00, 0x80, 0x3F};
    assert_memory_equal(b, one, 4);
    const uint8_t m25[4] = {0x00, 0x00, 0x20, 0xC0};
    assert_true(co_get_real32(m25) == -2.5f);
    assert_int_equal(c404_map_entry(0x6130, 1, 32), 0x61300120);
    assert_int_equal(c404_map_entry(0x6150, 1, 8), 0x61500108);
    assert_string_equal(co_sdo_abort_name(0x06040042),
                        "the number and length of the objects to be mapped would exceed the PDO "
                        "length");
}

/* A lock-step bus of one sensor: the test is the SYNC producer, as hal_can is, and puts the
 * SYNC first in each tick's frames. */
struct sbus {
    struct c404_master m;
    struct c404_device d;
    struct co_sync_producer sp;
    bool sync_on, master_alive;
    struct co_frame to_dev[16], to_m[16]; /* to_dev: other senders' frames for the device */
    int n_td, n_tm;
    struct co_frame log[6000];
    int n_log;
    uint64_t t;
};

static struct sbus B;

static void sbus_init(struct sbus *b, const struct c404_master_cfg *cfg)
{
    memset(b, 0, sizeof *b);
    char err[200];
    assert_int_equal(c404_cfg_check(cfg, err, sizeof err), 0);
    c404_master_init(&b->m, cfg, 0);
    c404_device_init(&b->d, NODE);
    assert_int_equal(co_sync_producer_init(&b->sp, cfg->sync_overflow, err, sizeof err), 0);
    b->sync_on = true;
    b->master_alive = true;
}

static struct c404_master_cfg cfg_test(void)
{
    struct c404_master_cfg c = c404_master_defaults(NODE);
    c.step_timeout_s = 0.1;
    c.hb_timeout_ms = 150;
    return c;
}

static void sbus_log(struct sbus *b, const struct co_frame *f, int n)
{
    for (int i = 0; i < n && b->n_log < 6000; i++)
        b->log[b->n_log++] = f[i];
}

static void sbus_tick(struct sbus *b)
{
    b->t += MS;
    struct co_frame out_m[16], out_d[16];
    int nm = 0;
    if (b->master_alive) {
        nm = 1;
        nm += c404_master_step(&b->m, b->t, &b->sp.last, b->to_m, b->n_tm, out_m + 1, 15);
        if (b->sync_on)
            co_sync_produce(&b->sp, b->t, &out_m[0]);
        else
            memmove(out_m, out_m + 1, sizeof out_m[0] * (size_t)--nm);
    }
    /* The device answers within the tick, as on a bus (a TPDO follows its SYNC by
     * microseconds); the master drains the answers on the next tick. */
    struct co_frame in_d[32];
    memcpy(in_d, out_m, sizeof out_m[0] * (size_t)nm);
    memcpy(in_d + nm, b->to_dev, sizeof b->to_dev[0] * (size_t)b->n_td);
    int nd = c404_device_step(&b->d, b->t, in_d, nm + b->n_td, out_d, 16);
    sbus_log(b, out_m, nm);
    sbus_log(b, out_d, nd);
    b->n_td = 0; /* frames of other senders, if a test puts any */
    memcpy(b->to_m, out_d, sizeof out_d[0] * (size_t)nd);
    b->n_tm = nd;
}

static void run_to_run(struct sbus *b, const struct c404_master_cfg *cfg)
{
    sbus_init(b, cfg);
    for (int k = 0; k < 300 && b->m.phase != C404_RUN && b->m.phase != C404_FAULT; k++)
        sbus_tick(b);
    assert_int_equal(b->m.phase, C404_RUN);
}

/* The bring-up: NMT pre-operational, then exactly these expedited downloads, each confirmed
 * before the next (the PDO remapped as CiA 301 has it, transmission type 1), then NMT start. */
static void test_bring_up_sdo_sequence(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    sbus_init(&B, &cfg);
    int t_run = -1;
    for (int k = 0; k < 300 && t_run < 0; k++) {
        sbus_tick(&B);
        if (B.m.phase == C404_RUN)
            t_run = k;
    }
    assert_true(t_run > 0 && t_run < 30);
    const uint8_t want[8][8] = {
        {0x23, 0x00, 0x18, 0x01, 0x83, 0x01, 0x00, 0x80}, /* 0x1800:1 = 0x80000183, not valid */
        {0x2F, 0x00, 0x18, 0x02, 0x01, 0x00, 0x00, 0x00}, /* 0x1800:2 = 1, every SYNC */
        {0x2F, 0x00, 0x1A, 0x00, 0x00, 0x00, 0x00, 0x00}, /* 0x1A00:0 = 0 */
        {0x23, 0x00, 0x1A, 0x01, 0x20, 0x01, 0x30, 0x61}, /* 0x1A00:1 = 0x6130:1, 32 bits */
        {0x23, 0x00, 0x1A, 0x02, 0x08, 0x01, 0x50, 0x61}, /* 0x1A00:2 = 0x6150:1, 8 bits */
        {0x2F, 0x00, 0x1A, 0x00, 0x02, 0x00, 0x00, 0x00}, /* 0x1A00:0 = 2 */
        {0x23, 0x00, 0x18, 0x01, 0x83, 0x01, 0x00, 0x00}, /* 0x1800:1 = 0x183, valid */
        {0x2B, 0x17, 0x10, 0x00, 0x32, 0x00, 0x00, 0x00}, /* 0x1017 = 50 ms */
    };
    int n_req = 0, preop = -1, start = -1, last_answer = -1;
    for (int i = 0; i < B.n_log; i++) {
        const struct co_frame *f = &B.log[i];
        if (f->id == 0x000 && f->len == 2 && f->data[1] == NODE) {
            if (f->data[0] == NMT_PREOP && preop < 0)
                preop = i;
            if (f->data[0] == NMT_START && start < 0)
                start = i;
        }
        if (f->id == 0x600 + NODE) {
            assert_true(n_req < 8);
            assert_int_equal(f->len, 8);
            assert_memory_equal(f->data, want[n_req], 8);
            assert_true(i > preop && preop >= 0);
            assert_true(i > last_answer); /* one at a time, each confirmed */
            n_req++;
        }
        if (f->id == 0x580 + NODE) {
            assert_int_equal(f->data[0], 0x60);
            assert_memory_equal(&f->data[1], &want[n_req - 1][1], 3);
            last_answer = i;
        }
    }
    assert_int_equal(n_req, 8);
    assert_true(start > last_answer);
    /* the device as the master left it */
    for (int k = 0; k < 5; k++)
        sbus_tick(&B);
    assert_int_equal(B.d.nmt, HB_OPERATIONAL);
    assert_int_equal(B.d.tpdo_cobid, 0x183);
    assert_int_equal(B.d.tpdo_type, 1);
    assert_int_equal(B.d.n_map, 2);
    assert_int_equal(B.d.map[0], 0x61300120);
    assert_int_equal(B.d.map[1], 0x61500108);
    assert_int_equal(B.d.producer_hb_ms, 50);
    assert_int_equal(B.m.fault, C404_OK);
}

/* The TPDO on each SYNC: decoded to SI (a transmitter in bar, scale 1e5 Pa/bar) and stamped with
 * the time of the SYNC it answers, the one sent on the tick before. */
static void test_tpdo_on_sync_to_si(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    cfg.scale = 1e5;
    run_to_run(&B, &cfg);
    for (int k = 0; k < 3; k++)
        sbus_tick(&B);
    for (int k = 0; k < 50; k++) {
        double bar = 50.0 + 0.25 * k;
        B.d.pv = bar;
        sbus_tick(&B); /* SYNC n out, the device samples bar and answers */
        uint64_t t_sync = B.sp.last.t_ns;
        uint64_t seq = B.sp.last.seq;
        sbus_tick(&B); /* the master takes the answer */
        assert_true(B.m.have);
        assert_false(B.m.stale);
        assert_false(B.m.bad);
        assert_true(B.m.sample_seq == seq);
        assert_true(B.m.sample_t_ns == t_sync);
        assert_near_lt(B.m.value, (double)(float)bar * 1e5, 1e-6);
    }
    /* each tick's sample is the previous tick's SYNC, exactly */
    B.d.pv = 12.5;
    for (int k = 0; k < 10; k++) {
        uint64_t t_prev = B.sp.last.t_ns;
        sbus_tick(&B);
        assert_true(B.m.sample_t_ns == t_prev);
        assert_int_equal(B.m.lag_syncs, 0);
    }
    assert_true(B.m.value == 12.5e5);
    assert_int_equal(B.m.tpdo_malformed, 0);
    /* the device's status bits make it bad; a NaN too */
    B.d.ai_status = 0x02; /* positive overload */
    sbus_tick(&B);
    sbus_tick(&B);
    assert_true(B.m.bad);
    B.d.ai_status = 0;
    B.d.pv = NAN;
    sbus_tick(&B);
    sbus_tick(&B);
    assert_true(B.m.bad);
    B.d.pv = 1.0;
    sbus_tick(&B);
    sbus_tick(&B);
    assert_false(B.m.bad);
}

/* INTEGER32 0x9130 with its decimal digits written to 0x6132, and the SYNC counter written to
 * 0x1019 and carried by the SYNC. */
static void test_int32_pv_and_sync_counter(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    cfg.pv_type = C404_PV_INT32;
    cfg.decimal_digits = 3;
    cfg.map_status = false;
    cfg.sync_overflow = 4;
    run_to_run(&B, &cfg);
    const uint8_t dec[8] = {0x2F, 0x32, 0x61, 0x01, 0x03, 0, 0, 0};
    const uint8_t ovf[8] = {0x2F, 0x19, 0x10, 0x00, 0x04, 0, 0, 0};
    const uint8_t map[8] = {0x23, 0x00, 0x1A, 0x01, 0x20, 0x01, 0x30, 0x91};
    int seen = 0;
    for (int i = 0; i < B.n_log; i++)
        if (B.log[i].id == 0x600 + NODE) {
            seen |= !memcmp(B.log[i].data, dec, 8) ? 1 : 0;
            seen |= !memcmp(B.log[i].data, ovf, 8) ? 2 : 0;
            seen |= !memcmp(B.log[i].data, map, 8) ? 4 : 0;
        }
    assert_int_equal(seen, 7);
    assert_int_equal(B.d.decimal_digits, 3);
    assert_int_equal(B.d.sync_overflow, 4);
    B.d.pv = -1234.567;
    for (int k = 0; k < 6; k++) {
        sbus_tick(&B);
        assert_int_equal(B.d.last_sync_counter, B.sp.last.counter);
    }
    assert_true(B.d.last_sync_counter >= 1 && B.d.last_sync_counter <= 4);
    assert_near_lt(B.m.value, -1234.567, 1e-9);
    assert_int_equal(B.m.raw, (uint32_t)(int32_t)-1234567);
    assert_int_equal(B.m.sample_counter, B.sp.last.counter == 1 ? 4 : B.sp.last.counter - 1);
}

static void status_reason(struct c404_master *m, char *buf, size_t len)
{
    c404_reason(m, buf, len);
    printf("# %s\n", buf);
}

/* A sensor that stops answering: fresh while at most K SYNCs in a row are unanswered, stale on
 * the next, fresh again when it answers; a sensor that answers only every n-th SYNC is stale
 * exactly when n - 1 > K; the wire's counter wrapping does not make a silent sensor fresh. */
static void test_stale_on_sync_count(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    cfg.stale_syncs = 2;
    cfg.sync_overflow = 3; /* the counter wraps every 3 SYNCs, within the silence below */
    cfg.hb_timeout_ms = 1000;
    cfg.producer_hb_ms = 50;
    run_to_run(&B, &cfg);
    for (int k = 0; k < 5; k++)
        sbus_tick(&B);
    assert_true(B.m.have && !B.m.stale);
    B.d.stop_tpdo = true;
    sbus_tick(&B); /* the last TPDO (answering the SYNC before) is taken */
    uint64_t seq = B.m.sample_seq, t_s = B.m.sample_t_ns;
    for (int k = 1; k <= 2; k++) {
        sbus_tick(&B);
        assert_int_equal(B.m.lag_syncs, k);
        assert_false(B.m.stale);
    }
    sbus_tick(&B);
    assert_int_equal(B.m.lag_syncs, 3);
    assert_true(B.m.stale);
    char why[200];
    status_reason(&B.m, why, sizeof why);
    assert_non_null(strstr(why, "stale: 3 SYNCs unanswered since its last TPDO's (limit 2)"));
    for (int k = 0; k < 20; k++) {
        sbus_tick(&B);
        assert_true(B.m.stale);
    }
    /* the sample keeps the SYNC it answered, so its age grows as it should */
    assert_true(B.m.sample_seq == seq && B.m.sample_t_ns == t_s);
    assert_int_equal(B.m.phase, C404_RUN); /* not latched */
    B.d.stop_tpdo = false;
    sbus_tick(&B);
    sbus_tick(&B);
    assert_false(B.m.stale);
    assert_true(B.m.sample_seq == B.sp.last.seq - 1 || B.m.sample_seq == B.sp.last.seq);

    /* a device slower than the SYNC: every 3rd answered is 2 unanswered at most, K = 2 holds */
    B.d.answer_every = 3;
    bool ever = false;
    for (int k = 0; k < 60; k++) {
        sbus_tick(&B);
        ever |= B.m.stale;
    }
    assert_false(ever);
    B.d.answer_every = 4; /* 3 unanswered in a row */
    int stale_ticks = 0;
    for (int k = 0; k < 60; k++) {
        sbus_tick(&B);
        stale_ticks += B.m.stale;
    }
    assert_true(stale_ticks >= 14 && stale_ticks <= 16); /* one tick in four */
}

/* Before any TPDO: nothing yet, then stale after K + 1 SYNCs since the start. */
static void test_never_answers(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    sbus_init(&B, &cfg);
    B.d.stop_tpdo = true;
    for (int k = 0; k < 300 && B.m.phase != C404_RUN; k++)
        sbus_tick(&B);
    assert_int_equal(B.m.phase, C404_RUN);
    assert_false(B.m.stale);
    char why[200];
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: no TPDO yet");
    for (int k = 0; k < 4; k++)
        sbus_tick(&B);
    assert_true(B.m.stale);
    assert_false(B.m.have);
    status_reason(&B.m, why, sizeof why);
    assert_non_null(strstr(why, "since the start"));
}

/* Its heartbeat stops: a latched fault within the timeout after the last beat, with its reason;
 * a heartbeat that says it left OPERATIONAL is one too. */
static void test_heartbeat_lost(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    run_to_run(&B, &cfg);
    for (int k = 0; k < 200; k++)
        sbus_tick(&B);
    assert_int_equal(B.m.phase, C404_RUN);
    B.d.stop_heartbeat = true;
    int k = 0;
    for (; k < 400 && B.m.phase != C404_FAULT; k++)
        sbus_tick(&B);
    assert_int_equal(B.m.fault, C404_HEARTBEAT_LOST);
    assert_true(k > 150 - 50 && k <= 150 + 2);
    char why[200];
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: sensor heartbeat lost: none for more than 150 ms");
    /* latched: the TPDOs still coming do not clear it */
    for (int j = 0; j < 10; j++)
        sbus_tick(&B);
    assert_int_equal(B.m.phase, C404_FAULT);

    /* Once it has beaten OPERATIONAL, a pre-operational beat is a fault. */
    run_to_run(&B, &cfg);
    for (int j = 0; j < 200; j++)
        sbus_tick(&B);
    assert_true(B.m.beat_running);
    struct co_frame f;
    co_heartbeat(&f, NODE, HB_PREOP);
    struct co_frame out[8];
    c404_master_step(&B.m, B.t + MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.fault, C404_NOT_OPERATIONAL);
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: sensor left OPERATIONAL: heartbeat state 0x7F");
}

/* Just after our NMT start, the pre-operational beat the sensor sent before the start reached
 * it is no fault, until its first OPERATIONAL beat or the heartbeat timeout; a boot-up then
 * is one (it reset). */
static void test_heartbeat_after_start(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    struct co_frame f, out[8];
    run_to_run(&B, &cfg);
    assert_false(B.m.beat_running);
    co_heartbeat(&f, NODE, HB_PREOP);
    c404_master_step(&B.m, B.m.run_t_ns + MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.phase, C404_RUN);
    co_heartbeat(&f, NODE, HB_OPERATIONAL);
    c404_master_step(&B.m, B.m.run_t_ns + 2 * MS, &B.sp.last, &f, 1, out, 8);
    assert_true(B.m.beat_running);
    co_heartbeat(&f, NODE, HB_PREOP);
    c404_master_step(&B.m, B.m.run_t_ns + 3 * MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.fault, C404_NOT_OPERATIONAL);

    run_to_run(&B, &cfg);
    co_heartbeat(&f, NODE, HB_BOOT);
    c404_master_step(&B.m, B.m.run_t_ns + MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.fault, C404_NOT_OPERATIONAL);

    /* pre-operational beats for longer than the heartbeat timeout (150 ms here) */
    run_to_run(&B, &cfg);
    co_heartbeat(&f, NODE, HB_PREOP);
    c404_master_step(&B.m, B.m.run_t_ns + 100 * MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.phase, C404_RUN);
    c404_master_step(&B.m, B.m.run_t_ns + 151 * MS, &B.sp.last, &f, 1, out, 8);
    assert_int_equal(B.m.fault, C404_NOT_OPERATIONAL);
}

/* A device that was told to beat and never does: the start counts as its first beat. */
static void test_heartbeat_never(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    sbus_init(&B, &cfg);
    B.d.stop_heartbeat = true;
    for (int k = 0; k < 300 && B.m.phase != C404_RUN; k++)
        sbus_tick(&B);
    uint64_t t_run = B.t;
    for (int k = 0; k < 400 && B.m.phase != C404_FAULT; k++)
        sbus_tick(&B);
    assert_int_equal(B.m.fault, C404_HEARTBEAT_LOST);
    assert_true(B.t - t_run > 150 * MS && B.t - t_run <= 152 * MS);
}

/* The device refuses a mapping (a channel it does not have): the fault names the object, the
 * abort and its code. A device that never answers: resent 3 times, then a timeout. */
static void test_sdo_abort_and_timeout(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    cfg.channel = 2;
    sbus_init(&B, &cfg);
    for (int k = 0; k < 100 && B.m.phase != C404_FAULT; k++)
        sbus_tick(&B);
    assert_int_equal(B.m.fault, C404_SDO_ABORT);
    assert_int_equal(B.m.abort_code, 0x06040041);
    char why[200];
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: SDO download to 0x1A00:1 aborted: object cannot be mapped "
                             "to the PDO (0x06040041)");
    /* a bad transmission type is refused too, by value */
    struct c404_device d;
    c404_device_init(&d, NODE);
    struct co_frame f, out[4];
    co_sdo_download(&f, NODE, 0x1800, 2, 250, 1);
    assert_int_equal(c404_device_step(&d, 0, &f, 1, out, 4), 2);
    assert_int_equal(out[1].data[0], 0x80);
    assert_int_equal(out[1].data[4] | out[1].data[5] << 8 | out[1].data[6] << 16 |
                         out[1].data[7] << 24,
                     0x06090030);
    /* the mapping cannot change while the PDO is valid */
    co_sdo_download(&f, NODE, 0x1A00, 0, 0, 1);
    assert_int_equal(c404_device_step(&d, 0, &f, 1, out, 4), 1);
    assert_int_equal(out[0].data[7], 0x08);
    assert_int_equal(out[0].data[5], 0x00);
    assert_int_equal(out[0].data[4], 0x22);

    struct c404_master_cfg plain = cfg_test();
    sbus_init(&B, &plain);
    for (int k = 0; k < 1000 && B.m.phase != C404_FAULT; k++) {
        B.t += MS;
        struct co_frame o[8];
        c404_master_step(&B.m, B.t, &B.sp.last, NULL, 0, o, 8);
    }
    assert_int_equal(B.m.fault, C404_SDO_TIMEOUT);
    assert_int_equal(B.m.retries, 3);
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: SDO download to 0x1800:1 unanswered after 3 resends of "
                             "100 ms each");
}

/* Bad settings are refused with the value and the limit. */
static void test_cfg_refused(void **st)
{
    (void)st;
    char err[200];
    struct c404_master_cfg c = c404_master_defaults(0);
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    assert_string_equal(err, "CAN sensor node 0: a CANopen node id is 1..127");
    c = c404_master_defaults(3);
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), 0);
    c.hb_timeout_ms = 99;
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "heartbeat timeout 99 ms must be at least twice its heartbeat 50"));
    c = c404_master_defaults(3);
    c.stale_syncs = 0;
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "stale after 0 unanswered SYNCs: 1..1000"));
    c = c404_master_defaults(3);
    c.sync_overflow = 241;
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "SYNC counter overflow 241: 0 (no counter) or 2..240"));
    c = c404_master_defaults(3);
    c.scale = 0.0;
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    c = c404_master_defaults(3);
    c.pv_type = C404_PV_INT32;
    c.decimal_digits = 10;
    assert_int_equal(c404_cfg_check(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "decimal digits 10: at most 9"));
}

/* Malformed and foreign frames, running: a TPDO with the wrong length or for another node is
 * not taken (the sample and its SYNC stay), a SYNC with two bytes is not a SYNC to the device;
 * an EMCY faults it with its name. Then a deterministic fuzz of frames of every length at the
 * master and the device: states and faults stay in their enumerations, what they send is a
 * valid frame, and a TPDO of a wrong length never changes the sample. */
static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s >> 8;
}

static void test_malformed_and_fuzz(void **st)
{
    (void)st;
    struct c404_master_cfg cfg = cfg_test();
    run_to_run(&B, &cfg);
    B.d.pv = 3.0;
    for (int k = 0; k < 5; k++)
        sbus_tick(&B);
    double v = B.m.value;
    uint64_t seq = B.m.sample_seq;
    struct co_frame f = {.id = 0x180 + NODE, .len = 4}, out[8];
    co_put_real32(f.data, 99.0f);
    struct co_sync_info later = B.sp.last;
    later.seq += 1;
    later.t_ns += MS;
    c404_master_step(&B.m, B.t + MS, &later, &f, 1, out, 8); /* 4 of 5 bytes */
    f.len = 8;
    c404_master_step(&B.m, B.t + MS, &later, &f, 1, out, 8);
    f.len = 5;
    f.id = 0x180 + NODE + 1;
    c404_master_step(&B.m, B.t + MS, &later, &f, 1, out, 8);
    assert_true(B.m.value == v && B.m.sample_seq == seq);
    assert_int_equal(B.m.tpdo_malformed, 2);
    unsigned long syncs = B.d.syncs;
    struct co_frame s2 = {.id = 0x080, .len = 2};
    c404_device_step(&B.d, B.t, &s2, 1, out, 8);
    assert_int_equal(B.d.syncs, syncs);
    struct co_frame e;
    co_emcy(&e, NODE, 0x5000, 0x01);
    c404_master_step(&B.m, B.t + 2 * MS, &later, &e, 1, out, 8);
    assert_int_equal(B.m.fault, C404_EMCY);
    char why[200];
    status_reason(&B.m, why, sizeof why);
    assert_string_equal(why, "node 3: EMCY 0x5000: device hardware");

    uint32_t s = 12345;
    for (int round = 0; round < 20; round++) {
        run_to_run(&B, &cfg);
        for (int k = 0; k < 500; k++) {
            /* a hostile frame into each direction, among the real traffic */
            struct co_frame h;
            memset(&h, 0, sizeof h);
            const uint32_t ids[6] = {0x000,        0x080,        0x080 + NODE,
                                     0x180 + NODE, 0x580 + NODE, 0x700 + NODE};
            h.id = lcg(&s) % 3 ? ids[lcg(&s) % 6] : lcg(&s) & 0x7FF;
            h.len = (uint8_t)(lcg(&s) % 9);
            for (int i = 0; i < 8; i++)
                h.data[i] = (uint8_t)lcg(&s);
            if (h.id == 0x080 + NODE && h.len >= 2)
                h.data[0] = h.data[1] = 0; /* an EMCY would fault it: keep the round going */
            bool tpdo_bad_len = h.id == 0x180 + NODE && h.len != B.m.tpdo_len;
            double v0 = B.m.value;
            uint64_t q0 = B.m.sample_seq;
            bool alone = false;
            if (lcg(&s) & 1 && B.n_tm < 16) {
                alone = B.n_tm == 0;
                B.to_m[B.n_tm++] = h;
            } else if (B.n_td < 16) {
                B.to_dev[B.n_td++] = h;
            }
            sbus_tick(&B);
            if (tpdo_bad_len && alone) {
                /* only the hostile frame reached the master */
                assert_true(B.m.value == v0 && B.m.sample_seq == q0);
            }
            assert_true(B.m.phase >= C404_RESET && B.m.phase <= C404_FAULT);
            assert_true(B.m.fault >= C404_OK && B.m.fault <= C404_BUS);
            assert_string_not_equal(c404_fault_name(B.m.fault), "?");
            for (int i = 0; i < B.n_tm; i++)
                assert_true(B.to_m[i].id <= 0x7FF && B.to_m[i].len <= 8);
            assert_true(B.d.n_map <= 4);
        }
    }
}

/* The bus: the valve's master and two sensors' on hal_can's step, with the valve amplifier and
 * both devices on the same frames. One SYNC a tick from the first, first in the tick's frames,
 * its count and time the ones both sensors' samples carry; the valve still comes up. */
static void test_bus_valve_and_two_sensors(void **st)
{
    (void)st;
    static struct hal_can c;
    struct c408_master_cfg vc = c408_master_defaults(5);
    vc.step_timeout_s = 0.1;
    hal_can_attach(&c, -1, "memory", &vc);
    c.m.step_t_ns = 0;
    c.m.hb_tx_ns = 0;
    static struct hal_cansensor lc, pt;
    struct c404_master_cfg a = cfg_test(), b = cfg_test();
    a.node = 3;
    b.node = 4;
    b.scale = 1e5;
    a.sync_overflow = b.sync_overflow = 10;
    char err[200];
    assert_int_equal(hal_cansensor_open(&lc, &c, &a, err, sizeof err), 0);
    assert_int_equal(hal_cansensor_open(&pt, &c, &b, err, sizeof err), 0);
    lc.m.step_t_ns = pt.m.step_t_ns = 0;
    struct c404_master_cfg dup = cfg_test();
    dup.node = 4;
    dup.sync_overflow = 10;
    assert_int_equal(hal_cansensor_open(&(struct hal_cansensor){0}, &c, &dup, err, sizeof err), -1);
    assert_string_equal(err, "can: sensor node 4 is on the bus twice");
    dup.node = 6;
    dup.sync_overflow = 0;
    assert_int_equal(hal_cansensor_open(&(struct hal_cansensor){0}, &c, &dup, err, sizeof err), -1);
    assert_non_null(strstr(err, "SYNC counter overflow of 0, node 3 one of 10"));
    dup.node = 5;
    dup.sync_overflow = 10;
    assert_int_equal(hal_cansensor_open(&(struct hal_cansensor){0}, &c, &dup, err, sizeof err), -1);
    assert_non_null(strstr(err, "is the valve's node 5"));

    static struct c408_valve v;
    static struct c404_device d3, d4;
    c408_valve_init(&v, 5);
    c404_device_init(&d3, 3);
    c404_device_init(&d4, 4);
    struct co_frame bus[64];
    int n_bus = 0;
    uint64_t t = 0;
    int valve_run = -1;
    for (int k = 0; k < 400; k++) {
        t += MS;
        d3.pv = 1000.0 + k;
        d4.pv = 40.0 + 0.01 * k;
        struct co_frame tx[32], out[64];
        uint64_t seq_before = c.sync.last.seq, t_before = c.sync.last.t_ns;
        int n = hal_can_step(&c, t, 0.1, bus, n_bus, tx, 32);
        int syncs = 0;
        for (int i = 0; i < n; i++)
            syncs += tx[i].id == CO_SYNC;
        assert_int_equal(syncs, 1);
        assert_int_equal(tx[0].id, CO_SYNC);
        assert_int_equal(tx[0].len, 1);
        assert_int_equal(tx[0].data[0], (uint8_t)((c.sync.last.seq - 1) % 10 + 1));
        if (lc.m.have && lc.m.sample_seq == seq_before) {
            assert_true(lc.m.sample_t_ns == t_before);
            assert_true(pt.m.sample_seq == seq_before && pt.m.sample_t_ns == t_before);
        }
        if (c.m.phase == C408_RUN && valve_run < 0)
            valve_run = k;
        int no = 0;
        no += c408_valve_step(&v, t, 0.001, tx, n, out + no, 64 - no);
        no += c404_device_step(&d3, t, tx, n, out + no, 64 - no);
        no += c404_device_step(&d4, t, tx, n, out + no, 64 - no);
        memcpy(bus, out, sizeof out[0] * (size_t)no);
        n_bus = no;
    }
    assert_true(valve_run > 0);
    assert_int_equal(v.state, D408_ACTIVE);
    struct hal_sample s3, s4;
    hal_cansensor_sample(&lc, &s3);
    hal_cansensor_sample(&pt, &s4);
    assert_int_equal(s3.status, HAL_OK);
    assert_int_equal(s4.status, HAL_OK);
    assert_true(s3.t_ns == s4.t_ns);
    assert_true(s3.t_ns == c.sync.last.t_ns - MS); /* the SYNC before the last */
    assert_near_lt(s3.value, 1000.0 + 398, 1e-3);
    assert_near_lt(s4.value, (double)(float)(40.0 + 0.01 * 398) * 1e5, 1e-3);
    /* a bus failure faults the sensors too */
    c.bus_fault = true;
    struct co_frame tx[32];
    hal_can_step(&c, t + MS, 0.0, NULL, 0, tx, 32);
    hal_cansensor_sample(&lc, &s3);
    assert_int_equal(s3.status, HAL_FAULT);
    assert_int_equal(lc.m.fault, C404_BUS);
}

/* The HAL backend on a socketpair that carries CAN frames: hal_can_tick (the valve's write())
 * brings the sensor up over the socket against can_sensor_dev; read() gives the value with the
 * SYNC's time; the device stopping its TPDOs makes the reading HAL_FAULT (stale), its return
 * HAL_OK again. No valve answers here: its master times out, the sensor's SYNC goes on. */
static void test_hal_backend_socketpair(void **st)
{
    (void)st;
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
    static struct hal_can c;
    struct c408_master_cfg vc = c408_master_defaults(5);
    hal_can_attach(&c, sv[0], "socketpair", &vc);
    static struct hal_cansensor s;
    struct c404_master_cfg cfg = cfg_test();
    char err[200];
    assert_int_equal(hal_cansensor_open(&s, &c, &cfg, err, sizeof err), 0);
    static struct can_sensor_dev dev;
    const uint8_t nodes[1] = {NODE};
    assert_int_equal(can_sensor_dev_attach(&dev, sv[1], nodes, 1, err, sizeof err), 0);
    struct hal h;
    memset(&h, 0, sizeof h);
    hal_cansensor_bind(&s, &h.load_cell);
    /* the synthetic clock */
    uint64_t t = 1000 * MS;
    s.m.step_t_ns = c.m.step_t_ns = c.m.hb_tx_ns = t;
    struct hal_sample x;
    h.load_cell.ops->read(h.load_cell.be, &x);
    assert_int_equal(x.status, HAL_NO_DATA);
    int ok_at = -1;
    for (int k = 0; k < 200; k++) {
        t += MS;
        dev.dev[0].pv = 2000.0 + k;
        hal_can_tick(&c, t, 0.0);
        can_sensor_dev_tick(&dev, t);
        h.load_cell.ops->read(h.load_cell.be, &x);
        if (x.status == HAL_OK && ok_at < 0)
            ok_at = k;
        if (x.status == HAL_OK) {
            /* the sample answers the SYNC sent on the tick before this one */
            assert_true(x.t_ns == t - MS);
            assert_true(x.value == 2000.0 + k - 1);
        }
    }
    assert_true(ok_at > 0 && ok_at < 40);
    assert_int_equal(dev.dev[0].tpdo_type, 1);
    dev.dev[0].stop_tpdo = true;
    int fault_at = -1;
    for (int k = 0; k < 10; k++) {
        t += MS;
        hal_can_tick(&c, t, 0.0);
        can_sensor_dev_tick(&dev, t);
        h.load_cell.ops->read(h.load_cell.be, &x);
        if (x.status == HAL_FAULT && fault_at < 0)
            fault_at = k;
    }
    assert_int_equal(fault_at, 3); /* the 4th tick: 3 SYNCs unanswered, K = 2 */
    char why[200];
    hal_cansensor_reason(&s, why, sizeof why);
    assert_non_null(strstr(why, "stale"));
    dev.dev[0].stop_tpdo = false;
    for (int k = 0; k < 3; k++) {
        t += MS;
        hal_can_tick(&c, t, 0.0);
        can_sensor_dev_tick(&dev, t);
    }
    h.load_cell.ops->read(h.load_cell.be, &x);
    assert_int_equal(x.status, HAL_OK);
    assert_true(x.t_ns == t - MS);
    can_sensor_dev_close(&dev);
    hal_can_close(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frames),
        cmocka_unit_test(test_bring_up_sdo_sequence),
        cmocka_unit_test(test_tpdo_on_sync_to_si),
        cmocka_unit_test(test_int32_pv_and_sync_counter),
        cmocka_unit_test(test_stale_on_sync_count),
        cmocka_unit_test(test_never_answers),
        cmocka_unit_test(test_heartbeat_lost),
        cmocka_unit_test(test_heartbeat_after_start),
        cmocka_unit_test(test_heartbeat_never),
        cmocka_unit_test(test_sdo_abort_and_timeout),
        cmocka_unit_test(test_cfg_refused),
        cmocka_unit_test(test_malformed_and_fuzz),
        cmocka_unit_test(test_bus_valve_and_two_sensors),
        cmocka_unit_test(test_hal_backend_socketpair),
    };
    return accum_run_tests(tests, NULL, NULL);
}
