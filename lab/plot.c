/* plot.c - see plot.h. */
#define _GNU_SOURCE /* posix_spawn_file_actions_addopen with O_CLOEXEC as fsutil.c had it */
#include "plot.h"

#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fsutil.h"

extern char **environ;

/* 0 when PATH is a whole PNG: the signature first, the IEND chunk (its length 0, its CRC)
 * last. Else -1 with ERR. */
static int png_whole(const char *path, char *err, size_t errlen)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char iend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "%s: not drawn by gnuplot: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(fd);
        return 0; /* a device or a FIFO: nothing to read back */
    }
    unsigned char head[8], tail[12];
    bool whole = st.st_size >= 20 && pread(fd, head, 8, 0) == 8 && !memcmp(head, sig, 8) &&
                 pread(fd, tail, 12, st.st_size - 12) == 12 && !memcmp(tail, iend, 12);
    close(fd);
    if (whole)
        return 0;
    /* Cut where the file-size limit is: that is why (gnuplot does not say). */
    struct rlimit rl;
    if (getrlimit(RLIMIT_FSIZE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY &&
        (uintmax_t)st.st_size >= (uintmax_t)rl.rlim_cur)
        snprintf(err, errlen, "%s: cut at %lld bytes: %s (the file-size limit)", path,
                 (long long)st.st_size, strerror(EFBIG));
    else
        snprintf(err, errlen,
                 "%s: not a whole PNG (%lld bytes, no end chunk): gnuplot could not "
                 "write it (a full disk?)",
                 path, (long long)st.st_size);
    return -1;
}

int gnuplot_run(const char *script, const char *const *png, int n_png, bool quiet, char *err,
                size_t errlen)
{
    posix_spawn_file_actions_t fa;
    if (posix_spawn_file_actions_init(&fa) != 0) {
        snprintf(err, errlen, "gnuplot %s: cannot start: %s", script, strerror(errno));
        return -1;
    }
    if (quiet)
        posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    char *argv[] = {"gnuplot", (char *)script, NULL};
    pid_t pid;
    int rc = posix_spawnp(&pid, "gnuplot", &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
        snprintf(err, errlen,
                 "gnuplot %s: cannot start: %s; is gnuplot installed (Debian: gnuplot-nox)?",
                 script, strerror(rc));
        return -1;
    }
    int st;
    while (waitpid(pid, &st, 0) < 0)
        if (errno != EINTR) {
            snprintf(err, errlen, "gnuplot %s: %s", script, strerror(errno));
            return -1;
        }
    if (WIFSIGNALED(st)) {
        snprintf(err, errlen, "gnuplot failed on %s: killed by signal %d (%s)", script,
                 WTERMSIG(st), strsignal(WTERMSIG(st)));
        return -1;
    }
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        int x = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
        snprintf(err, errlen, "gnuplot failed on %s (exit %d)%s", script, x,
                 x == 127 ? "; is gnuplot installed (Debian: gnuplot-nox)?" : "");
        return -1;
    }
    for (int i = 0; i < n_png; i++)
        if (png_whole(png[i], err, errlen) != 0)
            return -1;
    return 0;
}

int gp_path(const char *path, char *out, size_t len, char *err, size_t errlen)
{
    char abs[4096];
    if (path_to_be(path, abs, sizeof abs) != 0) {
        snprintf(err, errlen, "%s: cannot resolve for the plot's script: %s", path,
                 strerror(errno ? errno : ENAMETOOLONG));
        return -1;
    }
    if (!abs[0])
        snprintf(abs, sizeof abs, "/");
    size_t k = 0;
    for (const char *c = abs; *c; c++) {
        if (k + 3 > len) {
            snprintf(err, errlen, "%s: too long for the plot's script", path);
            return -1;
        }
        if (*c == '\'')
            out[k++] = '\''; /* gnuplot's single-quoted string: '' is one ' */
        out[k++] = *c;
    }
    out[k] = '\0';
    return 0;
}

FILE *plot_script(struct plot_files *pf, const char *dir, const char *name, char *err,
                  size_t errlen)
{
    snprintf(pf->gp, sizeof pf->gp, "%s/%s.gp", dir, name);
    snprintf(pf->png, sizeof pf->png, "%s/%s.png", dir, name);
    if (gp_path(dir, pf->gdir, sizeof pf->gdir, err, errlen) != 0)
        return NULL;
    return outfile_open(&pf->of, pf->gp, OUT_REPLACE, err, errlen);
}
