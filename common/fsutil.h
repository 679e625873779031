/* fsutil.h - the outputs: the folders they go into, the files written and checked, the plots
 * gnuplot draws, and the refusal of two paths that are one file. */
#ifndef FSUTIL_H
#define FSUTIL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

/* Creates the folder DIR and its missing parents, as `mkdir -p` does (mode 0777 less the
 * umask); a folder that is there already is fine. Returns 0, or -1 with errno set and ERR
 * naming the folder that could not be made and why: "out/paper: cannot create: Permission
 * denied", "a/b/c: cannot create a/b: Not a directory", "a_file: Not a directory". */
int mkdir_p(const char *dir, char *err, size_t errlen);

/* mkdir_p of the folder that the file PATH goes into (nothing for a bare file name). ERR names
 * the file, then as above: "out/x.csv: out: cannot create: Permission denied". */
int mkdir_parent(const char *path, char *err, size_t errlen);

/* How an output is written. OUT_REPLACE: a whole file, written to a temporary file beside it
 * and renamed over PATH only once every write, the flush, the fsync and the close succeeded, so
 * a failure (a full disk, a file-size limit) leaves PATH as it was, never cut. OUT_STREAM: a
 * log written while the work runs, in place, so that a killed run keeps what it wrote. Either
 * way a PATH that is there and is not a regular file (a device, a FIFO, /dev/stdout) is written
 * in place, and a symbolic link is followed (its target is written, the link kept). */
enum out_mode { OUT_REPLACE, OUT_STREAM };

struct outfile {
    FILE *f;
    const char *path;  /* as given, for messages */
    char target[4096]; /* the file the temporary is renamed over */
    char tmp[4200];    /* the temporary; "" when written in place */
    int fd;
    int err;    /* the first write's or the close's errno; 0 */
    bool sync;  /* a regular file: fsync'ed before it is closed */
    bool trunc; /* written in place: truncated at the first write or the close, not before */
};

/* Opens PATH for writing. Returns the stream (for fprintf and the like), or NULL with errno
 * set and ERR "PATH: cannot write: <reason>". O must stay where it is until outfile_close. */
FILE *outfile_open(struct outfile *o, const char *path, enum out_mode mode, char *err,
                   size_t errlen);
/* Flushes, fsyncs, closes and (OUT_REPLACE) renames into place. Returns 0, or -1 with errno set
 * and ERR "PATH: write failed: <reason of the first failure>"; the temporary is removed. */
int outfile_close(struct outfile *o, char *err, size_t errlen);
/* outfile_open(OUT_REPLACE) after PATH's folder is made (mkdir_parent): a file written where
 * the user asked, into a folder not there yet. NULL with ERR. */
FILE *outfile_create(struct outfile *o, const char *path, char *err, size_t errlen);

/* Closes without keeping: the temporary is removed, PATH is left as it was. */
void outfile_abort(struct outfile *o);

/* The name PATH, not there yet, would have: the realpath of the longest part of it that is
 * there, then the rest, "." dropped and ".." taken off as the kernel would once it is made.
 * Returns 0, or -1 with errno. */
int path_to_be(const char *path, char *out, size_t n);

/* 1 when A and B name one file: the same name; for files that are there, the same device and
 * inode (a hard link, a symbolic link, ./x and x); for files not there yet, the same name once
 * the folder is resolved (realpath of the longest part that is there). Else 0. */
int same_file(const char *a, const char *b);

/* A path the command reads (an input) or writes (an output), and the option that gave it. */
struct named_path {
    const char *opt;
    const char *path; /* NULL: not given, skipped */
    bool output;
};

/* 0 when no output among the N paths is the same file as another of them (an output or an
 * input). Else -1 with ERR naming both options and paths: "--csv run.x and --summary-json
 * ./run.x are the same file: one output would overwrite the other". Character devices
 * (/dev/null, a terminal) are not files that can be overwritten: they are let through. */
int paths_distinct(const struct named_path *p, int n, char *err, size_t errlen);

#endif
