/* runner.h - the fixed-step control loop: HAL read -> control step -> HAL write -> log.
 * It knows nothing of simulation: bound to the sim backend it runs in lock-step on the synthetic
 * clock; bound to real backends it is the real-time loop. No allocation, no blocking call other
 * than the clock's wait_until(). */
#ifndef RUNNER_H
#define RUNNER_H

#include <stdbool.h>
#include <stdint.h>

#include "ctl.h"
#include "hal.h"
#include "supervisor.h"

struct runner_limits {
    double max_age_load_cell_s; /* older readings are stale */
    double max_age_pressure_s;
    double max_age_speed_s;
    int overrun_fault_count;      /* consecutive overruns that fault the loop; 0 = never */
    double overrun_fault_periods; /* one cycle this many periods late faults it; 0 = never */
};

/* The cycle's timing, kept by runner_tick (plain counters, no I/O). */
struct runner_timing {
    unsigned long overruns;    /* cycles that started after their deadline had passed */
    unsigned long skipped;     /* deadlines skipped over (never caught up in a burst) */
    unsigned long consecutive; /* overruns in a row now */
    uint64_t max_late_ns;      /* the latest a cycle started after its deadline */
    bool fault;                /* latched: too many in a row, or one too late */
    const char *fault_reason;  /* "consecutive overruns" or "cycle too late", or NULL */
};

/* One timing figure's statistics: min, mean, max and a histogram in 1 us bins. */
#define RT_HIST_US 2000
struct rt_figure {
    uint64_t min_ns, max_ns;
    double sum_ns;
    unsigned long n;
    unsigned long hist[RT_HIST_US + 1]; /* [i]: i us .. i+1 us; the last: beyond */
};

struct runner_stats {
    struct rt_figure latency; /* wake-up: how late after its deadline the cycle started */
    struct rt_figure period;  /* from one cycle's start to the next */
    struct rt_figure exec;    /* the cycle's own time: read, control, write, hook */
};

void rt_figure_add(struct rt_figure *f, uint64_t ns);
/* The value (ns) below which a fraction q of the samples lie, from the histogram. */
double rt_figure_quantile(const struct rt_figure *f, double q);

/* What one cycle saw and did; handed to the hook (logging, metrics). */
struct runner_record {
    uint64_t tick;
    uint64_t t_ns;
    struct ctl_in in;
    struct ctl_out out;
    double x_c_meas_m;
    bool x_c_ok;
    int sup_state; /* enum sup_state, or -1 without a supervisor */
};

typedef void (*runner_hook_fn)(void *user, const struct runner_record *rec);

struct runner {
    struct hal *hal;
    const struct ctl_coef *coef; /* may be replaced between ticks (live tuning) */
    struct ctl_state st;
    struct runner_limits lim;
    uint64_t period_ns;
    uint64_t next_ns;
    uint64_t ticks;
    bool enabled;
    bool started; /* every configured input and the valve have been there together once */
    bool ran;     /* the loops have been enabled once (the valve under our control) */
    runner_hook_fn hook;
    void *user;
    unsigned long write_errors;
    struct runner_timing timing;
    struct runner_stats stats;
    bool keep_stats; /* the timing statistics (on by default; on a synthetic clock they say
                        nothing, and a sim without a status reader turns them off) */
    uint64_t last_wake_ns;
    struct supervisor *sup; /* NULL: none (the loop's own start and overrun rules only) */
};

void runner_init(struct runner *r, struct hal *h, const struct ctl_coef *coef,
                 const struct runner_limits *lim, runner_hook_fn hook, void *user);

/* Puts the supervisor in the loop: it judges the inputs and owns the safe states. */
void runner_set_supervisor(struct runner *r, struct supervisor *s);

/* One cycle. Returns 0, or -1 if the clock failed. A cycle that starts after its deadline is an
 * overrun: the deadlines already past are skipped (the next cycle is on the period's grid, one
 * period on), it is counted, and the loop faults (timing.fault, latched; the loops disabled, the
 * valve output tracking its actual spool) after lim.overrun_fault_count in a row or on one
 * lim.overrun_fault_periods periods late. */
int runner_tick(struct runner *r);

#endif
