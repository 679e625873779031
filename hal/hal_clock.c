#include "hal_clock.h"

#include <errno.h>
#include <time.h>

uint64_t hal_mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
}

static uint64_t wall_now(void *be)
{
    (void)be;
    return hal_mono_ns();
}

static int wall_wait_until(void *be, uint64_t deadline_ns)
{
    (void)be;
    struct timespec ts = {(time_t)(deadline_ns / 1000000000ULL),
                          (long)(deadline_ns % 1000000000ULL)};
    int r;
    while ((r = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL)) == EINTR) {
    }
    return r == 0 ? 0 : -1;
}

static const struct hal_clock_ops wall_ops = {.now_ns = wall_now, .wait_until = wall_wait_until};

void hal_wall_clock_bind(struct hal *h)
{
    h->clock = (struct hal_clock){&wall_ops, NULL};
}
