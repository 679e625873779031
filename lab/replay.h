/* replay.h - `accumctl sim --replay`: a recorded log's line speeds and drive references, read
 * whole before the run, as the table the simulated line's profile follows. */
#ifndef REPLAY_H
#define REPLAY_H

#include <stdbool.h>
#include <stddef.h>

#include "profile.h"

struct replay_log {
    int n;
    double *t_s;     /* from the log's first time, which is time 0 of the replay */
    double *v_p_ref; /* m/s: the column v_p_ref_ftmin, or the logged process speed v_p */
    double *v_e_ref; /* m/s */
    bool has_v_p_ref;
    double t0_s;        /* the log's first time */
    double x0_m, p0_pa; /* the carriage and the cylinder pressure at the first row */
    struct profile_table tab;
};

/* Reads the log at path (accumctl record's or sim --csv's format, by its header's names): every
 * cell of the columns used a plain decimal number, finite, within its plausible range; time
 * strictly increasing; 2 rows at least. Returns 0, or -1 with a message naming the file, the
 * line, the column and the value (all allocated memory freed). */
int replay_load(const char *path, struct replay_log *log, char *err, size_t errlen);
void replay_free(struct replay_log *log);

#endif
