/* paramio.h - the configuration as text that reads back exactly: each parameter's value in its
 * display unit with the digits it takes to read back the same stored value, an INI file of every
 * parameter (accumctl params --ini, accumctl dump) and the differences of two configurations
 * (accumctl diff). */
#ifndef PARAMIO_H
#define PARAMIO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "params.h"

/* The value of p as text that param_set reads back to the same stored value, bit for bit: a
 * real in its display unit with the fewest digits that do ("780 psi", "0.0022 1/psi"), or in the
 * SI unit when no number in the display unit does (a value entered in another unit whose
 * conversion the display unit cannot undo exactly); a choice, a boolean (on/off), a whole
 * number or a text as it is. Returns 0, or -1 with the message in err. */
int param_format_exact(const struct accum_config *c, const struct param_def *p, char *buf,
                       size_t len, char *err, size_t errlen);

/* Whether a text value survives an INI line (the reader strips white space at either end, ends
 * the value at a ';' after white space, and takes lines of at most 199 characters). Returns 0,
 * or -1 with the reason in err. */
int param_ini_check(const struct param_def *p, const char *value, char *err, size_t errlen);

/* The number of lines' positions in the INI text (its header, then one per parameter). */
size_t params_ini_count(void);

/* The INI text from position `from` on, as many whole positions as fit into buf (at least one,
 * when it fits at all), NUL-terminated. Position 0 is the header comment; position k >= 1 is
 * the k-th parameter in INI order (the top-level names, then one [section] per prefix, in the
 * order the table first names it; a section is the name up to its last dot, as the reader puts
 * "[modbus.load_cell]" and "response_timeout" together), with its [section] line when it opens
 * one. The chunks from 0 to the end, joined, are the text params_write_ini writes. Returns the
 * next position (params_ini_count() at the end), or (size_t)-1 with the message in err. */
size_t params_ini_chunk(const struct accum_config *c, size_t from, char *buf, size_t len, char *err,
                        size_t errlen);

/* Writes every parameter as an INI file that --config reads back to the same values. Returns
 * 0, or -1 with the message in err. */
int params_write_ini(const struct accum_config *c, FILE *out, char *err, size_t errlen);

/* The parameter table as Markdown (docs/parameters.md): a table a section, each parameter's
 * value in C (the defaults, for the page), range, the units it takes, live or restart, what it
 * sets and its help. */
void params_write_markdown(const struct accum_config *c, FILE *out);

/* Prints the parameters whose values differ between a and b, one a line:
 * "name: <a's value> -> <b's value>", in table order. Returns their number, or -1 with the
 * message in err. */
int params_print_diff(const struct accum_config *a, const struct accum_config *b, FILE *out,
                      char *err, size_t errlen);

/* accumctl dump's client: asks the command socket at path for the running configuration
 * ("dump FROM", a chunk each), writes it whole to out once every chunk came from one
 * configuration. Returns 0, 1 (the server refused or answered something else) or 2 (no server)
 * with the message in err. */
int params_dump_client(const char *path, FILE *out, char *err, size_t errlen);

/* The server's side of "dump FROM": the chunk from position FROM of cfg, then the line
 * "ok dump NEXT COUNT GEN" (GEN: the configuration's generation, gen). */
void params_dump_reply(const struct accum_config *cfg, unsigned long gen, const char *from,
                       char *out, size_t len);

#endif
