/* The CAN bus-load budget against figures worked out by hand from the worst-case frame length
 * 47 + 8n + floor((34 + 8n - 1) / 4) bits (the frame, its intermission, its stuff bits):
 * 0 bytes 55, 1 byte 65, 2 bytes 75, 4 bytes 95, 5 bytes 105, 8 bytes 135 (111 unstuffed). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "can_budget.h"
#include "cia408.h"

static void test_frame_bits(void **st)
{
    (void)st;
    assert_int_equal(can_frame_bits_max(0), 55);
    assert_int_equal(can_frame_bits_max(1), 65);
    assert_int_equal(can_frame_bits_max(2), 75);
    assert_int_equal(can_frame_bits_max(4), 95);
    assert_int_equal(can_frame_bits_max(5), 105);
    assert_int_equal(can_frame_bits_max(8), 135);
    /* the fieldbus notes' 111 .. 135 bits for an 8-byte frame */
    assert_int_equal(can_frame_bits_min(8), 111);
    assert_int_equal(can_frame_bits_min(0), 47);
}

/* The valve as cia408.c frames it: the budget's lengths are the master's. */
static void test_valve_pdos_are_the_masters(void **st)
{
    (void)st;
    struct co_frame f;
    co_rpdo1(&f, 5, CW_D, 0);
    struct can_budget_device d;
    can_budget_valve(&d, 5, false, 0.05);
    assert_int_equal(d.n_rpdo, 1);
    assert_int_equal(d.n_tpdo, 1);
    assert_int_equal(d.rpdo_bytes[0], f.len);
    struct co_frame t = {.id = CO_TPDO1 + 5, .len = (uint8_t)d.tpdo_bytes[0]};
    uint16_t sw;
    int16_t act;
    assert_int_equal(co_tpdo1(&t, 5, &sw, &act), 0); /* the length the master decodes */
    /* p/Q: the same pair, remapped with the pressure set-point and actual value */
    can_budget_valve(&d, 5, true, 0.05);
    assert_int_equal(d.n_rpdo, 1);
    co_rpdo1_pq(&f, 5, CW_D, 0, 0);
    assert_int_equal(d.rpdo_bytes[0], f.len);
    t.len = (uint8_t)d.tpdo_bytes[0];
    int16_t prs;
    assert_int_equal(co_tpdo1_pq(&t, 5, &sw, &act, &prs), 0);
}

static struct can_budget_in base(double bitrate, double loop_s, double sync_s)
{
    struct can_budget_in in;
    memset(&in, 0, sizeof in);
    in.bitrate_bps = bitrate;
    in.loop_period_s = loop_s;
    in.sync_period_s = sync_s;
    in.own_node = 1;
    in.n_dev = 1;
    can_budget_valve(&in.dev[0], 5, false, 0.0);
    return in;
}

/* SYNC + RPDO 4 B + TPDO 4 B every 1 ms at 500 kbit/s: 55 + 95 + 95 = 245 bits a millisecond,
 * 245,000 bit/s, 49 % of the bus. */
static void test_sync_rpdo_tpdo_1ms_500k(void **st)
{
    (void)st;
    struct can_budget_in in = base(500000, 0.001, 0.0);
    struct can_budget b;
    char err[256];
    assert_int_equal(can_budget_compute(&in, &b, err, sizeof err), 0);
    assert_int_equal(b.n, 3);
    assert_string_equal(b.item[0].what, "SYNC");
    assert_int_equal(b.item[0].bits, 55);
    assert_string_equal(b.item[1].what, "valve node 5 RPDO1");
    assert_int_equal(b.item[1].bits, 95);
    assert_string_equal(b.item[2].what, "valve node 5 TPDO1");
    assert_int_equal(b.item[2].bits, 95);
    assert_true(b.bps == 245000.0);
    assert_true(b.load == 0.49);
    assert_true(b.sync_period_s == 0.001); /* 0: the loop's period */
    assert_near(b.item[1].share, 0.19, 1e-15);
}

/* The fieldbus notes' figure: SYNC and one 8-byte RPDO and TPDO a millisecond at 500 kbit/s,
 * (55 + 135 + 135) / 1 ms = 325,000 bit/s, 65 %. */
static void test_8_byte_pdos_notes_figure(void **st)
{
    (void)st;
    struct can_budget_in in = base(500000, 0.001, 0.0);
    in.dev[0].rpdo_bytes[0] = 8;
    in.dev[0].tpdo_bytes[0] = 8;
    struct can_budget b;
    char err[256];
    assert_int_equal(can_budget_compute(&in, &b, err, sizeof err), 0);
    assert_true(b.bps == 325000.0);
    assert_true(b.load == 0.65);
}

/* The defaults: the above plus two heartbeats of 65 bits every 50 ms (1300 bit/s each):
 * 247,600 bit/s, 49.52 %. */
static void test_heartbeats(void **st)
{
    (void)st;
    struct can_budget_in in = base(500000, 0.001, 0.0);
    in.heartbeat_s = 0.05;
    in.dev[0].heartbeat_s = 0.05;
    struct can_budget b;
    char err[256];
    assert_int_equal(can_budget_compute(&in, &b, err, sizeof err), 0);
    assert_int_equal(b.n, 5);
    assert_string_equal(b.item[1].what, "controller node 1 heartbeat");
    assert_string_equal(b.item[4].what, "valve node 5 heartbeat");
    assert_int_equal(b.item[1].bits, 65);
    assert_near(b.item[1].bps, 1300.0, 1e-9);
    assert_near(b.bps, 247600.0, 1e-9);
    assert_near(b.load, 0.4952, 1e-15);
}

/* A SYNC every 4 ms with the counter byte, the PDOs with it: (65 + 95 + 95) / 4 ms = 63,750
 * bit/s, 25.5 % of 250 kbit/s. */
static void test_sync_period_and_counter(void **st)
{
    (void)st;
    struct can_budget_in in = base(250000, 0.001, 0.004);
    in.sync_bytes = 1;
    struct can_budget b;
    char err[256];
    assert_int_equal(can_budget_compute(&in, &b, err, sizeof err), 0);
    assert_int_equal(b.item[0].bytes, 1);
    assert_int_equal(b.item[0].bits, 65);
    assert_true(b.sync_period_s == 0.004);
    assert_near(b.bps, 63750.0, 1e-9);
    assert_near(b.load, 0.255, 1e-15);
}

/* p/Q valve and two sensors, at 1 Mbit/s and 1 ms: SYNC 55, the valve's remapped 6-byte RPDO1
 * and TPDO1 115 each, load cell 105, pressure 105 (5-byte TPDOs): 495 bits a millisecond,
 * 49.5 %. */
static void test_pq_valve_and_sensors(void **st)
{
    (void)st;
    struct can_budget_in in = base(1000000, 0.001, 0.0);
    can_budget_valve(&in.dev[0], 5, true, 0.0);
    can_budget_sensor(&in.dev[1], "load cell", 10, 5, 0.0);
    can_budget_sensor(&in.dev[2], "pressure", 11, 5, 0.0);
    in.n_dev = 3;
    struct can_budget b;
    char err[256];
    assert_int_equal(can_budget_compute(&in, &b, err, sizeof err), 0);
    assert_int_equal(b.n, 5);
    assert_string_equal(b.item[1].what, "valve node 5 RPDO1");
    assert_int_equal(b.item[1].bits, 115);
    assert_string_equal(b.item[3].what, "load cell node 10 TPDO1");
    assert_int_equal(b.item[3].bits, 105);
    assert_near(b.bps, 495000.0, 1e-9);
    assert_near(b.load, 0.495, 1e-15);
    int top[3];
    assert_int_equal(can_budget_top(&b, top, 3), 3);
    /* the valve's two 115-bit PDOs, then the load cell's TPDO (the first of the two 105s) */
    assert_int_equal(top[0], 1);
    assert_int_equal(top[1], 2);
    assert_int_equal(top[2], 3);
    assert_int_equal(can_budget_top(&b, top, 0), 0);
}

static void refused(struct can_budget_in in, const char *const *frags)
{
    struct can_budget b;
    char err[256] = "";
    if (can_budget_compute(&in, &b, err, sizeof err) == 0)
        fail_msg("accepted");
    for (int i = 0; frags[i]; i++)
        if (!strstr(err, frags[i]))
            fail_msg("message '%s' lacks '%s'", err, frags[i]);
}

static void test_bad_inputs(void **st)
{
    (void)st;
    refused(base(0, 0.001, 0.0), (const char *[]){"bit rate 0", "above 0", NULL});
    refused(base(500000, 0.0, 0.0), (const char *[]){"loop period 0", NULL});
    refused(base(500000, 0.001, 0.0005),
            (const char *[]){"SYNC period 0.5 ms", "loop period 1 ms", NULL});
    struct can_budget_in in = base(500000, 0.001, 0.0);
    in.dev[0].tpdo_bytes[0] = 9;
    refused(in, (const char *[]){"valve node 5 TPDO1", "9 bytes", "0 .. 8", NULL});
    in = base(500000, 0.001, 0.0);
    in.n_dev = CAN_BUDGET_MAX_DEVICES + 1;
    refused(in, (const char *[]){"devices", "at most 4", NULL});
    in = base(500000, 0.001, 0.0);
    in.sync_bytes = 2;
    refused(in, (const char *[]){"SYNC of 2 bytes", NULL});
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_bits),
        cmocka_unit_test(test_valve_pdos_are_the_masters),
        cmocka_unit_test(test_sync_rpdo_tpdo_1ms_500k),
        cmocka_unit_test(test_8_byte_pdos_notes_figure),
        cmocka_unit_test(test_heartbeats),
        cmocka_unit_test(test_sync_period_and_counter),
        cmocka_unit_test(test_pq_valve_and_sensors),
        cmocka_unit_test(test_bad_inputs),
    };
    return accum_run_tests(tests, NULL, NULL);
}
