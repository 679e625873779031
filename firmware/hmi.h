/* hmi.h - PLC-style HMI tags over Modbus TCP: status, measurements and set-points as input
 * registers, every live parameter as a holding register pair (float32, high word first, in the
 * parameter's display unit), the map generated from the parameter table. Writes are refused
 * (ILLEGAL FUNCTION) unless hmi.write is on; then a write is a `set` through the command
 * handler (checked, applied at a tick boundary bumplessly, logged) and a refused value answers
 * ILLEGAL DATA VALUE. Listens on hmi.host (loopback by default), hmi.port. */
#ifndef HMI_H
#define HMI_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>

#include "ctlsock.h"
#include "mb_slave.h"

struct hmi {
    struct mb_slave sl;
    struct ctlsock *cs;
    bool writable;
    pthread_t th;
    atomic_bool stop;
    bool running;
    atomic_ulong writes, refused;
};

int hmi_start(struct hmi *h, const struct accum_config *cfg, struct ctlsock *cs, char *err,
              size_t errlen);
void hmi_stop(struct hmi *h);

/* accumctl params --modbus-map: both register maps. */
void hmi_print_map(const struct accum_config *cfg, FILE *out);

#endif
