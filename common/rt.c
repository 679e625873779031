/* rt.c - see rt.h. */
#define _GNU_SOURCE
#include "rt.h"

#include <dirent.h>
#include <errno.h>
#include <malloc.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#define PREFAULT_STACK (512 * 1024)
#define PREFAULT_HEAP  (8 * 1024 * 1024)

static void add(char *msg, size_t len, const char *text)
{
    size_t n = strlen(msg);
    snprintf(msg + n, len - n, "%s%s", n ? "; " : "", text);
}

/* The CPUs of the threads that are not the loop, set by rt_setup. */
static pthread_mutex_t ordinary_mu = PTHREAD_MUTEX_INITIALIZER;
static cpu_set_t ordinary_set;
static bool ordinary_valid;

static void cpu_list(const cpu_set_t *set, char *buf, size_t len)
{
    buf[0] = '\0';
    for (int c = 0; c < CPU_SETSIZE; c++) {
        if (!CPU_ISSET(c, set))
            continue;
        int e = c;
        while (e + 1 < CPU_SETSIZE && CPU_ISSET(e + 1, set))
            e++;
        size_t n = strlen(buf);
        if (e == c)
            snprintf(buf + n, len - n, "%s%d", n ? "," : "", c);
        else
            snprintf(buf + n, len - n, "%s%d-%d", n ? "," : "", c, e);
        c = e;
    }
}

void rt_ordinary_cpus(char *buf, size_t len)
{
    pthread_mutex_lock(&ordinary_mu);
    if (ordinary_valid)
        cpu_list(&ordinary_set, buf, len);
    else if (len)
        buf[0] = '\0';
    pthread_mutex_unlock(&ordinary_mu);
}

int rt_thread_create(pthread_t *th, const char *name, void *(*fn)(void *), void *arg)
{
    pthread_attr_t a;
    int rc = pthread_attr_init(&a);
    if (rc != 0)
        return rc;
    struct sched_param sp = {.sched_priority = 0};
    if ((rc = pthread_attr_setinheritsched(&a, PTHREAD_EXPLICIT_SCHED)) == 0 &&
        (rc = pthread_attr_setschedpolicy(&a, SCHED_OTHER)) == 0 &&
        (rc = pthread_attr_setschedparam(&a, &sp)) == 0) {
        pthread_mutex_lock(&ordinary_mu);
        cpu_set_t set = ordinary_set;
        bool valid = ordinary_valid;
        pthread_mutex_unlock(&ordinary_mu);
        if (valid)
            rc = pthread_attr_setaffinity_np(&a, sizeof set, &set);
        if (rc == 0)
            rc = pthread_create(th, &a, fn, arg);
    }
    pthread_attr_destroy(&a);
    if (rc == 0 && name)
        pthread_setname_np(*th, name);
    return rc;
}

/* Every thread of the process but the caller to SCHED_OTHER, priority 0, on set: the threads
 * started before the set-up (they inherited their creator's CPUs, or its policy if systemd's
 * CPUSchedulingPolicy= made the process real-time). Returns how many threads were moved; *failed
 * counts those that refused (a thread that ended meanwhile is not one). */
static int ordinary_others(const cpu_set_t *set, int *failed)
{
    *failed = 0;
    DIR *d = opendir("/proc/self/task");
    if (!d) {
        (*failed)++;
        return 0;
    }
    pid_t self = gettid();
    int moved = 0;
    struct dirent *e;
    struct sched_param sp = {.sched_priority = 0};
    while ((e = readdir(d)) != NULL) {
        char *end;
        long tid = strtol(e->d_name, &end, 10);
        if (*end || end == e->d_name || tid <= 0 || (pid_t)tid == self)
            continue;
        if (sched_setscheduler((pid_t)tid, SCHED_OTHER, &sp) != 0 ||
            sched_setaffinity((pid_t)tid, sizeof *set, set) != 0) {
            if (errno != ESRCH)
                (*failed)++;
            continue;
        }
        moved++;
    }
    closedir(d);
    return moved;
}

#if !defined(__SANITIZE_ADDRESS__)
/* Touch the stack the loop will use, so its pages are there (and locked) before the start. */
static void __attribute__((noinline)) prefault_stack(void)
{
    volatile unsigned char buf[PREFAULT_STACK];
    for (size_t i = 0; i < sizeof buf; i += 4096)
        buf[i] = 0;
}
#endif

int rt_setup(const struct rt_cfg *c, char *msg, size_t len)
{
    char t[200];
    int refused = 0;
    msg[0] = '\0';
    /* The other threads get the process's CPUs less the loop's, unless that leaves none. */
    cpu_set_t all, others;
    CPU_ZERO(&all);
    if (sched_getaffinity(0, sizeof all, &all) != 0)
        for (long k = 0, n = sysconf(_SC_NPROCESSORS_ONLN); k < n && k < CPU_SETSIZE; k++)
            CPU_SET((int)k, &all);
    others = all;
    if (c->cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(c->cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            snprintf(t, sizeof t, "rt.cpu %d: %s", c->cpu, strerror(errno));
            add(msg, len, t);
            refused |= c->require;
        } else {
            snprintf(t, sizeof t, "on CPU %d", c->cpu);
            add(msg, len, t);
            if (c->cpu < CPU_SETSIZE && CPU_ISSET(c->cpu, &others) && CPU_COUNT(&others) > 1)
                CPU_CLR(c->cpu, &others);
        }
    }
#if defined(__SANITIZE_ADDRESS__)
    if (c->lock_memory) {
        add(msg, len, "memory not locked: an AddressSanitizer build (its shadow is terabytes)");
    }
#else
    if (c->lock_memory) {
        /* No trimming and no mmap'ed chunks: freed memory stays with the process, locked. */
        mallopt(M_TRIM_THRESHOLD, -1);
        mallopt(M_MMAP_MAX, 0);
        if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
            snprintf(t, sizeof t, "mlockall: %s (LimitMEMLOCK=infinity, or run as root)",
                     strerror(errno));
            add(msg, len, t);
            refused |= c->require;
        } else {
            prefault_stack();
            unsigned char *p = malloc(PREFAULT_HEAP);
            if (p) {
                memset(p, 0, PREFAULT_HEAP);
                free(p);
            }
            add(msg, len, "memory locked, stack and heap prefaulted");
        }
    }
#endif
    if (c->policy == 1) {
        struct sched_param sp = {.sched_priority = c->priority};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            snprintf(t, sizeof t,
                     "SCHED_FIFO %d: %s (needs CAP_SYS_NICE or root; running as an ordinary "
                     "process)",
                     c->priority, strerror(errno));
            add(msg, len, t);
            refused |= c->require;
        } else {
            snprintf(t, sizeof t, "SCHED_FIFO priority %d", c->priority);
            add(msg, len, t);
        }
    }
    if (!msg[0])
        add(msg, len, "an ordinary process (rt.policy other, rt.lock_memory off)");
    pthread_mutex_lock(&ordinary_mu);
    ordinary_set = others;
    ordinary_valid = true;
    pthread_mutex_unlock(&ordinary_mu);
    int failed;
    int moved = ordinary_others(&others, &failed);
    char cpus[128];
    cpu_list(&others, cpus, sizeof cpus);
    snprintf(t, sizeof t, "the other threads SCHED_OTHER on CPU%s %s (%d now%s)",
             strchr(cpus, ',') || strchr(cpus, '-') ? "s" : "", cpus, moved,
             failed ? ", some refused" : "");
    add(msg, len, t);
    return refused ? -1 : 0;
}

void rt_page_faults(unsigned long *minor, unsigned long *major)
{
    struct rusage u;
    getrusage(RUSAGE_THREAD, &u);
    *minor = (unsigned long)u.ru_minflt;
    *major = (unsigned long)u.ru_majflt;
}
