/* hmi.h - PLC-style HMI tags over Modbus TCP: status, measurements and set-points as input
 * registers, the map's version among them, every live parameter as a holding register pair
 * (float32, high word first, in the parameter's display unit), the map generated from the
 * parameter table, and two command tags (acknowledge, the mode request) at fixed holding
 * addresses. Writes are refused (ILLEGAL FUNCTION) unless hmi.write is on; then a parameter's
 * write is a `set`, a command's an `ack` or a `mode`, through the command handler (checked,
 * applied at a tick boundary bumplessly, logged). A value that is not exactly
 * one the parameter takes (an enumeration's index, a boolean's 0 or 1, a whole number, a finite
 * number within the parameter's range) answers ILLEGAL DATA VALUE and changes nothing; a read or
 * write that touches an address outside the map answers ILLEGAL DATA ADDRESS. Listens on
 * hmi.host (loopback by default), hmi.port.
 *
 * One thread serves every connection (up to hmi.max_clients at once) with poll(): each keeps
 * its own buffer of the bytes it has sent, and a request is answered once it is whole, so a
 * client that is idle or sends half a request holds no other. One more connection is accepted
 * and closed at once; a connection that sends no whole request for hmi.idle_timeout is closed.
 * The same thread refreshes the tags at 10 Hz. */
#ifndef HMI_H
#define HMI_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <time.h>

#include "ctlsock.h"

#define HMI_ADU_MAX     260 /* a Modbus TCP ADU: the 7-byte MBAP header and 253 of PDU */
#define HMI_IR_COUNT    22  /* the input registers */
#define HMI_HR_MAX      512 /* room for the holding registers (2 per live parameter) */
#define HMI_CLIENTS_MAX 64  /* hmi.max_clients's limit */

#define HMI_IR_MAP_VERSION 21 /* the input register of the map's version */
/* The command tags, one uint16 register each: past the parameters' room, so that a parameter
 * added to the table moves neither them nor a panel's buttons. */
#define HMI_CMD_BASE  1000
#define HMI_CMD_COUNT 2
#define HMI_CMD_ACK   (HMI_CMD_BASE + 0) /* write 1: acknowledge; reads 0 */
#define HMI_CMD_MODE  (HMI_CMD_BASE + 1) /* write 1 standby, 2 run; reads the last taken */

struct hmi_client {
    int fd; /* -1: a free slot */
    uint8_t buf[HMI_ADU_MAX];
    size_t have;
    struct timespec last; /* connected, or its last whole request */
    char peer[64];
};

struct hmi {
    struct ctlsock *cs;
    bool writable;
    int max_clients;
    double idle_s;
    uint16_t ir[HMI_IR_COUNT];
    uint16_t hr[HMI_HR_MAX];
    int hr_count;
    uint16_t cmd[HMI_CMD_COUNT]; /* what the command tags read */
    uint16_t map_version;
    char source[96]; /* the request's source for the event log: "HMI 10.0.0.5:50123" */
    int listen_fd;
    struct hmi_client client[HMI_CLIENTS_MAX];
    pthread_t th;
    atomic_bool stop;
    bool running;
    atomic_ulong requests, writes, refused, clients_refused;
    struct timespec note_window; /* stderr notes: a few a second, the rest counted */
    int notes_in_window;
    unsigned long notes_dropped;
};

int hmi_start(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
              size_t errlen);
void hmi_stop(struct hmi *h);

/* accumctl params --modbus-map [--format text|csv|json]: every tag, with its register type,
 * address, name, data type, unit, scale, access, description and legend (every value an
 * enumeration or a bit field takes, with its name). */
enum hmi_map_format { HMI_MAP_TEXT, HMI_MAP_CSV, HMI_MAP_JSON };
#define HMI_MAP_FORMATS "text, csv, json"
int hmi_map_format(const char *name); /* its enum hmi_map_format, or -1 */
void hmi_print_map(const struct accum_config *cfg, int format, FILE *out);

/* The map's version (input register HMI_IR_MAP_VERSION): FNV-1a (32-bit) over every tag's
 * register type, address, name, data type, unit, scale, access and legend as the CSV export
 * has them, tab-separated, a newline after each tag, in the map's order; the two 16-bit halves
 * XORed. Any change of the layout changes it (a description's wording does not), and a panel
 * tool can compute it from the export. */
uint16_t hmi_map_version(void);

/* One tag of the map, as the exports show it. */
struct hmi_tag {
    const char *bank; /* "input" (FC 4) or "holding" (FC 3, written by FC 16 or FC 6) */
    int address;      /* the protocol's, from 0 */
    const char *name, *type, *unit, *access;
    char desc[1024];
    char legend[640]; /* "0 name, 1 name, ...": every value (a bit field's: every bit), or "" */
};
/* The k-th tag (the input registers, the parameters, the command tags, each in address
 * order) into t; false past the last. */
bool hmi_map_tag(size_t k, struct hmi_tag *t);

/* The request handling without sockets or a thread (what the server runs, and the fuzz
 * harness): hmi_init sets h up for cfg and cs and fills the tags; hmi_refresh fills them again
 * from the loop's status and the server's configuration. */
int hmi_init(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
             size_t errlen);
void hmi_refresh(struct hmi *h);

/* The length of the ADU that starts buf (have bytes of it so far): 0 while its header is not
 * all in, -1 if it is not a Modbus TCP header (protocol id not 0, or a length outside 2 .. 254:
 * the stream cannot be framed, and the connection is closed). */
int hmi_adu_length(const uint8_t *buf, size_t have);

/* Answers one whole ADU (len bytes, as hmi_adu_length framed it): the reply ADU into out
 * (HMI_ADU_MAX bytes), its length returned; a refusal is a Modbus exception, with its reason
 * (naming the value and the limit) in why, else why is "". */
size_t hmi_request(struct hmi *h, const uint8_t *adu, size_t len, uint8_t *out, char *why,
                   size_t whylen);

#endif
