/* rt.h - the real-time set-up of the loop's process: SCHED_FIFO at rt.priority, CPU affinity
 * (rt.cpu), mlockall with the stack and the heap prefaulted (rt.lock_memory), so that the cycle
 * after start neither allocates nor page-faults. Without the privilege for FIFO it says so and
 * runs as an ordinary process, or refuses (rt.require). */
#ifndef RT_H
#define RT_H

#include <stdbool.h>
#include <stddef.h>

struct rt_cfg {
    int policy;   /* 0 other, 1 fifo */
    int priority; /* 1..99 */
    int cpu;      /* -1: any */
    bool lock_memory;
    bool require; /* refuse to run without what was asked */
};

/* Applies cfg to the calling thread and the process. Returns 0 (what it did, or could not, in
 * msg) or -1 if cfg.require and something asked for could not be had (msg says what). */
int rt_setup(const struct rt_cfg *cfg, char *msg, size_t msglen);

/* Minor and major page faults of the calling thread so far. */
void rt_page_faults(unsigned long *minor, unsigned long *major);

#endif
