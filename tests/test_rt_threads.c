/* Only the loop is real-time. After rt_setup the calling thread (the loop) is SCHED_FIFO at
 * rt.priority on rt.cpu, and every other thread is SCHED_OTHER at priority 0 on the process's
 * CPUs less the loop's: one started before the set-up with a plain pthread_create (the sweep
 * moves it), one started before it with rt_thread_create, and one started after it, from the
 * real-time thread, with rt_thread_create. Read back with sched_getscheduler, sched_getparam and
 * sched_getaffinity on each thread id. A plain pthread_create from the real-time thread inherits
 * its policy and CPU (why the helper exists). Without the privilege for SCHED_FIFO (not root,
 * no CAP_SYS_NICE) the FIFO half is skipped with a message and the ordinary threads checked. */
#define _GNU_SOURCE
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "check.h"
#include "rt.h"

struct worker {
    atomic_int tid; /* 0 until the thread runs */
    pthread_t th;
};

static atomic_bool stop;

static void *work(void *arg)
{
    struct worker *w = arg;
    atomic_store(&w->tid, (int)gettid());
    while (!atomic_load(&stop)) {
        struct timespec ts = {0, 1000000L};
        nanosleep(&ts, NULL);
    }
    return NULL;
}

static pid_t tid_of(struct worker *w)
{
    for (int k = 0; k < 5000 && atomic_load(&w->tid) == 0; k++) {
        struct timespec ts = {0, 1000000L};
        nanosleep(&ts, NULL);
    }
    return (pid_t)atomic_load(&w->tid);
}

static void list(const cpu_set_t *s, char *buf, size_t len)
{
    buf[0] = '\0';
    for (int c = 0; c < CPU_SETSIZE; c++)
        if (CPU_ISSET(c, s)) {
            size_t n = strlen(buf);
            snprintf(buf + n, len - n, "%s%d", n ? " " : "", c);
        }
}

/* The thread's policy, priority and CPUs, printed and checked against the expected ones. */
static void check(const char *what, pid_t tid, int policy, int prio, const cpu_set_t *cpus)
{
    struct sched_param sp;
    cpu_set_t got;
    int pol = sched_getscheduler(tid);
    assert_int_equal(sched_getparam(tid, &sp), 0);
    assert_int_equal(sched_getaffinity(tid, sizeof got, &got), 0);
    char g[256], w[256];
    list(&got, g, sizeof g);
    list(cpus, w, sizeof w);
    print_message("%-40s tid %d: %s priority %d, CPUs %s\n", what, (int)tid,
                  pol == SCHED_FIFO    ? "SCHED_FIFO"
                  : pol == SCHED_OTHER ? "SCHED_OTHER"
                                       : "another policy",
                  sp.sched_priority, g);
    assert_int_equal(pol, policy);
    assert_int_equal(sp.sched_priority, prio);
    assert_string_equal(g, w);
}

static void test_only_the_loop_is_real_time(void **st)
{
    (void)st;
    cpu_set_t all;
    assert_int_equal(sched_getaffinity(0, sizeof all, &all), 0);
    int last = -1;
    for (int c = 0; c < CPU_SETSIZE; c++)
        if (CPU_ISSET(c, &all))
            last = c;
    cpu_set_t loop, others = all;
    CPU_ZERO(&loop);
    CPU_SET(last, &loop);
    if (CPU_COUNT(&all) > 1)
        CPU_CLR(last, &others);
    else
        print_message("one CPU: the ordinary threads share it with the loop\n");

    static struct worker before_plain, before_rt, after_rt, after_plain;
    assert_int_equal(pthread_create(&before_plain.th, NULL, work, &before_plain), 0);
    assert_int_equal(rt_thread_create(&before_rt.th, "accum-before", work, &before_rt), 0);
    tid_of(&before_plain);
    tid_of(&before_rt);
    char cpus[64];
    rt_ordinary_cpus(cpus, sizeof cpus);
    assert_string_equal(cpus, "");

    struct rt_cfg c = {.policy = 1, .priority = 80, .cpu = last, .lock_memory = false};
    char msg[512];
    assert_int_equal(rt_setup(&c, msg, sizeof msg), 0);
    print_message("rt_setup: %s\n", msg);
    bool fifo = sched_getscheduler(0) == SCHED_FIFO;
    if (!fifo)
        print_message("SCHED_FIFO not granted here (needs root or CAP_SYS_NICE): the loop's "
                      "policy is not checked, the ordinary threads are\n");
    assert_int_equal(rt_thread_create(&after_rt.th, "accum-after", work, &after_rt), 0);
    assert_int_equal(pthread_create(&after_plain.th, NULL, work, &after_plain), 0);

    if (fifo)
        check("the loop (rt_setup's caller)", gettid(), SCHED_FIFO, 80, &loop);
    else
        check("the loop (rt_setup's caller), ordinary", gettid(), SCHED_OTHER, 0, &loop);
    check("pthread_create before the set-up", tid_of(&before_plain), SCHED_OTHER, 0, &others);
    check("rt_thread_create before the set-up", tid_of(&before_rt), SCHED_OTHER, 0, &others);
    check("rt_thread_create after, from the loop", tid_of(&after_rt), SCHED_OTHER, 0, &others);
    if (fifo)
        check("pthread_create after, from the loop", tid_of(&after_plain), SCHED_FIFO, 80, &loop);

    /* rt_ordinary_cpus as a list with ranges: "0", "0-2,4". */
    char want[256] = "";
    for (int k = 0; k < CPU_SETSIZE; k++) {
        if (!CPU_ISSET(k, &others))
            continue;
        int e = k;
        while (e + 1 < CPU_SETSIZE && CPU_ISSET(e + 1, &others))
            e++;
        size_t n = strlen(want);
        if (e == k)
            snprintf(want + n, sizeof want - n, "%s%d", n ? "," : "", k);
        else
            snprintf(want + n, sizeof want - n, "%s%d-%d", n ? "," : "", k, e);
        k = e;
    }
    rt_ordinary_cpus(cpus, sizeof cpus);
    print_message("rt_ordinary_cpus: %s\n", cpus);
    assert_string_equal(cpus, want);

    /* The name, as /proc shows it. */
    char path[96], name[32] = "";
    snprintf(path, sizeof path, "/proc/self/task/%d/comm", (int)tid_of(&after_rt));
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    assert_non_null(fgets(name, sizeof name, f));
    fclose(f);
    assert_string_equal(name, "accum-after\n");

    atomic_store(&stop, true);
    pthread_join(before_plain.th, NULL);
    pthread_join(before_rt.th, NULL);
    pthread_join(after_rt.th, NULL);
    pthread_join(after_plain.th, NULL);
    struct sched_param sp = {.sched_priority = 0};
    sched_setscheduler(0, SCHED_OTHER, &sp);
    sched_setaffinity(0, sizeof all, &all);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_only_the_loop_is_real_time),
    };
    return accum_run_tests(tests, NULL, NULL);
}
