/* rt.c - see rt.h. */
#define _GNU_SOURCE
#include "rt.h"

#include <errno.h>
#include <malloc.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/resource.h>

#define PREFAULT_STACK (512 * 1024)
#define PREFAULT_HEAP  (8 * 1024 * 1024)

static void add(char *msg, size_t len, const char *text)
{
    size_t n = strlen(msg);
    snprintf(msg + n, len - n, "%s%s", n ? "; " : "", text);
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
    return refused ? -1 : 0;
}

void rt_page_faults(unsigned long *minor, unsigned long *major)
{
    struct rusage u;
    getrusage(RUSAGE_THREAD, &u);
    *minor = (unsigned long)u.ru_minflt;
    *major = (unsigned long)u.ru_majflt;
}
