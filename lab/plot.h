/* plot.h - gnuplot, run for the lab's plots (sim --plot, paper, trend, the benchmarks): never
 * by the daemon. */
#ifndef PLOT_H
#define PLOT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "fsutil.h"

/* Runs gnuplot on SCRIPT (no shell between: the path is one argument), its standard error to
 * /dev/null if QUIET, then checks each of the N_PNG images it was to draw: gnuplot exits 0 when
 * it could not write one (a full disk, a file-size limit), so an image is taken only if it is a
 * whole PNG, its end chunk last. Returns 0, or -1 with ERR naming the script or the image and
 * why: "gnuplot failed on x.gp (exit 1)", "out/table1.png: cut at 8192 bytes: File too large". */
int gnuplot_run(const char *script, const char *const *png, int n_png, bool quiet, char *err,
                size_t errlen);

/* PATH for a gnuplot script, between single quotes: absolute (the longest part of it that is
 * there resolved by realpath, the rest appended), so that the script kept beside its plot draws
 * it again from any directory; each ' doubled, as gnuplot's single-quoted strings take it.
 * Returns 0, or -1 with ERR naming PATH. */
int gp_path(const char *path, char *out, size_t len, char *err, size_t errlen);

/* A plot's files: its gnuplot script DIR/NAME.gp, open (its temporary beside it), the image
 * DIR/NAME.png it draws, and DIR as the script quotes it (gp_path), so that the script kept
 * beside its plot draws it again from anywhere. */
struct plot_files {
    struct outfile of;
    char gp[4200], png[4200], gdir[8400];
};

/* Opens PF's script for DIR and NAME. Returns the script's file, or NULL with ERR. */
FILE *plot_script(struct plot_files *pf, const char *dir, const char *name, char *err,
                  size_t errlen);

#endif
