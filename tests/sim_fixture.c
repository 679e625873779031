/* sim_fixture.c - see sim_fixture.h. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "sim_fixture.h"

void fx_defaults(struct accum_config *cfg, const char *preset)
{
    char err[512];
    config_defaults(cfg);
    if (preset && config_apply_preset(cfg, preset, err, sizeof err) != 0)
        fail_msg("preset %s: %s", preset, err);
}

void fx_set(struct accum_config *cfg, const char *const *sets)
{
    char err[512];
    for (int i = 0; sets && sets[i]; i++)
        if (param_set_assignment(cfg, sets[i], err, sizeof err) != 0)
            fail_msg("%s", err);
}

void fx_finalize(struct accum_config *cfg)
{
    char err[512];
    if (config_finalize(cfg, err, sizeof err) != 0)
        fail_msg("%s", err);
}

void fx_config(struct accum_config *cfg, const char *const *sets)
{
    fx_defaults(cfg, NULL);
    fx_set(cfg, sets);
    fx_finalize(cfg);
}

void fx_sim_run(const struct accum_config *cfg, const struct sim_outputs *o,
                struct sim_summary *sum)
{
    char err[512];
    struct sim_outputs none = {0};
    if (sim_run(cfg, o ? o : &none, sum, err, sizeof err) != 0)
        fail_msg("%s", err);
}

double fx_p_balance(const struct plant_params *p, double t_ref_n)
{
    return (p->m_c_kg * p->g_mps2 + p->n_spans * t_ref_n) / p->a_cyl_m2;
}

void fx_roll_change(const struct accum_config *cfg, struct profile *pr)
{
    char err[512];
    if (profile_roll_change(&cfg->rc, cfg->plant.n_spans, pr, err, sizeof err) != 0)
        fail_msg("%s", err);
}

struct hal_sim *fx_hal_sim(const struct accum_config *cfg, const struct profile *pr,
                           double x_start_m, double p0_pa, struct hal *h)
{
    char err[512];
    struct hal_sim *hs =
        hal_sim_create(&cfg->plant, pr, &cfg->hal, x_start_m, p0_pa, err, sizeof err);
    if (!hs)
        fail_msg("%s", err);
    hal_sim_bind(hs, h);
    return hs;
}

struct runner_limits fx_limits(const struct accum_config *cfg)
{
    return (struct runner_limits){.max_age_load_cell_s = cfg->max_age_load_cell_s,
                                  .max_age_pressure_s = cfg->max_age_pressure_s,
                                  .max_age_speed_s = cfg->max_age_speed_s};
}
