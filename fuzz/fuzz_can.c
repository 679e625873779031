/* fuzz_can.c - CAN frame decoding, both sides of the CiA 408 link. The input is a run of 14-byte
 * records (ticks to wait, CAN id, DLC, 8 data bytes) put on the bus as the socket would deliver
 * them: error frames, extended and remote frames, any DLC, any COB-ID. The master (hal_can_take
 * and hal_can_step, the SocketCAN HAL minus the socket) and the simulated amplifier both read
 * them. With the first byte's low bit set a well-behaved amplifier is on the bus as well, so the
 * hostile frames arrive during the bring-up and in RUN (PDOs, heartbeats, EMCY, SDO answers and
 * aborts), not only at the start. Invariants: states and faults stay in their enumerations, their
 * names exist, what each side sends is a valid standard frame, no more than it may send. */
#include "fuzz.h"

#include <linux/can.h>
#include <string.h>

#include "hal_can.h"

#define TICK_NS 1000000ull

static void check_tx(const struct co_frame *tx, int n, int max)
{
    FUZZ_CHECK(n >= 0 && n <= max);
    for (int i = 0; i < n; i++) {
        FUZZ_CHECK(tx[i].id <= 0x7FF);
        FUZZ_CHECK(tx[i].len <= 8);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    bool with_valve = data[0] & 1;
    uint8_t node = 5;
    struct c408_master_cfg mc = c408_master_defaults(node);
    mc.sync = data[0] & 2;
    static struct hal_can c;
    memset(&c, 0, sizeof c);
    c.fd = -1;
    uint64_t now = 1000 * TICK_NS;
    c408_master_init(&c.m, &mc, now);
    static struct c408_valve v, fv;
    c408_valve_init(&v, node);
    c408_valve_init(&fv, node); /* an amplifier that reads only the hostile frames */
    struct co_frame to_master[48], to_valve[48], tx[16], vtx[16];
    int n_to_master = 0, n_to_valve = 0;
    size_t pos = 1;
    double spool = 0.0;
    for (int tick = 0; tick < 4000 && pos + 14 <= size; tick++) {
        /* the next record: how many ticks pass before it, then the frame */
        const uint8_t *r = data + pos;
        int wait = r[0] % 32;
        struct can_frame f;
        memset(&f, 0, sizeof f);
        memcpy(&f.can_id, r + 1, 4);
        f.can_dlc = r[5];
        memcpy(f.data, r + 6, 8);
        pos += 14;
        for (int w = 0; w <= wait; w++, tick++) {
            int n_rx = n_to_master;
            struct co_frame rx[48];
            memcpy(rx, to_master, sizeof rx[0] * (size_t)n_rx);
            n_to_master = 0;
            int took = 0;
            if (w == wait && n_rx < 48) {
                took = hal_can_take(&c, &f, &rx[n_rx]);
                n_rx += took;
            }
            spool = 0.5 * spool + 0.25; /* any set-point */
            int n_tx = hal_can_step(&c, now, spool, rx, n_rx, tx, 16);
            check_tx(tx, n_tx, 16);
            if (c.m.phase == C408_FAULT)
                for (int i = 0; i < n_tx; i++)
                    if (tx[i].id == (uint32_t)(CO_RPDO1 + node)) {
                        /* faulted: the valve held disabled, the spool at its fail-safe */
                        FUZZ_CHECK(!(tx[i].data[0] & CW_M));
                        FUZZ_CHECK(tx[i].data[2] == 0 && tx[i].data[3] == 0);
                    }
            FUZZ_CHECK(c.m.phase >= C408_RESET && c.m.phase <= C408_FAULT);
            FUZZ_CHECK(c.m.fault >= C408_OK && strcmp(c408_fault_name(c.m.fault), "?"));
            FUZZ_CHECK(c.m.valve_state >= D408_INIT && c.m.valve_state <= D408_UNKNOWN);
            FUZZ_CHECK(c408_fault_name(c.m.fault) != NULL);
            FUZZ_CHECK(d408_state_name(c.m.valve_state) != NULL);
            FUZZ_CHECK(co_sdo_abort_name(c.m.abort_code) != NULL);
            FUZZ_CHECK(co_emcy_name(c.m.emcy_code) != NULL);
            FUZZ_CHECK(d408_raw_to_spool(c.m.actual_raw) >= -2.0 &&
                       d408_raw_to_spool(c.m.actual_raw) <= 2.0);
            /* the bus: the master's frames and the hostile one reach both amplifiers */
            n_to_valve = 0;
            for (int i = 0; i < n_tx && n_to_valve < 48; i++)
                to_valve[n_to_valve++] = tx[i];
            if (took && n_to_valve < 48)
                to_valve[n_to_valve++] = rx[n_rx - 1];
            if (with_valve) {
                int nv = c408_valve_step(&v, now, 1e-3, to_valve, n_to_valve, vtx, 16);
                check_tx(vtx, nv, 16);
                FUZZ_CHECK(v.state >= D408_INIT && v.state <= D408_UNKNOWN);
                v.actual = c408_valve_target(&v);
                for (int i = 0; i < nv && n_to_master < 48; i++)
                    to_master[n_to_master++] = vtx[i];
            }
            if (took) {
                int nf = c408_valve_step(&fv, now, 1e-3, &rx[n_rx - 1], 1, vtx, 16);
                check_tx(vtx, nf, 16);
                FUZZ_CHECK(fv.state >= D408_INIT && fv.state <= D408_UNKNOWN);
                FUZZ_CHECK(c408_valve_target(&fv) >= -1.0 && c408_valve_target(&fv) <= 1.0);
            }
            now += TICK_NS;
        }
    }
    return 0;
}
