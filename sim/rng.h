/* rng.h - a small seeded generator (xoshiro256**, seeded by splitmix64) so that sensor noise is
 * the same on every run with the same seed, on every machine. */
#ifndef RNG_H
#define RNG_H

#include <stdint.h>

struct rng {
    uint64_t s[4];
    double spare;
    int has_spare;
};

void rng_seed(struct rng *r, uint64_t seed);
uint64_t rng_next(struct rng *r);
double rng_uniform(struct rng *r); /* [0, 1) */
double rng_gauss(struct rng *r);   /* standard normal */

#endif
