/* rt.h - the real-time set-up of the loop's process: SCHED_FIFO at rt.priority, CPU affinity
 * (rt.cpu), mlockall with the stack and the heap prefaulted (rt.lock_memory), so that the cycle
 * after start neither allocates nor page-faults. Without the privilege for FIFO it says so and
 * runs as an ordinary process, or refuses (rt.require).
 *
 * Only the loop's thread is real-time. Every other thread (Modbus I/O, the event logger, the
 * command socket, the HMI, sd_notify's) is SCHED_OTHER at priority 0 on the process's CPUs less
 * the loop's (rt.cpu, when there is another): rt_thread_create starts a thread so, and rt_setup
 * puts every thread that is already there so. */
#ifndef RT_H
#define RT_H

#include <pthread.h>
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

/* pthread_create for a thread that is not the loop: SCHED_OTHER, priority 0, explicitly (not
 * inherited from its creator), on the ordinary CPUs once rt_setup has run (before it, its
 * creator's; rt_setup moves it then), named NAME (at most 15 characters, as /proc shows it).
 * Returns 0 or pthread_create's error number. */
int rt_thread_create(pthread_t *th, const char *name, void *(*fn)(void *), void *arg);

/* The CPUs the ordinary threads run on, as a list ("0", "0,2-3"); "" before rt_setup. */
void rt_ordinary_cpus(char *buf, size_t len);

/* Minor and major page faults of the calling thread so far. */
void rt_page_faults(unsigned long *minor, unsigned long *major);

#endif
