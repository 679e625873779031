/* regmap.h - a Modbus register map for one signal, and the decoding of what a device returns.
 * Pure functions: no I/O (so they can be tested and fuzzed on their own).
 *
 * A 32-bit value has bytes A B C D, A the most significant. Modbus registers are 16-bit words;
 * devices differ in the order they put them:
 *   ABCD  word 0 = A B, word 1 = C D   (big-endian, "high word first": Keller, Laumas)
 *   CDAB  word 0 = C D, word 1 = A B   (low word first)
 *   BADC  word 0 = B A, word 1 = D C   (bytes swapped in each word)
 *   DCBA  word 0 = D C, word 1 = B A   (little-endian)
 * For 16-bit types only the byte swap matters (BADC and DCBA swap). The value in SI is
 *     (raw * scale + offset) * unit_si
 * with scale and offset in the device's unit, and unit_si the SI value of one such unit. */
#ifndef REGMAP_H
#define REGMAP_H

#include <stddef.h>
#include <stdbool.h>
#include <stdint.h>

enum reg_kind { REG_HOLDING, REG_INPUT };
enum reg_dtype { DT_INT16, DT_UINT16, DT_INT32, DT_UINT32, DT_FLOAT32, DT_COUNT };
enum reg_order { ORD_ABCD, ORD_CDAB, ORD_BADC, ORD_DCBA, ORD_COUNT };

struct regmap {
    int kind;              /* enum reg_kind */
    int address;           /* protocol address, 0-based (40008 in the 4xxxx notation is 7) */
    int dtype;             /* enum reg_dtype */
    int order;             /* enum reg_order */
    double scale, offset;  /* device unit per count, and offset, in the device's unit */
    double unit_si;        /* SI value of one device unit */
    int status_address;    /* -1: none; else a register read with the value */
    uint16_t status_bad;   /* bits of the status register that mark the value bad */
    int heartbeat_address; /* -1: none; a register that must keep changing */
    bool range;            /* the value is plausible only within min_si .. max_si */
    double min_si, max_si; /* with range: finite, min_si < max_si */
};

const char *regmap_dtype_name(int dtype);
const char *regmap_order_name(int order);

/* 1 or 2 registers. */
int regmap_words(const struct regmap *m);

/* The raw number in the words (int, uint, or float as read). Returns 0, or -1 if it is not a
 * number (a float NaN or infinity: devices such as Keller's send NaN on a channel error). */
int regmap_decode_raw(const struct regmap *m, const uint16_t *words, double *raw);

/* Raw number to SI. */
double regmap_to_si(const struct regmap *m, double raw);

/* SI back to words, as a device would send it (for simulators and tests). Values out of an
 * integer type's range are clamped. */
void regmap_encode(const struct regmap *m, double si, uint16_t *words);

/* Checks a map: address range, type, order, finite non-zero scale and unit, and a plausible
 * range, if it has one, of finite bounds in order. Returns 0, or -1 with a message. */
int regmap_check(const struct regmap *m, char *err, size_t errlen);

#endif
