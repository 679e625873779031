/* hmi.h - PLC-style HMI tags over Modbus TCP: status, measurements and set-points as input
 * registers, every live parameter as a holding register pair (float32, high word first, in the
 * parameter's display unit), the map generated from the parameter table. Writes are refused
 * (ILLEGAL FUNCTION) unless hmi.write is on; then a write is a `set` through the command
 * handler (checked, applied at a tick boundary bumplessly, logged). A value that is not exactly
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
#define HMI_IR_COUNT    21  /* the input registers */
#define HMI_HR_MAX      512 /* room for the holding registers (2 per live parameter) */
#define HMI_CLIENTS_MAX 64  /* hmi.max_clients's limit */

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

/* accumctl params --modbus-map: both register maps. */
void hmi_print_map(const struct accum_config *cfg, FILE *out);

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
