/* The control step and the whole loop tick, the flight recorder's row copy with it, allocate
 * nothing: malloc, calloc, realloc and free are wrapped at link time and counted. After the
 * real-time set-up (memory locked, stack and heap prefaulted) the loop takes no page fault
 * either. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "ctl.h"
#include "hal_sim.h"
#include "params.h"
#include "recorder.h"
#include "rt.h"
#include "runner.h"
#include "sim_fixture.h"

static volatile unsigned long n_alloc;
static volatile int counting;

void *__real_malloc(size_t n);
void *__real_calloc(size_t a, size_t b);
void *__real_realloc(void *p, size_t n);
void __real_free(void *p);
void *__wrap_malloc(size_t n);
void *__wrap_calloc(size_t a, size_t b);
void *__wrap_realloc(void *p, size_t n);
void __wrap_free(void *p);

void *__wrap_malloc(size_t n)
{
    if (counting)
        n_alloc++;
    return __real_malloc(n);
}
void *__wrap_calloc(size_t a, size_t b)
{
    if (counting)
        n_alloc++;
    return __real_calloc(a, b);
}
void *__wrap_realloc(void *p, size_t n)
{
    if (counting)
        n_alloc++;
    return __real_realloc(p, n);
}
void __wrap_free(void *p)
{
    if (counting)
        n_alloc++;
    __real_free(p);
}

static struct accum_config cfg;

static void test_wrap_counts(void **st)
{
    (void)st;
    /* The counter sees an allocation when there is one, so a zero below means something. */
    counting = 1;
    void *p = malloc(16);
    free(p);
    counting = 0;
    assert_true(n_alloc == 2);
    n_alloc = 0;
}

static void test_ctl_step_allocates_nothing(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    for (int strat = 0; strat < CTL_STRATEGY_COUNT; strat++) {
        struct ctl_coef c = cfg.ctl;
        c.strategy = strat;
        struct ctl_state s;
        ctl_init(&s);
        struct ctl_out out;
        n_alloc = 0;
        counting = 1;
        for (int i = 0; i < 20000; i++) {
            struct ctl_in in = {.t_meas_n = 5000 + (i % 7),
                                .t_ok = (i % 100) != 0,
                                .p_meas_pa = 5.3e6 + (i % 13) * 100,
                                .p_ok = true,
                                .v_p_mps = 2.85,
                                .v_e_mps = 2.85 - (i % 1000) * 1e-3,
                                .v_p_ref_mps = 2.85,
                                .v_e_ref_mps = 2.8,
                                .v_ref_ok = true,
                                .enable = i > 10,
                                .spool_track = 0.0};
            ctl_step(&c, &s, &in, &out);
        }
        counting = 0;
        assert_true(n_alloc == 0);
    }
}

/* The loop's hook with the flight recorder in it (user: the recorder, or NULL): its row copied
 * in every tick is part of the loop that must not allocate or fault. */
static void hook(void *user, const struct runner_record *rec)
{
    if (user) {
        struct rec_row row;
        rec_row_loop(&row, rec, (double)rec->t_ns * 1e-9);
        recorder_push(user, &row, rec->t_ns);
    }
}

static struct recorder recd;

static void recorder_start(void)
{
    char err[256];
    struct recorder_cfg rc = {.seconds_s = 60, .after_s = 2, .dir = ""};
    assert_int_equal(recorder_init(&recd, &rc, cfg.hal.tick_s, NULL, NULL, err, sizeof err), 0);
}

static void test_loop_tick_allocates_nothing(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    struct profile pr;
    fx_roll_change(&cfg, &pr);
    struct hal h;
    struct hal_sim *hs = fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, 5.378e6, &h);
    struct runner r;
    struct runner_limits lim = {
        .max_age_load_cell_s = 0.1, .max_age_pressure_s = 0.02, .max_age_speed_s = 0.1};
    recorder_start();
    runner_init(&r, &h, &cfg.ctl, &lim, hook, &recd);
    n_alloc = 0;
    counting = 1;
    for (int i = 0; i < 10000; i++) /* through the start of the roll change */
        assert_int_equal(runner_tick(&r), 0);
    counting = 0;
    assert_true(n_alloc == 0);
    assert_true(recorder_head(&recd) == 10000);
    recorder_close(&recd);
    hal_sim_destroy(hs);
}

/* After start (the real-time set-up, then a second of warm-up), 10,000 cycles of the loop:
 * no allocation and no page fault. Under AddressSanitizer mlockall would lock its shadow
 * memory (terabytes), so there the memory is not locked and only the prefaulting stands. */
static void test_no_page_faults_after_start(void **st)
{
    (void)st;
    char msg[512];
    fx_config(&cfg, NULL);
    struct rt_cfg rc = {.policy = 0, .cpu = -1, .lock_memory = true};
#if defined(__SANITIZE_ADDRESS__)
    rc.lock_memory = false;
#endif
    recorder_start(); /* before the set-up, as accumctl run starts it */
    assert_int_equal(rt_setup(&rc, msg, sizeof msg), 0);
    print_message("rt_setup: %s\n", msg);
    struct profile pr;
    fx_roll_change(&cfg, &pr);
    struct hal h;
    struct hal_sim *hs = fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, 5.378e6, &h);
    static struct runner r;
    struct runner_limits lim = {
        .max_age_load_cell_s = 0.1, .max_age_pressure_s = 0.02, .max_age_speed_s = 0.1};
    runner_init(&r, &h, &cfg.ctl, &lim, hook, &recd);
    for (int i = 0; i < 1000; i++) /* the first second */
        assert_int_equal(runner_tick(&r), 0);
    unsigned long mn0, mj0, mn1, mj1;
    rt_page_faults(&mn0, &mj0);
    n_alloc = 0;
    counting = 1;
    for (int i = 0; i < 10000; i++) /* through the roll change's start */
        assert_int_equal(runner_tick(&r), 0);
    counting = 0;
    rt_page_faults(&mn1, &mj1);
    print_message("10,000 cycles: %lu allocations, %lu minor and %lu major page faults\n",
                  (unsigned long)n_alloc, mn1 - mn0, mj1 - mj0);
    assert_true(n_alloc == 0);
    assert_true(mn1 - mn0 == 0);
    assert_true(mj1 - mj0 == 0);
    recorder_close(&recd);
    hal_sim_destroy(hs);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wrap_counts),
        cmocka_unit_test(test_ctl_step_allocates_nothing),
        cmocka_unit_test(test_loop_tick_allocates_nothing),
        cmocka_unit_test(test_no_page_faults_after_start),
    };
    return accum_run_tests(tests, NULL, NULL);
}
