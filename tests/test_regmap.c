/* Register maps: each data type in each word and byte order, decoded from byte patterns worked
 * out by hand and round-tripped; NaN from a device is a bad value; scale, offset, unit; bad maps
 * refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "check.h"
#include "hal.h"
#include "modbus_bus.h"
#include "regmap.h"

static struct regmap map(int dtype, int order)
{
    struct regmap m = {.kind = REG_HOLDING,
                       .address = 2,
                       .dtype = dtype,
                       .order = order,
                       .scale = 1.0,
                       .offset = 0.0,
                       .unit_si = 1.0,
                       .status_address = -1,
                       .heartbeat_address = -1};
    return m;
}

static void test_known_patterns(void **st)
{
    (void)st;
    double raw;
    /* float32 1.5 = 0x3FC00000: bytes A=3F B=C0 C=00 D=00 */
    struct {
        int order;
        uint16_t w[2];
    } f[] = {{ORD_ABCD, {0x3FC0, 0x0000}},
             {ORD_CDAB, {0x0000, 0x3FC0}},
             {ORD_BADC, {0xC03F, 0x0000}},
             {ORD_DCBA, {0x0000, 0xC03F}}};
    for (int i = 0; i < 4; i++) {
        struct regmap m = map(DT_FLOAT32, f[i].order);
        assert_int_equal(regmap_decode_raw(&m, f[i].w, &raw), 0);
        assert_true(raw == 1.5);
    }
    /* int32 -2 = 0xFFFFFFFE; uint32 0x12345678 = 305419896 */
    uint16_t a[2] = {0xFFFF, 0xFFFE};
    struct regmap m = map(DT_INT32, ORD_ABCD);
    assert_int_equal(regmap_decode_raw(&m, a, &raw), 0);
    assert_true(raw == -2.0);
    uint16_t b[2] = {0x5678, 0x1234};
    m = map(DT_UINT32, ORD_CDAB);
    assert_int_equal(regmap_decode_raw(&m, b, &raw), 0);
    assert_true(raw == 305419896.0);
    uint16_t c[2] = {0x7856, 0x3412};
    m = map(DT_UINT32, ORD_DCBA);
    assert_int_equal(regmap_decode_raw(&m, c, &raw), 0);
    assert_true(raw == 305419896.0);
    /* 16-bit: int16 -1 and uint16 0x1234, and the byte-swapped orders */
    uint16_t d[1] = {0xFFFF};
    m = map(DT_INT16, ORD_ABCD);
    assert_int_equal(regmap_decode_raw(&m, d, &raw), 0);
    assert_true(raw == -1.0);
    uint16_t e[1] = {0x3412};
    m = map(DT_UINT16, ORD_BADC);
    assert_int_equal(regmap_decode_raw(&m, e, &raw), 0);
    assert_true(raw == 0x1234);
}

static void test_round_trip_all(void **st)
{
    (void)st;
    const double vals[] = {0.0, 1.0, -1.0, 123.0, -32768.0, 32767.0, 65535.0, 1e6, -2e9, 3.25};
    for (int dt = 0; dt < DT_COUNT; dt++) {
        for (int o = 0; o < ORD_COUNT; o++) {
            for (size_t i = 0; i < sizeof vals / sizeof vals[0]; i++) {
                double v = vals[i];
                if ((dt == DT_INT16 && (v < -32768 || v > 32767 || v != floor(v))) ||
                    (dt == DT_UINT16 && (v < 0 || v > 65535 || v != floor(v))) ||
                    (dt == DT_INT32 && v != floor(v)) ||
                    (dt == DT_UINT32 && (v < 0 || v != floor(v))))
                    continue;
                struct regmap m = map(dt, o);
                uint16_t w[2] = {0, 0};
                regmap_encode(&m, v, w);
                double raw;
                assert_int_equal(regmap_decode_raw(&m, w, &raw), 0);
                if (dt == DT_FLOAT32)
                    assert_near(raw, v, 1e-7 * fabs(v) + 1e-30);
                else if (raw != v)
                    fail_msg("%s %s %g -> %g", regmap_dtype_name(dt), regmap_order_name(o), v, raw);
            }
        }
    }
}

static void test_nan_is_bad(void **st)
{
    (void)st;
    struct regmap m = map(DT_FLOAT32, ORD_ABCD);
    uint16_t nan_w[2] = {0x7FC0, 0x0000}; /* a quiet NaN, as a Keller channel error sends */
    double raw;
    assert_int_equal(regmap_decode_raw(&m, nan_w, &raw), -1);
    uint16_t inf_w[2] = {0x7F80, 0x0000};
    assert_int_equal(regmap_decode_raw(&m, inf_w, &raw), -1);
}

/* A number that is finite as read but not after scaling (a float32 near its maximum times a
 * large scale) is a bad value, not an infinity handed to the loop; a heartbeat register that
 * stops changing faults the signal after its timeout (mb_signal_decode, the I/O thread's). */
static void test_decode_signal(void **st)
{
    (void)st;
    struct regmap m = map(DT_FLOAT32, ORD_ABCD);
    m.scale = 1e300;
    m.unit_si = 1e9;
    static struct mb_signal s;
    mb_signal_init(&s, "test", &m, 1, 100.0, 0.5);
    uint16_t big[2] = {0x7F7F, 0xFFFF}; /* 3.4e38 */
    double v;
    assert_int_equal(mb_signal_decode(&s, big, 0, 0, 0, &v, NULL), HAL_BAD);
    assert_true(isnan(v));
    assert_int_equal(atomic_load(&s.st.err[MBE_NOT_A_NUMBER]), 1);
    uint16_t one[2] = {0x3F80, 0x0000}; /* 1.0 */
    m.scale = 1e9;
    mb_signal_init(&s, "test", &m, 1, 100.0, 0.5);
    assert_int_equal(mb_signal_decode(&s, one, 0, 0, 0, &v, NULL), HAL_OK);
    assert_true(v == 1e18);
    /* the status register's bad bits */
    m.status_address = 10;
    m.status_bad = 0x3;
    mb_signal_init(&s, "test", &m, 1, 100.0, 0.5);
    assert_int_equal(mb_signal_decode(&s, one, 0x4, 0, 0, &v, NULL), HAL_OK);
    assert_int_equal(mb_signal_decode(&s, one, 0x2, 0, 0, &v, NULL), HAL_BAD);
    /* the heartbeat: changing is alive; the same value for more than 0.5 s is a fault */
    m.heartbeat_address = 11;
    mb_signal_init(&s, "test", &m, 1, 100.0, 0.5);
    uint64_t ms = 1000000;
    assert_int_equal(mb_signal_decode(&s, one, 0, 7, 0, &v, NULL), HAL_OK);
    assert_int_equal(mb_signal_decode(&s, one, 0, 8, 100 * ms, &v, NULL), HAL_OK);
    assert_int_equal(mb_signal_decode(&s, one, 0, 8, 600 * ms, &v, NULL), HAL_OK);
    assert_int_equal(mb_signal_decode(&s, one, 0, 8, 601 * ms, &v, NULL), HAL_FAULT);
    assert_int_equal(atomic_load(&s.st.err[MBE_HEARTBEAT]), 1);
    assert_int_equal(mb_signal_decode(&s, one, 0, 9, 700 * ms, &v, NULL), HAL_OK);
}

static void test_scale_offset_unit(void **st)
{
    (void)st;
    /* A load cell in 0.1 kgf counts with a -5 kgf offset: 12345 counts = 1229.5 kgf. */
    struct regmap m = map(DT_INT32, ORD_ABCD);
    m.scale = 0.1;
    m.offset = -5.0;
    m.unit_si = 9.80665;
    assert_near_lt(regmap_to_si(&m, 12345.0), 1229.5 * 9.80665, 1e-9);
    uint16_t w[2];
    regmap_encode(&m, 1229.5 * 9.80665, w);
    double raw;
    regmap_decode_raw(&m, w, &raw);
    assert_true(raw == 12345.0);
}

static void test_bad_maps(void **st)
{
    (void)st;
    char err[160];
    struct regmap m = map(DT_INT32, ORD_ABCD);
    assert_int_equal(regmap_check(&m, err, sizeof err), 0);
    m.address = 65535; /* a 2-word value does not fit */
    assert_int_equal(regmap_check(&m, err, sizeof err), -1);
    assert_non_null(strstr(err, "address"));
    m = map(DT_INT32, ORD_ABCD);
    m.scale = 0.0;
    assert_int_equal(regmap_check(&m, err, sizeof err), -1);
    m = map(9, ORD_ABCD);
    assert_int_equal(regmap_check(&m, err, sizeof err), -1);
    m = map(DT_INT16, ORD_ABCD);
    m.kind = 7;
    assert_int_equal(regmap_check(&m, err, sizeof err), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_known_patterns), cmocka_unit_test(test_round_trip_all),
        cmocka_unit_test(test_nan_is_bad),     cmocka_unit_test(test_scale_offset_unit),
        cmocka_unit_test(test_bad_maps),       cmocka_unit_test(test_decode_signal),
    };
    return accum_run_tests(tests, NULL, NULL);
}
