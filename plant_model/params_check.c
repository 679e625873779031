/* params_check.c - the plant's and the heave rig's parameters checked (plant.h, heave.h), apart
 * from their dynamics, so that a program that checks a configuration and runs no simulation
 * links none of it. */
#include <math.h>
#include <stdio.h>

#include "heave.h"
#include "plant.h"

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            snprintf(err, errlen, __VA_ARGS__);                                                    \
            return -1;                                                                             \
        }                                                                                          \
    } while (0)

int plant_params_check(const struct plant_params *p, char *err, size_t errlen)
{
    CHECK(p->model == PLANT_AVERAGE || p->model == PLANT_SPANS, "plant: model %d unknown",
          p->model);
    CHECK(p->n_spans >= 1 && p->n_spans <= PLANT_MAX_SPANS, "plant: n_spans = %d, must be 1..%d",
          p->n_spans, PLANT_MAX_SPANS);
    CHECK(p->model != PLANT_SPANS || p->n_spans >= 2, "plant: the span model needs n_spans >= 2");
    CHECK(p->m_c_kg > 0.0, "plant: carriage mass %g kg must be > 0", p->m_c_kg);
    CHECK(p->a_cyl_m2 > 0.0, "plant: cylinder area %g m^2 must be > 0", p->a_cyl_m2);
    CHECK(p->strip_ae_n > 0.0, "plant: strip A*E %g N must be > 0", p->strip_ae_n);
    CHECK(p->span_len_min_m > 0.0, "plant: minimum span length %g m must be > 0",
          p->span_len_min_m);
    CHECK(p->travel_m > 0.0, "plant: travel %g m must be > 0", p->travel_m);
    CHECK(p->model != PLANT_SPANS ||
              (p->roll_radius_m > 0.0 && p->roll_inertia_kgm2 > 0.0 && p->bearing_nms >= 0.0),
          "plant: the span model needs roll radius > 0, roll inertia > 0 and bearing friction "
          ">= 0");
    CHECK(p->v_in_m3 > 0.0, "plant: initial oil volume %g m^3 must be > 0", p->v_in_m3);
    CHECK(p->beta_pa > 0.0, "plant: bulk modulus %g Pa must be > 0", p->beta_pa);
    CHECK(p->c_m_m3ps_pa >= 0.0, "plant: leakage %g must be >= 0", p->c_m_m3ps_pa);
    CHECK(p->p_s_pa > p->p_r_pa, "plant: supply pressure %g Pa must exceed return pressure %g Pa",
          p->p_s_pa, p->p_r_pa);
    CHECK(p->k_q > 0.0, "plant: valve flow gain %g must be > 0", p->k_q);
    CHECK(p->valve_fn_hz > 0.0, "plant: valve frequency %g Hz must be > 0", p->valve_fn_hz);
    CHECK(p->drive_tau_s > 0.0, "plant: drive lag %g s must be > 0", p->drive_tau_s);
    CHECK(p->substep_s > 0.0, "plant: substep %g s must be > 0", p->substep_s);
    CHECK(!p->pipe.enabled ||
              (p->pipe.diameter_m > 0.0 && p->pipe.rho_kgpm3 > 0.0 && p->pipe.mu_pas > 0.0 &&
               p->pipe.common.length_m >= 0.0 && p->pipe.branch.length_m >= 0.0 &&
               p->pipe.common.k_fittings >= 0.0 && p->pipe.branch.k_fittings >= 0.0),
          "plant: pipe diameter, density and viscosity must be > 0, lengths and K >= 0");
    CHECK(!p->pipe.enabled || p->pipe.prepared,
          "plant: pipe coefficients not prepared (call pipe_prepare after setting them)");
    const struct plant_friction *f = &p->fr;
    CHECK(f->model >= FRICTION_COULOMB && f->model <= FRICTION_LUGRE, "plant: friction model %d",
          f->model);
    CHECK(f->coulomb_up_n >= 0.0 && f->coulomb_down_n >= 0.0,
          "plant: Coulomb friction must be >= 0");
    CHECK(f->viscous_up_nspm >= 0.0 && f->viscous_down_nspm >= 0.0,
          "plant: viscous friction must be >= 0");
    CHECK(f->static_up_n >= f->coulomb_up_n,
          "plant: breakaway friction up %g N must be >= Coulomb friction up %g N", f->static_up_n,
          f->coulomb_up_n);
    CHECK(f->static_down_n >= f->coulomb_down_n,
          "plant: breakaway friction down %g N must be >= Coulomb friction down %g N",
          f->static_down_n, f->coulomb_down_n);
    CHECK(f->model == FRICTION_COULOMB ||
              (f->stribeck_up_mps > 0.0 && f->stribeck_down_mps > 0.0 && f->stribeck_exp > 0.0),
          "plant: Stribeck speeds and exponent must be > 0");
    CHECK(f->model != FRICTION_LUGRE || (f->lugre_sigma0_npm > 0.0 && f->lugre_sigma1_nspm >= 0.0 &&
                                         f->coulomb_up_n > 0.0 && f->coulomb_down_n > 0.0),
          "plant: LuGre needs sigma0 > 0, sigma1 >= 0 and Coulomb friction > 0 both ways");
    const struct gas_params *g = &p->gas;
    CHECK(!g->enabled || (g->precharge_pa > 0.0 && g->v0_m3 > 0.0 && g->n >= 1.0 && g->n <= 1.7 &&
                          g->k_in >= 0.0 && g->k_out >= 0.0),
          "plant: accumulator needs precharge > 0, gas volume > 0, 1 <= n <= 1.7, throttle >= 0");
    return 0;
}

int heave_params_check(const struct heave_params *p, char *err, size_t errlen)
{
    CHECK(p->a_m2 > 0.0 && p->m_rod_kg > 0.0 && p->c_nspm >= 0.0 && p->rope_k_npm > 0.0,
          "heave: area, rod mass and rope stiffness must be > 0, damping >= 0");
    CHECK(p->p_work_pa > p->gas.precharge_pa,
          "heave: working pressure %g Pa must exceed the precharge %g Pa, or the accumulator "
          "holds no oil",
          p->p_work_pa, p->gas.precharge_pa);
    CHECK(p->gas.v0_m3 > 0.0 && p->gas.n >= 1.0 && p->gas.n <= 1.7,
          "heave: gas volume > 0 and 1 <= n <= 1.7");
    CHECK(p->stroke_m > 0.0 && p->base_period_s > 0.0 && p->base_amp_m >= 0.0 && p->dt_s > 0.0,
          "heave: stroke, bench period and step > 0, amplitude >= 0");
    CHECK(2.0 * p->base_amp_m < p->stroke_m,
          "heave: bench stroke %g m exceeds the cylinder stroke %g m", 2.0 * p->base_amp_m,
          p->stroke_m);
    CHECK(!gas_throttled(&p->gas) || (p->v_line_m3 > 0.0 && p->beta_pa > 0.0),
          "heave: a throttled accumulator needs the line volume and bulk modulus > 0");
    double k = p->rope_k_npm;
    if (gas_throttled(&p->gas))
        k += p->beta_pa * p->a_m2 * p->a_m2 / p->v_line_m3; /* the oil column under the piston */
    double w = sqrt(k / p->m_rod_kg);
    CHECK(w * p->dt_s < 1.0,
          "heave: step %g s too long for the rod on its rope and oil column (need < %g s)", p->dt_s,
          1.0 / w);
    return 0;
}
