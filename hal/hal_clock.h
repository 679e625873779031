/* hal_clock.h - the wall clock backend: CLOCK_MONOTONIC, deadlines slept to with
 * clock_nanosleep(TIMER_ABSTIME). The clock of every real-device run. */
#ifndef HAL_CLOCK_H
#define HAL_CLOCK_H

#include <stdint.h>

#include "hal.h"

uint64_t hal_mono_ns(void);
void hal_wall_clock_bind(struct hal *h);

#endif
