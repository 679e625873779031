/* sim_fixture.h - the set-up the tests of simulated runs share: a configuration from the
 * defaults (or a preset) and assignments, a run of the sim on it, and the sim HAL on a profile
 * for the loop's runner. Each step fails the test (fail_msg) with the message of whatever was
 * refused, so a test calls them without checking. Linked into every test (tests/CMakeLists.txt).
 *
 *     static struct accum_config cfg;
 *     fx_config(&cfg, (const char *[]){"profile.count=3", NULL});
 *     fx_sim_run(&cfg, NULL, &sum);
 *
 *     fx_config(&cfg, NULL);
 *     fx_roll_change(&cfg, &pr);
 *     hs = fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n), &h);
 *     struct runner_limits lim = fx_limits(&cfg);
 */
#ifndef SIM_FIXTURE_H
#define SIM_FIXTURE_H

#include "hal_sim.h"
#include "params.h"
#include "profile.h"
#include "runner.h"
#include "sim.h"

/* config_defaults, then the preset's values over them (NULL: none). */
void fx_defaults(struct accum_config *cfg, const char *preset);
/* The assignments NAME=VALUE of sets in order (NULL-terminated; NULL: none). */
void fx_set(struct accum_config *cfg, const char *const *sets);
/* config_finalize. */
void fx_finalize(struct accum_config *cfg);
/* The three in a row without a preset: the defaults with sets, finalized. */
void fx_config(struct accum_config *cfg, const char *const *sets);

/* sim_run of cfg into sum, with the outputs o (NULL: none). */
void fx_sim_run(const struct accum_config *cfg, const struct sim_outputs *o,
                struct sim_summary *sum);

/* The cylinder pressure that holds the carriage of p still with every span at t_ref_n, Pa: the
 * pressure a run starts from in balance. */
double fx_p_balance(const struct plant_params *p, double t_ref_n);

/* cfg's roll change (cfg->rc over its plant's spans) into pr. */
void fx_roll_change(const struct accum_config *cfg, struct profile *pr);

/* The sim HAL on cfg's plant and sensors (cfg->plant, cfg->hal) through the profile pr, the
 * carriage at x_start_m and the cylinder at p0_pa, bound to h. hal_sim_destroy ends it. */
struct hal_sim *fx_hal_sim(const struct accum_config *cfg, const struct profile *pr,
                           double x_start_m, double p0_pa, struct hal *h);

/* The runner's limits on the readings' age as cfg sets them, the overrun rules off. */
struct runner_limits fx_limits(const struct accum_config *cfg);

#endif
