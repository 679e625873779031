/* regmap.c - see regmap.h. */
#include "regmap.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const dtype_names[DT_COUNT] = {"int16", "uint16", "int32", "uint32", "float32"};
static const char *const order_names[ORD_COUNT] = {"abcd", "cdab", "badc", "dcba"};

const char *regmap_dtype_name(int dtype)
{
    return dtype >= 0 && dtype < DT_COUNT ? dtype_names[dtype] : "?";
}

const char *regmap_order_name(int order)
{
    return order >= 0 && order < ORD_COUNT ? order_names[order] : "?";
}

int regmap_words(const struct regmap *m)
{
    return (m->dtype == DT_INT16 || m->dtype == DT_UINT16) ? 1 : 2;
}

static uint16_t swap16(uint16_t w)
{
    return (uint16_t)((w << 8) | (w >> 8));
}

/* The 32 bits A B C D from two words in the map's order. */
static uint32_t gather32(int order, const uint16_t *w)
{
    uint16_t hi, lo;
    switch (order) {
    case ORD_CDAB:
        hi = w[1];
        lo = w[0];
        break;
    case ORD_BADC:
        hi = swap16(w[0]);
        lo = swap16(w[1]);
        break;
    case ORD_DCBA:
        hi = swap16(w[1]);
        lo = swap16(w[0]);
        break;
    default:
        hi = w[0];
        lo = w[1];
        break;
    }
    return ((uint32_t)hi << 16) | lo;
}

static void scatter32(int order, uint32_t v, uint16_t *w)
{
    uint16_t hi = (uint16_t)(v >> 16), lo = (uint16_t)(v & 0xffffu);
    switch (order) {
    case ORD_CDAB:
        w[0] = lo;
        w[1] = hi;
        break;
    case ORD_BADC:
        w[0] = swap16(hi);
        w[1] = swap16(lo);
        break;
    case ORD_DCBA:
        w[0] = swap16(lo);
        w[1] = swap16(hi);
        break;
    default:
        w[0] = hi;
        w[1] = lo;
        break;
    }
}

int regmap_decode_raw(const struct regmap *m, const uint16_t *words, double *raw)
{
    bool swap = m->order == ORD_BADC || m->order == ORD_DCBA;
    switch (m->dtype) {
    case DT_INT16: {
        uint16_t w = swap ? swap16(words[0]) : words[0];
        *raw = (double)(int16_t)w;
        return 0;
    }
    case DT_UINT16: {
        uint16_t w = swap ? swap16(words[0]) : words[0];
        *raw = (double)w;
        return 0;
    }
    case DT_INT32:
        *raw = (double)(int32_t)gather32(m->order, words);
        return 0;
    case DT_UINT32:
        *raw = (double)gather32(m->order, words);
        return 0;
    case DT_FLOAT32: {
        uint32_t b = gather32(m->order, words);
        float f;
        memcpy(&f, &b, sizeof f);
        if (!isfinite(f))
            return -1;
        *raw = (double)f;
        return 0;
    }
    }
    return -1;
}

double regmap_to_si(const struct regmap *m, double raw)
{
    return (raw * m->scale + m->offset) * m->unit_si;
}

void regmap_encode(const struct regmap *m, double si, uint16_t *words)
{
    double raw = (si / m->unit_si - m->offset) / m->scale;
    bool swap = m->order == ORD_BADC || m->order == ORD_DCBA;
    switch (m->dtype) {
    case DT_INT16: {
        double r = nearbyint(raw);
        r = r < -32768.0 ? -32768.0 : (r > 32767.0 ? 32767.0 : r);
        uint16_t w = (uint16_t)(int16_t)r;
        words[0] = swap ? swap16(w) : w;
        return;
    }
    case DT_UINT16: {
        double r = nearbyint(raw);
        r = r < 0.0 ? 0.0 : (r > 65535.0 ? 65535.0 : r);
        uint16_t w = (uint16_t)r;
        words[0] = swap ? swap16(w) : w;
        return;
    }
    case DT_INT32: {
        double r = nearbyint(raw);
        r = r < -2147483648.0 ? -2147483648.0 : (r > 2147483647.0 ? 2147483647.0 : r);
        scatter32(m->order, (uint32_t)(int32_t)r, words);
        return;
    }
    case DT_UINT32: {
        double r = nearbyint(raw);
        r = r < 0.0 ? 0.0 : (r > 4294967295.0 ? 4294967295.0 : r);
        scatter32(m->order, (uint32_t)r, words);
        return;
    }
    case DT_FLOAT32: {
        float f = (float)raw;
        uint32_t b;
        memcpy(&b, &f, sizeof b);
        scatter32(m->order, b, words);
        return;
    }
    }
}

int regmap_check(const struct regmap *m, char *err, size_t errlen)
{
    if (m->kind != REG_HOLDING && m->kind != REG_INPUT) {
        snprintf(err, errlen, "register map: register type %d unknown (holding or input)", m->kind);
        return -1;
    }
    if (m->dtype < 0 || m->dtype >= DT_COUNT || m->order < 0 || m->order >= ORD_COUNT) {
        snprintf(err, errlen, "register map: data type %d or order %d unknown", m->dtype, m->order);
        return -1;
    }
    if (m->address < 0 || m->address + regmap_words(m) > 65536) {
        snprintf(err, errlen, "register map: address %d outside 0..%d", m->address,
                 65536 - regmap_words(m));
        return -1;
    }
    if (!isfinite(m->scale) || m->scale == 0.0 || !isfinite(m->offset) || !isfinite(m->unit_si) ||
        m->unit_si == 0.0) {
        snprintf(err, errlen,
                 "register map: scale %g, offset %g and unit %g must be finite, "
                 "scale and unit non-zero",
                 m->scale, m->offset, m->unit_si);
        return -1;
    }
    if (m->status_address < -1 || m->status_address > 65535 || m->heartbeat_address < -1 ||
        m->heartbeat_address > 65535) {
        snprintf(err, errlen, "register map: status %d / heartbeat %d address outside -1..65535",
                 m->status_address, m->heartbeat_address);
        return -1;
    }
    if (m->range && !(isfinite(m->min_si) && isfinite(m->max_si) && m->min_si < m->max_si)) {
        snprintf(err, errlen,
                 "register map: plausible range %g .. %g (SI) must be finite, its minimum below "
                 "its maximum",
                 m->min_si, m->max_si);
        return -1;
    }
    return 0;
}
