/* fuzz_regmap_cfg.c - the register-map configuration: each line of the input is
 * "SIGNAL.KEY=VALUE", set as modbus.SIGNAL.KEY (device presets, bus, unit id, register type,
 * address, data type, word order, scale, offset, unit, status and heartbeat registers, rate).
 * A refused value names itself and changes nothing. A configuration that config_finalize
 * accepts gives, for each enabled signal, a map that regmap_check and the bus accept, so a bad
 * map can never reach the I/O thread; its values decode to finite numbers within the signal's
 * plausible range, or are marked bad. */
#include "fuzz.h"

#include <math.h>
#include <string.h>

#include "hal.h"
#include "hal_modbus.h"
#include "params.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct accum_config c, before;
    config_defaults(&c);
    size_t pos = 0;
    for (int lines = 0; pos < size && lines < 24; lines++) {
        char line[300] = "modbus.";
        size_t n = strlen(line);
        while (pos < size && data[pos] != '\n' && n < sizeof line - 1)
            line[n++] = (char)data[pos++];
        line[n] = '\0';
        while (pos < size && data[pos] != '\n')
            pos++;
        pos++;
        char err[512] = "";
        before = c;
        if (param_set_assignment(&c, line, err, sizeof err) != 0) {
            FUZZ_CHECK(err[0] != '\0');
            FUZZ_CHECK(!memcmp(&c, &before, sizeof c));
        }
    }
    char err[512] = "";
    if (config_finalize(&c, err, sizeof err) != 0) {
        FUZZ_CHECK(err[0] != '\0');
        return 0;
    }
    static const uint16_t words[][2] = {{0, 0},           {0xFFFF, 0xFFFF}, {0x7FC0, 0},
                                        {0x7F80, 0},      {0x447A, 0x0000}, {0x8000, 0x0001},
                                        {0x1234, 0x5678}, {0x0000, 0x0001}};
    for (int i = 0; i < MBS_COUNT; i++) {
        const struct hal_modbus_signal_cfg *sc = &c.mb.sig[i];
        if (!sc->enabled)
            continue;
        struct regmap m;
        hal_modbus_regmap(sc, &m);
        FUZZ_CHECK(regmap_check(&m, err, sizeof err) == 0);
        static struct mb_bus b;
        static struct mb_signal s;
        struct mb_bus_cfg bc = {.type = MB_TCP,
                                .port = 502,
                                .response_timeout_s = 0.02,
                                .byte_timeout_s = 0.005,
                                .reconnect_s = 1};
        mb_bus_init(&b, &bc);
        mb_signal_init(&s, hal_modbus_signal_name(i), &m, sc->unit_id, sc->rate_hz,
                       sc->heartbeat_timeout_s);
        FUZZ_CHECK(mb_bus_add(&b, &s, err, sizeof err) == 0);
        for (size_t k = 0; k < sizeof words / sizeof words[0]; k++) {
            double v;
            int e;
            int st =
                mb_signal_decode(&s, words[k], 0, (uint16_t)k, (uint64_t)k * 10000000u, &v, &e);
            FUZZ_CHECK(st == HAL_BAD ? isnan(v) : isfinite(v));
            FUZZ_CHECK((st == HAL_OK) == (e == MBE_NONE));
            if (st == HAL_OK) /* a good value is a plausible one */
                FUZZ_CHECK(v >= m.min_si && v <= m.max_si);
        }
    }
    return 0;
}
