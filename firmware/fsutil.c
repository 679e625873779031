/* fsutil.c - see fsutil.h. */
#include "fsutil.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

int mkdir_p(const char *dir, char *err, size_t errlen)
{
    char p[4096];
    size_t n = strlen(dir);
    if (n == 0 || n >= sizeof p) {
        errno = n ? ENAMETOOLONG : ENOENT;
        snprintf(err, errlen, "'%s': cannot create: %s", dir, strerror(errno));
        return -1;
    }
    if (is_dir(dir))
        return 0;
    memcpy(p, dir, n + 1);
    /* Each prefix ending before a '/', then the whole path. A prefix that is there is taken as
     * it is, whatever mkdir said (EEXIST, or EACCES or EROFS above a folder that exists); one
     * that is a file fails at the next mkdir with ENOTDIR, naming the folder below it. */
    for (size_t i = 1; i <= n; i++) {
        if (i < n && (p[i] != '/' || p[i - 1] == '/'))
            continue;
        char c = p[i];
        p[i] = '\0';
        int e = mkdir(p, 0777) == 0 ? 0 : errno;
        if (e != 0 && !is_dir(p) && (e != EEXIST || i == n)) {
            if (e == EEXIST) { /* the last one: a file where the folder should be */
                errno = ENOTDIR;
                snprintf(err, errlen, "%s: %s", dir, strerror(errno));
            } else if (i == n) {
                errno = e;
                snprintf(err, errlen, "%s: cannot create: %s", dir, strerror(errno));
            } else {
                errno = e;
                snprintf(err, errlen, "%s: cannot create %s: %s", dir, p, strerror(errno));
            }
            return -1;
        }
        p[i] = c;
    }
    return 0;
}

int mkdir_parent(const char *path, char *err, size_t errlen)
{
    const char *slash = strrchr(path, '/');
    if (!slash)
        return 0;
    char d[4096];
    size_t n = (size_t)(slash - path);
    if (n == 0)
        return 0; /* the root */
    if (n >= sizeof d) {
        errno = ENAMETOOLONG;
        snprintf(err, errlen, "%s: cannot create its folder: %s", path, strerror(errno));
        return -1;
    }
    memcpy(d, path, n);
    d[n] = '\0';
    char why[4400];
    if (mkdir_p(d, why, sizeof why) == 0)
        return 0;
    int e = errno;
    snprintf(err, errlen, "%s: %s", path, why);
    errno = e;
    return -1;
}
