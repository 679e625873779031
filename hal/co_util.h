/* co_util.h - the byte and frame handling the CANopen masters and devices (cia408.c, cia404.c)
 * share: little-endian fields, a frame made empty, and the queue of a step's frames. */
#ifndef CO_UTIL_H
#define CO_UTIL_H

#include <stdint.h>
#include <string.h>

#include "cia408.h"

static inline void put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xff);
    p[1] = (uint8_t)(v >> 8);
}

static inline uint16_t get16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static inline void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static inline uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static inline void frame(struct co_frame *f, uint32_t id, uint8_t len)
{
    memset(f, 0, sizeof *f);
    f->id = id;
    f->len = len;
}

/* The frames a step sends: up to max, the rest dropped. */
struct txq {
    struct co_frame *tx;
    int n, max;
};

static inline struct co_frame *emit(struct txq *q)
{
    return q->n < q->max ? &q->tx[q->n++] : NULL;
}

#endif
