/* fsutil.h - the folders that outputs go into. */
#ifndef FSUTIL_H
#define FSUTIL_H

#include <stddef.h>

/* Creates the folder DIR and its missing parents, as `mkdir -p` does (mode 0777 less the
 * umask); a folder that is there already is fine. Returns 0, or -1 with errno set and ERR
 * naming the folder that could not be made and why: "out/paper: cannot create: Permission
 * denied", "a/b/c: cannot create a/b: Not a directory", "a_file: Not a directory". */
int mkdir_p(const char *dir, char *err, size_t errlen);

/* mkdir_p of the folder that the file PATH goes into (nothing for a bare file name). ERR names
 * the file, then as above: "out/x.csv: out: cannot create: Permission denied". */
int mkdir_parent(const char *path, char *err, size_t errlen);

#endif
