/* fuzz_modbus.c - Modbus register decoding against a register map, as the bus's I/O thread does
 * it after each poll. The input's first 36 bytes are the map (register type, data type, word
 * order, scale, offset, unit, status and heartbeat registers, a plausible range); a map
 * regmap_check refuses is
 * never decoded (the config refuses it first) and the refusal has a message. Then records of
 * 10 bytes: the two value words, the status word, the heartbeat word, and the milliseconds since
 * the last poll. Invariants: a good reading is a finite number within the plausible range, a bad
 * one is NaN, the counters add up, and encoding a decoded value gives it back. */
#include "fuzz.h"

#include <float.h>
#include <math.h>
#include <string.h>

#include "hal.h"
#include "modbus_bus.h"

static uint16_t get16(const uint8_t *p)
{
    return (uint16_t)(p[0] << 8 | p[1]);
}

static double get_real(const uint8_t *p)
{
    /* a float32 in the input: any bits, NaN and infinities included */
    uint32_t u = (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 36)
        return 0;
    struct regmap m = {
        .kind = data[0] % 3, /* 2: not a register type */
        .address = (int)get16(data + 1) - (data[3] & 0x80 ? 65536 : 0),
        .dtype = data[4] % (DT_COUNT + 1),
        .order = data[5] % (ORD_COUNT + 1),
        .scale = get_real(data + 6),
        .offset = get_real(data + 10),
        .unit_si = get_real(data + 14),
        .status_address = data[18] & 1 ? -1 : (int)get16(data + 19),
        .status_bad = get16(data + 21),
        .heartbeat_address = data[23] & 1 ? -1 : (int)get16(data + 24),
        /* a range of any width at any scale, or (bit 1) bounds out of order */
        .range = data[30] & 1,
    };
    double step = ldexp(1.0, (int)(data[35] % 64) - 32);
    m.min_si = (double)(int16_t)get16(data + 31) * step;
    m.max_si = m.min_si + (double)get16(data + 33) * step * (data[30] & 2 ? -1.0 : 1.0);
    double hb_timeout_s = 0.01 + (double)get16(data + 26) * 1e-3;
    char err[200] = "";
    if (regmap_check(&m, err, sizeof err) != 0) {
        FUZZ_CHECK(err[0] != '\0');
        return 0;
    }
    FUZZ_CHECK(m.address >= 0 && m.address + regmap_words(&m) <= 65536);
    FUZZ_CHECK(regmap_dtype_name(m.dtype) != NULL && regmap_order_name(m.order) != NULL);
    static struct mb_signal s;
    mb_signal_init(&s, "fuzz", &m, 1, 100.0, hb_timeout_s);
    uint64_t now = (uint64_t)get16(data + 28) * 1000000ull;
    unsigned long bad = 0, hb_faults = 0;
    for (size_t pos = 36; pos + 10 <= size; pos += 10) {
        const uint8_t *r = data + pos;
        uint16_t w[2] = {get16(r), get16(r + 2)};
        now += (uint64_t)get16(r + 8) * 1000000ull;
        double v;
        int why;
        int st = mb_signal_decode(&s, w, get16(r + 4), get16(r + 6), now, &v, &why);
        FUZZ_CHECK(st == HAL_OK || st == HAL_BAD || st == HAL_FAULT);
        FUZZ_CHECK((st == HAL_OK) == (why == MBE_NONE));
        if (m.range && isfinite(v))
            FUZZ_CHECK(v >= m.min_si && v <= m.max_si);
        if (st == HAL_BAD) {
            FUZZ_CHECK(isnan(v));
            bad++;
        } else {
            FUZZ_CHECK(isfinite(v) || (st == HAL_FAULT && isnan(v)));
        }
        if (st == HAL_FAULT)
            hb_faults++;
        FUZZ_CHECK(atomic_load(&s.st.err[MBE_NOT_A_NUMBER]) +
                       atomic_load(&s.st.err[MBE_BAD_STATUS]) +
                       atomic_load(&s.st.err[MBE_OUT_OF_RANGE]) >=
                   bad);
        FUZZ_CHECK(atomic_load(&s.st.err[MBE_HEARTBEAT]) == hb_faults);
        double want = (v / m.unit_si - m.offset) / m.scale; /* the raw number to send */
        if (st == HAL_OK && isfinite(want) && fabs(want) <= FLT_MAX) {
            /* what a device sends for this value decodes to it again (one count, for integers,
             * and the float's rounding) */
            double raw0, raw, back;
            FUZZ_CHECK(regmap_decode_raw(&m, w, &raw0) == 0);
            uint16_t e[2];
            regmap_encode(&m, v, e);
            FUZZ_CHECK(regmap_decode_raw(&m, e, &raw) == 0);
            back = regmap_to_si(&m, raw);
            double count = fabs(m.scale * m.unit_si);
            double tol = count + 1e-6 * (fabs(m.offset) + fabs(raw0 * m.scale)) * fabs(m.unit_si) +
                         1e-6 * fabs(v) + 1e-300;
            if (isfinite(back) && fabs(v) < 1e30)
                FUZZ_CHECK(fabs(back - v) <= tol);
        }
    }
    return 0;
}
