/* fsutil.c - see fsutil.h. */
#define _GNU_SOURCE /* fopencookie, mkostemp */
#include "fsutil.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <spawn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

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

/* PATH with the symbolic links of its last part followed (up to 40, as the kernel does), a
 * relative link taken from the link's folder. Returns 0, or -1 (ELOOP, ENAMETOOLONG). */
static int follow_links(const char *path, char *out, size_t n)
{
    if (snprintf(out, n, "%s", path) >= (int)n) {
        errno = ENAMETOOLONG;
        return -1;
    }
    for (int hop = 0; hop < 40; hop++) {
        struct stat st;
        if (lstat(out, &st) != 0 || !S_ISLNK(st.st_mode))
            return 0;
        char link[4096];
        ssize_t k = readlink(out, link, sizeof link - 1);
        if (k < 0)
            return 0;
        link[k] = '\0';
        char next[8192];
        const char *slash = strrchr(out, '/');
        if (link[0] == '/' || !slash)
            snprintf(next, sizeof next, "%s", link);
        else
            snprintf(next, sizeof next, "%.*s/%s", (int)(slash - out), out, link);
        if (snprintf(out, n, "%s", next) >= (int)n) {
            errno = ENAMETOOLONG;
            return -1;
        }
    }
    errno = ELOOP;
    return -1;
}

/* The mode a new file gets from open(..., 0666): the umask read without changing it (umask(2)
 * would, for a moment, for every thread). */
static mode_t new_file_mode(void)
{
    mode_t mask = 022;
    FILE *f = fopen("/proc/self/status", "r");
    if (f) {
        char line[128];
        while (fgets(line, sizeof line, f))
            if (!strncmp(line, "Umask:", 6)) {
                mask = (mode_t)strtol(line + 6, NULL, 8);
                break;
            }
        fclose(f);
    }
    return 0666 & ~mask;
}

static ssize_t out_write(void *cookie, const char *buf, size_t n)
{
    struct outfile *o = cookie;
    size_t done = 0;
    if (o->trunc && !o->err && ftruncate(o->fd, 0) != 0)
        o->err = errno;
    o->trunc = false;
    while (done < n) {
        ssize_t w = write(o->fd, buf + done, n - done);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            if (!o->err)
                o->err = w < 0 ? errno : EIO;
            break;
        }
        done += (size_t)w;
    }
    /* Short: stdio marks the stream in error; the reason is kept in o->err. */
    return (ssize_t)done;
}

static int out_cookie_close(void *cookie)
{
    struct outfile *o = cookie;
    int rc = 0;
    if (o->fd >= 0 && close(o->fd) != 0) {
        if (!o->err)
            o->err = errno;
        rc = -1;
    }
    o->fd = -1;
    return rc;
}

FILE *outfile_open(struct outfile *o, const char *path, enum out_mode mode, char *err,
                   size_t errlen)
{
    memset(o, 0, sizeof *o);
    o->fd = -1;
    o->path = path;
    if (follow_links(path, o->target, sizeof o->target) != 0)
        goto fail;
    struct stat st;
    bool there = stat(o->target, &st) == 0;
    if (there && S_ISDIR(st.st_mode)) {
        errno = EISDIR;
        goto fail;
    }
    if (mode == OUT_REPLACE && (!there || S_ISREG(st.st_mode))) {
        const char *slash = strrchr(o->target, '/');
        const char *base = slash ? slash + 1 : o->target;
        int dl = slash ? (int)(slash - o->target) + 1 : 0;
        if (snprintf(o->tmp, sizeof o->tmp, "%.*s.%s.XXXXXX", dl, o->target, base) >=
            (int)sizeof o->tmp) {
            errno = ENAMETOOLONG;
            goto fail;
        }
        o->fd = mkostemp(o->tmp, O_CLOEXEC);
        if (o->fd < 0) {
            int e = errno;
            o->tmp[0] = '\0';
            /* A file that may be written in a folder that may not: in place, as before. */
            if (!(there && (e == EACCES || e == EPERM))) {
                errno = e;
                goto fail;
            }
        } else {
            /* The replacement keeps the file's mode and owner; a new one gets the umask's. */
            mode_t m = there ? st.st_mode & 07777 : new_file_mode();
            if (fchmod(o->fd, m) != 0) {
            }
            if (there && (st.st_uid != geteuid() || st.st_gid != getegid()) &&
                fchown(o->fd, st.st_uid, st.st_gid) != 0) {
            }
        }
    }
    if (o->fd < 0) {
        /* Not O_TRUNC: an output dropped before its first write (outfile_abort, the check
         * before a run) leaves the file as it was. */
        o->fd = open(o->target, O_WRONLY | O_CREAT | O_CLOEXEC, 0666);
        if (o->fd < 0)
            goto fail;
    }
    struct stat fst;
    o->sync = fstat(o->fd, &fst) == 0 && S_ISREG(fst.st_mode);
    o->trunc = o->sync && !o->tmp[0];
    cookie_io_functions_t io = {.write = out_write, .close = out_cookie_close};
    o->f = fopencookie(o, "w", io);
    if (!o->f) {
        int e = errno;
        close(o->fd);
        o->fd = -1;
        if (o->tmp[0])
            unlink(o->tmp);
        errno = e;
        goto fail;
    }
    return o->f;
fail:;
    int e = errno;
    snprintf(err, errlen, "%s: cannot write: %s", path, strerror(e));
    o->tmp[0] = '\0';
    errno = e;
    return NULL;
}

int outfile_close(struct outfile *o, char *err, size_t errlen)
{
    if (!o->f)
        return 0;
    int e = 0;
    errno = 0;
    if (o->trunc && ftruncate(o->fd, 0) != 0 && !o->err) /* nothing was written: empty */
        o->err = errno;
    o->trunc = false;
    if (fflush(o->f) != 0 || ferror(o->f))
        e = o->err ? o->err : errno ? errno : EIO;
    /* EINVAL: a file that cannot be synced, nothing to sync. */
    if (!e && o->sync && fsync(o->fd) != 0 && errno != EINVAL)
        e = errno;
    errno = 0;
    if (fclose(o->f) != 0 && !e)
        e = o->err ? o->err : errno ? errno : EIO;
    o->f = NULL;
    if (!e && o->err)
        e = o->err;
    if (!e && o->tmp[0] && rename(o->tmp, o->target) != 0) {
        e = errno;
        snprintf(err, errlen, "%s: cannot put in place: %s", o->path, strerror(e));
        unlink(o->tmp);
        o->tmp[0] = '\0';
        errno = e;
        return -1;
    }
    if (e) {
        if (o->tmp[0])
            unlink(o->tmp);
        snprintf(err, errlen, "%s: write failed: %s", o->path, strerror(e));
    }
    o->tmp[0] = '\0';
    errno = e;
    return e ? -1 : 0;
}

FILE *outfile_create(struct outfile *o, const char *path, char *err, size_t errlen)
{
    if (mkdir_parent(path, err, errlen) != 0)
        return NULL;
    return outfile_open(o, path, OUT_REPLACE, err, errlen);
}

void outfile_abort(struct outfile *o)
{
    if (o->f)
        fclose(o->f);
    o->f = NULL;
    if (o->tmp[0])
        unlink(o->tmp);
    o->tmp[0] = '\0';
}

/* The name PATH, not there yet, would have: the realpath of the longest part of it that is
 * there, then the rest, "." dropped and ".." taken off as the kernel would once it is made. */
int path_to_be(const char *path, char *out, size_t n)
{
    char p[4096];
    if (follow_links(path, p, sizeof p) != 0)
        return -1;
    char head[4096], real[PATH_MAX];
    snprintf(head, sizeof head, "%s", p);
    size_t cut = strlen(head); /* head[cut..] is the part not there */
    for (;;) {
        const char *h = cut ? head : (p[0] == '/' ? "/" : ".");
        char save = head[cut];
        head[cut] = '\0';
        bool found = realpath(h, real) != NULL;
        head[cut] = save;
        if (found)
            break;
        if (cut == 0)
            return -1;
        while (cut > 0 && head[cut - 1] != '/')
            cut--;
        while (cut > 0 && head[cut - 1] == '/')
            cut--;
    }
    if (snprintf(out, n, "%s", strcmp(real, "/") ? real : "") >= (int)n)
        return -1;
    char rest[4096];
    snprintf(rest, sizeof rest, "%s", p + cut);
    for (char *save = NULL, *c = strtok_r(rest, "/", &save); c; c = strtok_r(NULL, "/", &save)) {
        size_t k = strlen(out);
        if (!strcmp(c, "."))
            continue;
        if (!strcmp(c, "..")) {
            char *s = strrchr(out, '/');
            if (s)
                *s = '\0';
            continue;
        }
        if (snprintf(out + k, n - k, "/%s", c) >= (int)(n - k))
            return -1;
    }
    return 0;
}

int same_file(const char *a, const char *b)
{
    if (!strcmp(a, b))
        return 1;
    struct stat sa, sb;
    bool ta = stat(a, &sa) == 0, tb = stat(b, &sb) == 0;
    if (ta && tb)
        return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
    if (ta || tb)
        return 0;
    char na[4096], nb[4096];
    return path_to_be(a, na, sizeof na) == 0 && path_to_be(b, nb, sizeof nb) == 0 &&
           !strcmp(na, nb);
}

int paths_distinct(const struct named_path *p, int n, char *err, size_t errlen)
{
    for (int i = 0; i < n; i++) {
        if (!p[i].path)
            continue;
        struct stat st;
        if (stat(p[i].path, &st) == 0 && S_ISCHR(st.st_mode))
            continue;
        for (int j = i + 1; j < n; j++) {
            if (!p[j].path || !(p[i].output || p[j].output) || !same_file(p[i].path, p[j].path))
                continue;
            bool both = p[i].output && p[j].output;
            const struct named_path *out = p[i].output ? &p[i] : &p[j];
            const struct named_path *in = p[i].output ? &p[j] : &p[i];
            if (both)
                snprintf(err, errlen,
                         "%s %s and %s %s are the same file: one output would overwrite the "
                         "other",
                         p[i].opt, p[i].path, p[j].opt, p[j].path);
            else
                snprintf(err, errlen,
                         "%s %s is the same file as %s %s: the output would destroy the input",
                         out->opt, out->path, in->opt, in->path);
            return -1;
        }
    }
    return 0;
}
