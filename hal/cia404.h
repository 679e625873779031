/* cia404.h - CANopen sensors on SYNC: a load cell amplifier or a pressure transmitter that maps
 * its process value into TPDO1, synchronous (transmission type 1), after the CiA 404
 * measuring-device profile. Frame encoding and decoding, the master's bring-up and supervision of
 * ONE sensor node as a pure step function with time as an argument, the SYNC producer with its
 * counter, and the device's own state machine (for the device simulators). No sockets here:
 * frames in, frames out, time as an argument; hal_can moves the frames.
 *
 * Objects used, and where each was checked:
 *  - CiA 301 communication objects (frame layouts as in cia408.h: NMT 0x000, SYNC 0x080, EMCY
 *    0x080 + node, TPDO1 0x180 + node, SDO 0x600/0x580 + node, heartbeat 0x700 + node):
 *    0x1800:1 TPDO1 COB-ID, UNSIGNED32, bit 31 set = PDO not valid; 0x1800:2 transmission type,
 *    UNSIGNED8, 1..240 = synchronous, sent after every n-th SYNC, 254/255 asynchronous
 *    (ifm ioControl CR2050 manual, "Transmit PDO communication parameters (index
 *    0x1800...0x18FF)"; HYDAC MCS1000 manual, "Index 1800: TransmitPDOParameters");
 *    0x1A00:0 number of mapped objects, UNSIGNED8, 0 = PDO not active; 0x1A00:1..8 mapping
 *    entries, UNSIGNED32, index << 16 | sub-index << 8 | length in bits (ABB ACS380 manual,
 *    "1A00h ... Index (top 16 bits), Sub-index (8 bits), Length in bits (bottom 8 bits)";
 *    TR-Electronic LP-46 manual, the 0x1A00 entries); the remapping sequence: PDO not valid
 *    (0x1800:1 bit 31 = 1), 0x1A00:0 = 0, the entries, 0x1A00:0 = n, PDO valid again
 *    (Bonfiglioli CM-CAN ACU manual, "Mapping Sequence"); 0x1017 producer heartbeat time,
 *    UNSIGNED16, ms (WIKA D-20-9 additional instructions, the object list; fieldbus notes);
 *    0x1019 synchronous counter overflow value, UNSIGNED8: 0 = SYNC with data length 0,
 *    2..240 = SYNC with data length 1 whose byte is the counter, 1 and 241..255 reserved
 *    (esd CAN-CBX-REL4 manual C.3012.21, "Synchronous Counter Overflow Value (1019h)").
 *  - CiA 404 (CiA DS 404 V1.2, "Measuring Devices and Closed-Loop Controllers", analogue input
 *    function block): 0x6130:n AI input PV, REAL32 (WIKA D-20-9/D-21-9 CANopen pressure
 *    transmitter, "1. Process Data Object (PDO)": a 4-byte TPDO whose mapping "can switch to
 *    object 6130h subindex 1 (process value as float)", coded as CiA 301 REAL32, IEEE 754
 *    single, least significant byte first); 0x9130:n AI input PV, INTEGER32, with 0x6132:n
 *    AI decimal digits PV, UNSIGNED8, rw (esd CAN-CBX-THERMO manual C.3034.21, "Analog Input
 *    Process Value (9130h)" and "AI Decimal Digits PV (6132h)": 123456 with 3 digits is
 *    123.456); 0x6150:n AI status, bit 0 not valid, bit 1 positive overload, bit 2 negative
 *    overload (esd CAN-CBX-Pt100 manual C.3032.21, "AI Status (6150h)", UNSIGNED8; the FMS
 *    EMGZ480 tension amplifier's manual, "Object 6150: Analogue Input Status", has the same bits
 *    but calls the type Integer 16: here it is mapped as 8 bits, and a device that has it as 16
 *    needs map_status off). The unit of the PV is the device's (0x6131 AI physical unit, CiA
 *    303-2 coding): scale and offset in the configuration turn it into SI.
 *
 * Why REAL32 0x6130 by default: it carries the value with its unit and needs no scaling object
 * to agree on; INTEGER32 0x9130 with 0x6132 is there for devices whose float is not mappable. */
#ifndef CIA404_H
#define CIA404_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cia408.h"

enum {
    C404_IDX_TPDO1_COMM = 0x1800,
    C404_IDX_TPDO1_MAP = 0x1A00,
    C404_IDX_HB_PRODUCER = 0x1017,
    C404_IDX_SYNC_OVERFLOW = 0x1019,
    C404_IDX_AI_PV_REAL32 = 0x6130,
    C404_IDX_AI_DECIMALS = 0x6132,
    C404_IDX_AI_STATUS = 0x6150,
    C404_IDX_AI_PV_INT32 = 0x9130
};
/* 0x1800:1 bit 31: the PDO is not valid (it must be while it is remapped). */
#define C404_COBID_INVALID 0x80000000u
/* 0x6150 bits that make a value bad: not valid, positive overload, negative overload. */
#define C404_AI_STATUS_BAD 0x07u

/* A mapping entry as 0x1A00:n holds it. */
uint32_t c404_map_entry(uint16_t index, uint8_t sub, uint8_t bits);

/* SYNC with the CiA 301 counter (0x1019 > 1): data length 1, the counter 1..overflow. */
void co_sync_counter(struct co_frame *f, uint8_t counter);
/* A SYNC frame: 0 without a counter, 1 with one (*counter set), -1 not a SYNC or a malformed one
 * (more than one data byte). */
int co_sync_of(const struct co_frame *f, uint8_t *counter);

/* CiA 301 REAL32: IEEE 754 single, least significant byte first. */
void co_put_real32(uint8_t *p, float v);
float co_get_real32(const uint8_t *p);

/* The SYNC that was sent last, as the sensors' masters are told about it. seq counts every
 * SYNC from 1 and never wraps (0: none sent yet); counter is what went on the wire (0 when the
 * SYNC has no counter). */
struct co_sync_info {
    uint64_t seq;
    uint64_t t_ns;
    uint8_t counter;
};

/* The one SYNC producer of a bus: each SYNC once, its time and counter recorded. */
struct co_sync_producer {
    uint8_t overflow; /* 0x1019: 0, or 2..240 */
    struct co_sync_info last;
};

/* 0, or -1 with err naming the value and the allowed ones. */
int co_sync_producer_init(struct co_sync_producer *p, uint8_t overflow, char *err, size_t errlen);
/* Builds the next SYNC into f and records it as sent at now_ns. */
void co_sync_produce(struct co_sync_producer *p, uint64_t now_ns, struct co_frame *f);

/* --- the master (our side) of one sensor node --- */

enum c404_pv_type {
    C404_PV_REAL32, /* 0x6130:channel, REAL32 in the device's unit */
    C404_PV_INT32   /* 0x9130:channel, INTEGER32 with decimal_digits (written to 0x6132) */
};
enum c404_phase { C404_RESET, C404_SDO, C404_RUN, C404_FAULT };
enum c404_fault {
    C404_OK,
    C404_SDO_TIMEOUT,
    C404_SDO_ABORT,
    C404_HEARTBEAT_LOST,
    C404_NOT_OPERATIONAL, /* its heartbeat, running, says other than OPERATIONAL */
    C404_EMCY,
    C404_BUS
};

struct c404_master_cfg {
    uint8_t node;
    uint8_t pv_type;         /* enum c404_pv_type */
    uint8_t channel;         /* the sub-index of the PV (and of 0x6150, 0x6132): 1.. */
    uint8_t decimal_digits;  /* C404_PV_INT32: the PV is raw / 10^digits device units */
    bool map_status;         /* map 0x6150:channel (8 bits) after the PV */
    uint16_t producer_hb_ms; /* the sensor's heartbeat period we ask for (0x1017) */
    uint16_t hb_timeout_ms;  /* we fault if its heartbeat is missing this long */
    double step_timeout_s;   /* each SDO request; resent 3 times before a fault */
    uint8_t sync_overflow;   /* 0x1019 written to the sensor when not 0; the bus's SYNC */
    uint16_t stale_syncs;    /* K: stale when more than K SYNCs in a row went unanswered */
    double scale, offset;    /* SI = PV (device unit) * scale + offset */
};

struct c404_master {
    struct c404_master_cfg cfg;
    int phase;
    int step; /* within C404_SDO: 2k sending request k, 2k + 1 waiting for its answer */
    int fault;
    int retries;
    uint32_t abort_code;
    uint16_t abort_index;
    uint8_t abort_sub;
    uint16_t emcy_code;
    uint64_t step_t_ns;
    /* the bring-up's SDO downloads, worked out from cfg at init */
    struct {
        uint16_t index;
        uint8_t sub;
        uint8_t size;
        uint32_t value;
    } plan[12];
    int n_plan;
    uint8_t tpdo_len; /* the TPDO's data length the mapping gives */
    uint64_t hb_rx_ns, run_t_ns;
    uint8_t hb_state;
    bool beat_running;     /* an OPERATIONAL beat seen since our NMT start */
    uint64_t run_sync_seq; /* the last SYNC sent before NMT start */
    /* the sample: the last TPDO's value and the SYNC it answers */
    bool have;
    double value; /* SI */
    uint32_t raw; /* the PV's bits as sent */
    uint8_t ai_status;
    bool bad;
    uint64_t sample_seq, sample_t_ns;
    uint8_t sample_counter;
    /* the staleness judgement of the last step */
    bool stale;
    uint64_t lag_syncs; /* SYNCs gone unanswered since the sample's (or since start) */
    unsigned long frames_rx, frames_tx, tpdo_rx, tpdo_malformed, tpdo_unsynced, emcy_count;
};

/* A sensor at node: REAL32 PV on channel 1 with its 0x6150 status mapped, heartbeat 50 ms and
 * a fault after 400 ms without it, 0.3 s per SDO request, a SYNC without a counter, stale after
 * more than 2 unanswered SYNCs, the PV taken as SI (scale 1, offset 0). */
struct c404_master_cfg c404_master_defaults(uint8_t node);
/* The data length of the TPDO1 the bring-up maps: the PV's 4 bytes, and 1 for the AI status
 * when map_status is on. */
uint8_t c404_tpdo_len(const struct c404_master_cfg *cfg);
/* 0, or -1 with err naming the setting, its value and its limit. */
int c404_cfg_check(const struct c404_master_cfg *cfg, char *err, size_t errlen);
/* cfg must have passed c404_cfg_check. */
void c404_master_init(struct c404_master *m, const struct c404_master_cfg *cfg, uint64_t now_ns);
/* One tick: consume the frames received since the last step, judge, emit frames to send (up to
 * max_tx). sync is the last SYNC sent before those frames were drained: a synchronous TPDO
 * answers it, so the sample's t_ns is its time. Returns the number of frames to send. */
int c404_master_step(struct c404_master *m, uint64_t now_ns, const struct co_sync_info *sync,
                     const struct co_frame *rx, int n_rx, struct co_frame *tx, int max_tx);
/* A bus failure seen by the socket layer. */
void c404_master_bus_fault(struct c404_master *m);
const char *c404_fault_name(int fault);
/* Why the signal is not fresh (or "ok"), with the figures: the fault and its detail, or the
 * staleness. Not for the tick path. */
void c404_reason(const struct c404_master *m, char *buf, size_t len);

/* --- the measuring device (the device simulator's side) --- */

struct c404_device {
    uint8_t node;
    uint8_t nmt; /* HB_* */
    bool booted;
    uint32_t tpdo_cobid; /* 0x1800:1 */
    uint8_t tpdo_type;   /* 0x1800:2 */
    uint8_t n_map;       /* 0x1A00:0 */
    uint32_t map[4];     /* 0x1A00:1..4 */
    uint16_t producer_hb_ms;
    uint64_t hb_tx_ns;
    uint8_t sync_overflow;
    uint8_t decimal_digits;
    uint8_t channels; /* AI channels 1..channels */
    unsigned long syncs, tpdo_sent;
    uint8_t last_sync_counter;
    double pv;         /* the process value in the device's unit, set by the simulator */
    uint8_t ai_status; /* 0x6150, set by the simulator */
    /* injected faults */
    bool stop_heartbeat;
    bool stop_tpdo;
    unsigned answer_every; /* answer only every n-th SYNC (a device slower than the SYNC) */
};

/* A device at node with one AI channel, as shipped: TPDO1 valid at 0x180 + node but
 * asynchronous (type 254, which this simulator does not send), mapped to 0x9130:1, no heartbeat,
 * a SYNC without a counter expected. */
void c404_device_init(struct c404_device *d, uint8_t node);
/* One tick: consume frames, answer (SDO, TPDO on each SYNC when operational, heartbeat). */
int c404_device_step(struct c404_device *d, uint64_t now_ns, const struct co_frame *rx, int n_rx,
                     struct co_frame *tx, int max_tx);

#endif
