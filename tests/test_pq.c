/* The valve in p/Q: its own pressure controller (the electronics' loop, its transducer, its flow
 * limit), a pressure set-point followed by the simulated valve in lock-step, the supervisor's
 * safe states in pressure control, and the roll change with the loop closed in the valve. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "hal_sim.h"
#include "params.h"
#include "pq_valve.h"
#include "sim.h"
#include "sim_fixture.h"
#include "ctl.h"
#include "supervisor.h"
#include "units.h"

static struct accum_config cfg;

/* The plant of cfg held at 780 psi on a steady line, bound to h. */
static struct hal_sim *plant_at_rest(struct hal *h)
{
    struct profile pr;
    profile_hold(cfg.rc.v_process_mps, 5.0, &pr);
    return fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, 780 * PSI, h);
}

/* Bad settings are refused with the value and the limit named; good ones pass. */
static void test_params_check(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    char err[256];
    struct pqv_params p = cfg.hal.pq;
    assert_int_equal(pqv_params_check(&p, err, sizeof err), 0);
    p.rate_hz = 50.0;
    assert_int_equal(pqv_params_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "loop rate 50 Hz must be 100 .. 100000 Hz"));
    p = cfg.hal.pq;
    p.kp_per_pa = NAN;
    assert_int_equal(pqv_params_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "kp nan"));
    p = cfg.hal.pq;
    p.filter_hz = 3000.0;
    assert_int_equal(pqv_params_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "filter 3000 Hz"));
    p = cfg.hal.pq;
    p.range_pa = 0.0;
    assert_int_equal(pqv_params_check(&p, err, sizeof err), -1);
    assert_non_null(strstr(err, "range 0 Pa"));
}

/* The transducer reads in its increments and within its range; the integrator holds at the flow
 * limit instead of winding up, and a zero limit closes the spool. */
static void test_transducer_and_limit(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    const struct pqv_params *p = &cfg.hal.pq;
    double lsb = p->range_pa / 16384.0;
    double r = pqv_transducer(p, 780.3 * PSI);
    assert_near(r, 780.3 * PSI, 0.5 * lsb);
    assert_near_lt(remainder(r, lsb), 0, 1e-6 * lsb);
    assert_true(pqv_transducer(p, -50 * PSI) == 0.0);
    assert_true(pqv_transducer(p, 2.0 * p->range_pa) == p->range_pa);

    struct pqv_state s;
    pqv_start(&s, 780 * PSI, 0.0);
    double dt = 1.0 / p->rate_hz, u = 0.0;
    for (int i = 0; i < 4000; i++) /* a set-point it cannot reach: the pressure held at 780 psi */
        u = pqv_step(p, &s, 1100 * PSI, 0.3, 780 * PSI, dt);
    assert_near_lt(u, 0.3, 1e-12);
    assert_at_most(s.integ, 0.3 + 1e-12);
    /* Reached, it comes off the limit at once: no wound-up integrator holds it there. */
    u = pqv_step(p, &s, 780 * PSI, 0.3, 800 * PSI, dt);
    assert_below(u, 0.3);
    assert_true(pqv_step(p, &s, 1100 * PSI, 0.0, 780 * PSI, dt) == 0.0);
}

/* The plant at rest, the carriage held by its static friction: the valve asked for 880 psi from
 * the 780 it holds reaches it within 0.3 s and stays within 3 psi of it, overshooting by less
 * than 10 psi; the pressure its transducer reports is the plant's within the transducer's
 * increments and filter. */
static void test_setpoint_followed(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    struct hal h;
    struct hal_sim *hs = plant_at_rest(&h);
    uint64_t tick = (uint64_t)llround(cfg.hal.tick_s * 1e9);
    double p_max = 0.0, p_at = 0.0, dev_after = 0.0;
    for (int i = 1; i <= 1000; i++) {
        assert_int_equal(h.valve.ops->write_pq(h.valve.be, 880 * PSI, 1.0), 0);
        assert_int_equal(h.clock.ops->wait_until(h.clock.be, (uint64_t)i * tick), 0);
        struct hal_sim_truth tr;
        hal_sim_truth(hs, &tr);
        p_max = fmax(p_max, tr.p_c_pa);
        if (i == 300)
            p_at = tr.p_c_pa;
        if (i >= 300)
            dev_after = fmax(dev_after, fabs(tr.p_c_pa - 880 * PSI));
        assert_false(tr.v_c_mps > 1e-4);
    }
    struct hal_sample ps;
    h.valve.ops->read_pressure(h.valve.be, &ps);
    struct hal_sim_truth tr;
    hal_sim_truth(hs, &tr);
    print_message("880 psi asked: %.1f psi at 0.3 s, peak %.1f, within %.2f psi after; the valve "
                  "reads %.2f psi (port %.2f)\n",
                  p_at / PSI, p_max / PSI, dev_after / PSI, ps.value / PSI,
                  hal_sim_plant(hs)->p_port_pa / PSI);
    assert_int_equal(ps.status, HAL_OK);
    assert_near_lt(ps.value, hal_sim_plant(hs)->p_port_pa, 1.0 * PSI);
    assert_below(dev_after, 3.0 * PSI); /* its transducer's 0.5 psi of noise through its loop */
    assert_below(p_max, 890 * PSI);
    /* Back to the spool: write() takes the valve out of pressure control. */
    assert_int_equal(h.valve.ops->write(h.valve.be, 0.0), 0);
    hal_sim_destroy(hs);
}

/* The supervisor's safe states in p/Q: running, the control law's set-point and flow limit pass;
 * in FAULT with disable the flow limit is 0 (the spool closed); with the pressure reading lost
 * the valve keeps the held pressure on its own transducer. */
static void test_supervisor_pq(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    struct supervisor s;
    sup_init(&s, &cfg.sup, &cfg.ctl.model);
    struct ctl_in in = {0};
    struct ctl_out out = {.p_set_pa = 800 * PSI, .p_ref_pa = 800 * PSI, .spool_cmd = 1.0};
    double p = out.p_set_pa, q = out.spool_cmd;
    sup_after_pq(&s, &in, &out, &p, &q);
    assert_true(p == 800 * PSI && q == 1.0);
    s.state = SUP_FAULT;
    s.p_hold_pa = 790 * PSI;
    s.safe = SUP_SAFE_DISABLE;
    sup_after_pq(&s, &in, &out, &p, &q);
    assert_true(q == 0.0);
    assert_true(p == 790 * PSI);
    s.safe = SUP_SAFE_HOLD;
    q = 1.0;
    in.p_ref_override = false;
    sup_after_pq(&s, &in, &out, &p, &q);
    assert_true(p == 790 * PSI && q == 1.0);
}

/* Three roll changes with the loop closed in the valve: within 10 % of the spool mode's peak, no
 * fault, and the same with the pressure transmitter 100 Hz and 10 ms late (the loop and the
 * supervisor read the valve's own pressure); with the CANopen sensors on SYNC (two ticks late)
 * within 10 % of the spool mode in process too; the spool mode is what it was. */
static void test_roll_change_pq(void **st)
{
    (void)st;
    const char *cases[4][4] = {
        {"valve.control_mode=pq", NULL},
        {"valve.control_mode=pq", "sensor.pressure.rate=100", "sensor.pressure.latency=0.01", NULL},
        {"valve.control_mode=spool", NULL},
        {"valve.control_mode=pq", "can.load_cell.node=10", "can.pressure.node=11", NULL}};
    double peak[4];
    for (int k = 0; k < 4; k++) {
        fx_defaults(&cfg, NULL);
        fx_set(&cfg, (const char *[]){"profile.count=3", NULL});
        fx_set(&cfg, cases[k]);
        fx_finalize(&cfg);
        struct sim_summary sum;
        fx_sim_run(&cfg, NULL, &sum);
        peak[k] = sum.peak_dev_lbf;
        assert_string_equal(sum.faults, "");
    }
    print_message("p/Q: %.1f lbf, with the 100 Hz 10 ms transmitter %.1f, with CANopen sensors "
                  "%.1f; spool mode %.1f\n",
                  peak[0], peak[1], peak[3], peak[2]);
    assert_at_most(peak[0], 1.1 * peak[2]);
    assert_at_most(peak[3], 1.1 * peak[2]);
    /* the loop closes on the valve's own transducer: the transmitter does not enter it */
    assert_true(peak[1] == peak[0]);
    assert_at_most(peak[2], 16.0);
}

/* The controller's model of the pipe is refused where no law of linear plus quadratic drop
 * passes through its two points, with both values named. */
static void test_pipe_model_check(void **st)
{
    (void)st;
    char err[256];
    fx_defaults(&cfg, NULL);
    fx_set(&cfg, (const char *[]){"model.pipe.dp_half=6psi", NULL});
    assert_int_equal(config_finalize(&cfg, err, sizeof err), -1);
    assert_non_null(strstr(err, "model.pipe.dp_half 6 psi must lie between a quarter and a half "
                                "of model.pipe.dp 9.4 psi"));
    fx_config(&cfg, NULL);
    assert_above(cfg.ctl.model.pipe_r_lin, 0.0);
    assert_above(cfg.ctl.model.pipe_r_quad, 0.0);
}

/* The controller and the simulated p/Q valve in lock-step, the carriage held by its static
 * friction, the supervisor's override stepping the reference from 780 to 880 psi: the cylinder
 * pressure follows the reference model within about 10 psi, because the set-point leads by what
 * the valve's derivative and its pipe take away. Without the derivative's share the pressure
 * lags the model by about twice as much. Returns the largest |p_c - p_m| after the step,
 * psi. */
static double pq_follow_error(double model_kd_s_per_pa)
{
    struct hal h;
    struct hal_sim *hs = plant_at_rest(&h);
    struct ctl_coef c = cfg.ctl;
    c.pq = true;
    c.model.pq_kd_s_per_pa = model_kd_s_per_pa;
    struct ctl_state s;
    ctl_init(&s);
    uint64_t tick = (uint64_t)llround(cfg.hal.tick_s * 1e9);
    double worst = 0.0;
    for (int i = 1; i <= 600; i++) {
        struct hal_sim_truth tr;
        hal_sim_truth(hs, &tr);
        struct ctl_in in = {
            .t_ok = false,
            .p_meas_pa = tr.p_c_pa,
            .p_ok = true,
            .x_c_m = tr.x_c_m,
            .x_ok = true,
            .v_p_mps = tr.v_p_mps,
            .v_e_mps = tr.v_e_mps,
            .v_p_ref_mps = tr.v_p_mps,
            .v_e_ref_mps = tr.v_e_ref_mps,
            .v_ref_ok = true,
            .enable = true,
            .motion_ok = true,
            .p_ref_override = true,
            .p_ref_override_pa = (i < 100 ? 780 : 880) * PSI,
            .spool_track = tr.spool,
        };
        struct ctl_out out;
        ctl_step(&c, &s, &in, &out);
        assert_int_equal(h.valve.ops->write_pq(h.valve.be, out.p_set_pa, out.spool_cmd), 0);
        assert_int_equal(h.clock.ops->wait_until(h.clock.be, (uint64_t)i * tick), 0);
        hal_sim_truth(hs, &tr);
        if (i >= 100)
            worst = fmax(worst, fabs(tr.p_c_pa - s.p_m) / PSI);
        assert_false(tr.v_c_mps > 1e-4);
    }
    hal_sim_destroy(hs);
    return worst;
}

static void test_setpoint_lead(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    double with = pq_follow_error(cfg.ctl.model.pq_kd_s_per_pa);
    double without = pq_follow_error(0.0);
    print_message("100 psi step: the cylinder within %.1f psi of the model (%.1f without the "
                  "derivative's lead)\n",
                  with, without);
    assert_below(with, 12.0);
    assert_above(without, 1.8 * with);
}

/* One roll change in p/Q: the steady rise needs the pipe's drop on top of the cylinder pressure,
 * and the set-point carries it, so the adaptation keeps the up friction and the load where the
 * plant has them. Without it the tension loop trims the drop off and the adaptation learns it as
 * friction (about 800 lbf), which then over-preloads the next start. */
static void test_pipe_drop_not_learned(void **st)
{
    (void)st;
    const char *sets[2][4] = {
        {"valve.control_mode=pq", "profile.count=1", NULL},
        {"valve.control_mode=pq", "profile.count=1", "model.pipe.dp=0", NULL}};
    double fc_err[2], load[2];
    for (int k = 0; k < 2; k++) {
        fx_defaults(&cfg, NULL);
        fx_set(&cfg, sets[k]);
        if (k == 1)
            fx_set(&cfg, (const char *[]){"model.pipe.dp_half=0", NULL});
        fx_finalize(&cfg);
        struct sim_summary sum;
        fx_sim_run(&cfg, NULL, &sum);
        fc_err[k] = sum.fc_up_est_lbf - cfg.plant.fr.coulomb_up_n / LBF;
        load[k] = sum.load_est_lbf;
    }
    print_message("up friction learned %+.1f lbf off the plant's, load %+.1f lbf (without the "
                  "drop: %+.1f, %+.1f)\n",
                  fc_err[0], load[0], fc_err[1], load[1]);
    assert_near_lt(fc_err[0], 0, 50.0);
    assert_near_lt(load[0], 0, 50.0);
    assert_above(fc_err[1], 300.0);
}

/* The valve reports its actual spool: at the flow limit the controller flags its pressure loop
 * saturated (which freezes the adaptation), within it not. */
static void test_saturation_from_spool(void **st)
{
    (void)st;
    fx_config(&cfg, NULL);
    struct ctl_coef c = cfg.ctl;
    c.pq = true;
    struct ctl_state s;
    ctl_init(&s);
    struct ctl_in in = {.t_meas_n = c.t_ref_n,
                        .t_ok = true,
                        .p_meas_pa = 780 * PSI,
                        .p_ok = true,
                        .x_c_m = cfg.sim.x_start_m,
                        .x_ok = true,
                        .v_ref_ok = false,
                        .enable = true,
                        .motion_ok = true,
                        .spool_track = 0.5};
    struct ctl_out out;
    ctl_step(&c, &s, &in, &out);
    assert_false(out.sat_pressure);
    in.spool_track = c.pressure.out_max;
    ctl_step(&c, &s, &in, &out);
    assert_true(out.sat_pressure);
    assert_true(s.pressure.saturated);
    in.spool_track = -c.pressure.out_max;
    ctl_step(&c, &s, &in, &out);
    assert_true(out.sat_pressure);
    in.spool_track = 0.2;
    ctl_step(&c, &s, &in, &out);
    assert_false(out.sat_pressure);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_params_check),          cmocka_unit_test(test_transducer_and_limit),
        cmocka_unit_test(test_setpoint_followed),     cmocka_unit_test(test_supervisor_pq),
        cmocka_unit_test(test_roll_change_pq),        cmocka_unit_test(test_pipe_model_check),
        cmocka_unit_test(test_setpoint_lead),         cmocka_unit_test(test_pipe_drop_not_learned),
        cmocka_unit_test(test_saturation_from_spool),
    };
    return accum_run_tests(tests, NULL, NULL);
}
