/* pq_valve.h - the on-board pressure controller of a p/Q proportional valve (CiA 408 control mode
 * 5, "p/Q control"): the electronics a valve such as Moog's ACV carries, closing the pressure
 * loop next to its own transducer at its own rate, with the spool set-point from the bus as a
 * flow limit. What the valve's commissioning software shows: the proportional gain with its
 * first-order lag (0x2304, 0x230E), the integrator with its output limits (0x2305, 0x231A/B), the
 * derivative of the actual pressure with its filter (0x2308, 0x2309), the transducer's range
 * and filter. The loop here is that structure; its values are this accumulator's.
 *
 * Pure: a step of dt_s (the valve's own period) from the set-point, the flow limit and what the
 * transducer reads to the spool command; no I/O. The plant simulation calls it between its own
 * steps at the valve's rate. */
#ifndef PQ_VALVE_H
#define PQ_VALVE_H

#include <stddef.h>
#include <stdbool.h>

struct pqv_params {
    double rate_hz;     /* the electronics' loop rate */
    double kp_per_pa;   /* spool fraction per Pa of pressure error */
    double kp_lag_s;    /* first-order lag on the proportional part (0: none) */
    double ki_per_pa_s; /* spool fraction per Pa s */
    double kd_s_per_pa; /* spool fraction per Pa/s of the actual pressure's rate (damping) */
    double kd_lag_s;    /* the derivative's filter */
    double range_pa;    /* the transducer reads 0 .. range_pa in 16384 increments */
    double filter_hz;   /* the transducer signal's first-order filter (0: none) */
    double noise_pa;    /* the transducer's noise, standard deviation (the simulator adds it) */
};

struct pqv_state {
    double p_f;    /* the transducer's filtered reading */
    double p_part; /* the proportional part after its lag */
    double integ;  /* the integrator's output */
    double d_part; /* the derivative part */
    double p_last; /* last filtered reading, for the derivative */
    double u;      /* last spool command */
    bool primed;
};

/* 0, or -1 with a message naming the value and its limit. */
int pqv_params_check(const struct pqv_params *p, char *err, size_t errlen);
/* The loop taking over a spool at spool_now with the pressure at p_pa: the integrator preloaded
 * with the spool (bumpless, as the valve's integrator preload is for). */
void pqv_start(struct pqv_state *s, double p_pa, double spool_now);
/* What the transducer reports of a true pressure: clamped to its range, in its increments. */
double pqv_transducer(const struct pqv_params *p, double p_true_pa);
/* One period: the spool command, within +-q_limit (0..1; 0 closes the spool). The set-point is
 * taken as the valve holds it: clamped to the range, in the transducer's increments. */
double pqv_step(const struct pqv_params *p, struct pqv_state *s, double p_set_pa, double q_limit,
                double p_true_pa, double dt_s);

#endif
