/* Live tuning through the command handler, on the sim backends: an operator's set during the
 * roll change is applied at a tick boundary and is bumpless (the spool command steps by less
 * than 1 % of stroke and 15 % of what the same change without ctl_retune steps it by);
 * restart-only parameters and bad values are refused and change nothing; get, status, mode. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "ctlsock.h"
#include "hal_sim.h"
#include "params.h"
#include "runner.h"
#include "sim_fixture.h"
#include "supervisor.h"
#include "units.h"

#define MAX_T 45000

static double spool[MAX_T], e_p[MAX_T], e_t[MAX_T];
static bool quiet_sensors; /* noise off, so that a step is the change's and not the noise's */
static struct accum_config cfg;
static struct supervisor sup;
static struct ctlsock cs;
static struct runner r;
static struct hal_sim *hs;
static struct hal h;

static void hook(void *user, const struct runner_record *rec)
{
    (void)user;
    if (rec->tick < MAX_T) {
        spool[rec->tick] = rec->out.spool_cmd;
        e_p[rec->tick] = r.st.e_p_last;
        e_t[rec->tick] = r.st.e_t_last;
    }
    ctlsock_publish(&cs, rec, &r);
}

static void start(void)
{
    char err[256];
    fx_defaults(&cfg, NULL);
    if (quiet_sensors) {
        cfg.hal.pressure.noise_sd = 0.0;
        cfg.hal.load_cell.noise_sd = 0.0;
        cfg.hal.pressure.resolution = 0.0;
        cfg.hal.load_cell.resolution = 0.0;
    }
    fx_finalize(&cfg);
    struct profile pr;
    fx_roll_change(&cfg, &pr);
    hs = fx_hal_sim(&cfg, &pr, cfg.sim.x_start_m, fx_p_balance(&cfg.plant, cfg.ctl.t_ref_n), &h);
    sup_init(&sup, &cfg.sup, &cfg.ctl.model);
    assert_int_equal(ctlsock_init(&cs, &cfg, &sup, NULL, err, sizeof err), 0);
    struct runner_limits lim = fx_limits(&cfg);
    runner_init(&r, &h, ctlsock_coef(&cs), &lim, hook, NULL);
    runner_set_supervisor(&r, &sup);
}

static void stop(void)
{
    ctlsock_close(&cs);
    hal_sim_destroy(hs);
}

static void tick(void)
{
    ctlsock_tick(&cs, &r, &sup);
    assert_int_equal(runner_tick(&r), 0);
}

static void tick_plain(void)
{
    assert_int_equal(runner_tick(&r), 0);
}

/* The operator's command runs in its own thread (as the socket's does) while the loop ticks. */
struct cmd_job {
    const char *line;
    char reply[4096];
    atomic_bool done;
};

static void *cmd_thread(void *arg)
{
    struct cmd_job *j = arg;
    ctlsock_command(&cs, j->line, j->reply, sizeof j->reply);
    atomic_store(&j->done, true);
    return NULL;
}

/* Lock-step with the command: the loop ticks once the change is staged (or the command has
 * ended without staging one), so it is taken at that tick whatever the threads' scheduling
 * (the server waits up to 2 s for the loop; ticking ahead meanwhile could run the sim to its
 * end first on a loaded machine). */
static void command_while_ticking(const char *line, char *reply, size_t len)
{
    static struct cmd_job j;
    j.line = line;
    atomic_store(&j.done, false);
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, cmd_thread, &j), 0);
    while (!atomic_load(&cs.pending) && !atomic_load(&j.done))
        sched_yield();
    unsigned long k = r.ticks;
    while (!atomic_load(&j.done))
        if (atomic_load(&cs.pending) && r.ticks < MAX_T - 1)
            tick();
        else
            sched_yield();
    pthread_join(th, NULL);
    snprintf(reply, len, "%s", j.reply);
    if (strstr(reply, "applied at tick"))
        assert_int_equal(atomic_load(&cs.applied_tick), k);
}

/* Three runs of the same roll change, identical up to tick k (the sim is deterministic; the
 * sensors without noise, so that what steps is the change and not the noise): C with no
 * change, A with the operator's set taken at k through ctl_retune, B with the same gains swapped
 * in raw at k. k is where the loop's error is largest in the roll change's start (2 to 8 s: AB
 * and the start of BC), the worst moment for a change. At k, A stays with C: it differs by less
 * than 1 % of stroke and by less than 15 % of B's step (what remains is the new gain acting
 * on the error's change over that one tick, not a step of the change itself). */
static double run_to(const char *line, int how, unsigned long k)
{
    start();
    while (r.ticks < k)
        tick_plain();
    char reply[4096];
    if (how == 1) {
        ctlsock_command(&cs, line, reply, sizeof reply); /* staged: the loop is not running */
        assert_non_null(strstr(reply, "ok "));
    } else if (how == 2) {
        ctlsock_command(&cs, line, reply, sizeof reply);
        static struct ctl_coef raw;
        raw = cs.coef_staged;
        r.coef = &raw; /* no ctl_retune */
        atomic_store(&cs.pending, false);
    }
    tick(); /* tick k: A takes the change here */
    if (how == 1)
        assert_int_equal(atomic_load(&cs.applied_tick), k);
    double v = spool[k];
    stop();
    return v;
}

static void bumpless_case(const char *line, const double *err)
{
    quiet_sensors = true;
    start();
    while (r.ticks < 8000)
        tick_plain();
    stop();
    unsigned long k = 2000;
    for (unsigned long i = 2000; i < 8000; i++)
        if (fabs(err[i]) > fabs(err[k]))
            k = i;
    double c = run_to(line, 0, k), a = run_to(line, 1, k), b = run_to(line, 2, k);
    quiet_sensors = false;
    print_message("%s at tick %lu: spool %.6f unchanged, %.6f bumpless (step %.2e), %.6f raw "
                  "(step %.2e)\n",
                  line, k, c, a, fabs(a - c), b, fabs(b - c));
    assert_near_lt(a, c, 1e-2);               /* the stated bound: 1 % of stroke */
    assert_near_lt(a, c, 0.15 * fabs(b - c)); /* and 15 % of the raw swap's step */
    assert_above(fabs(b - c), 2e-3);          /* which is a real step */
}

static void test_pressure_gain_bumpless(void **st)
{
    (void)st;
    bumpless_case("set pid.kp 0.011", e_p);
}

static void test_tension_gain_bumpless(void **st)
{
    (void)st;
    bumpless_case("set tension.kp 0.5", e_t);
}

/* A set while the loop runs (the command in its own thread, as the socket's): taken at a tick
 * boundary, the reply says which, and the event log has it. */
static void test_set_while_running(void **st)
{
    (void)st;
    start();
    while (r.ticks < 3000)
        tick();
    char reply[4096];
    command_while_ticking("set pid.ki 0.02", reply, sizeof reply);
    assert_non_null(strstr(reply, "ok pid.ki = 0.02 1/(psi*s) (applied at tick "));
    assert_true(cs.coef[cs.active].pressure.ki != cfg.ctl.pressure.ki);
    bool seen = false;
    struct sup_event e;
    while (sup_next_event(&sup, &e))
        seen |= e.kind == SUPE_SET && !strcmp(param_table[e.code].name, "pid.ki");
    assert_true(seen);
    stop();
}

static void test_refusals_change_nothing(void **st)
{
    (void)st;
    start();
    for (int i = 0; i < 100; i++)
        tick();
    char reply[4096];
    ctlsock_command(&cs, "set plant.leakage 0.01", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: plant.leakage is restart-only"));
    ctlsock_command(&cs, "set pid.kp -1", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: pid.kp: -1 1/psi is out of range"));
    ctlsock_command(&cs, "set no.such 1", reply, sizeof reply);
    assert_non_null(strstr(reply, "unknown parameter"));
    ctlsock_command(&cs, "set sup.load_cell.min 9000", reply, sizeof reply);
    assert_non_null(strstr(reply, "must be below sup.load_cell.max"));
    /* a value is taken whole and exactly as written, here as in the file */
    ctlsock_command(&cs, "set sup.auto_run ON", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: sup.auto_run: 'ON' is not a boolean"));
    ctlsock_command(&cs, "set sup.on_pressure Ramp", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: sup.on_pressure: 'Ramp' is not one of"));
    ctlsock_command(&cs, "set pid.kp 0x1p-9", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: pid.kp: '0x1p-9' is not a decimal number"));
    ctlsock_command(&cs, "set pid.kp 0.003garbage", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: pid.kp: unit 'garbage'"));
    ctlsock_command(&cs, "frobnicate", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: unknown command"));
    assert_false(atomic_load(&cs.pending));
    assert_true(cs.coef[cs.active].pressure.kp == cfg.ctl.pressure.kp);
    ctlsock_command(&cs, "get pid.kp", reply, sizeof reply);
    assert_non_null(strstr(reply, "pid.kp = 0.0022 1/psi\nok"));
    ctlsock_command(&cs, "status", reply, sizeof reply);
    assert_non_null(strstr(reply, "state RUN\nmode cascade\nfaults none\n"));
    ctlsock_command(&cs, "mode standby", reply, sizeof reply);
    tick();
    ctlsock_command(&cs, "status", reply, sizeof reply);
    assert_non_null(strstr(reply, "state STANDBY"));
    stop();
}

/* The command line's parts: a value may hold a space before its unit (it used to be cut at the
 * space, so "5.4 MPa" became 5.4 in the display unit); extra words, overlong words and a bad
 * log count are refused by name. */
static void test_command_parsing(void **st)
{
    (void)st;
    start();
    for (int i = 0; i < 100; i++)
        tick();
    char reply[4096];
    ctlsock_command(&cs, "set pid.kp 0.0031 1/psi", reply, sizeof reply);
    assert_non_null(strstr(reply, "ok "));
    assert_near_lt(cs.coef_staged.pressure.kp, 0.0031 / PSI, 1e-15);
    tick();
    ctlsock_command(&cs, "  set   tension.ki   1.6  ", reply, sizeof reply);
    assert_non_null(strstr(reply, "ok "));
    tick();
    ctlsock_command(&cs, "get pid.kp extra", reply, sizeof reply);
    assert_string_equal(reply, "error: get: unexpected 'extra' (get takes 1 argument)\n");
    ctlsock_command(&cs, "status now", reply, sizeof reply);
    assert_string_equal(reply, "error: status: unexpected 'now' (status takes 0 arguments)\n");
    ctlsock_command(&cs, "log 0", reply, sizeof reply);
    assert_string_equal(reply, "error: log 0: N must be a whole number 1 .. 64\n");
    ctlsock_command(&cs, "log 99999999999999999999", reply, sizeof reply);
    assert_non_null(strstr(reply, "N must be a whole number 1 .. 64"));
    ctlsock_command(&cs, "log ten", reply, sizeof reply);
    assert_non_null(strstr(reply, "error: log ten: N must be"));
    char line[400];
    memset(line, 'x', 40);
    line[40] = '\0';
    ctlsock_command(&cs, line, reply, sizeof reply);
    assert_non_null(strstr(reply, "is longer than 31 characters"));
    snprintf(line, sizeof line, "get ");
    memset(line + 4, 'a', 200);
    line[204] = '\0';
    ctlsock_command(&cs, line, reply, sizeof reply);
    assert_non_null(strstr(reply, "error: get: argument 'aaa"));
    assert_non_null(strstr(reply, "is longer than 127 characters"));
    ctlsock_command(&cs, "set pid.kp", reply, sizeof reply);
    assert_string_equal(reply, "error: usage: set NAME VALUE\n");
    ctlsock_command(&cs, "\t \r", reply, sizeof reply);
    assert_string_equal(reply, "error: empty command\n");
    assert_near_lt(cs.coef[cs.active].pressure.kp, 0.0031 / PSI, 1e-15);
    stop();
}

/* SIGHUP's reload: the configuration its source gives (the defaults with these assignments,
 * finalized, as accumctl's sources build it), run in its own thread (the server's) while the
 * loop ticks. */
static const char *const *reload_sets;
static int reload_source(struct accum_config *out)
{
    char err[256];
    config_defaults(out);
    for (int i = 0; reload_sets[i]; i++)
        if (param_set_assignment(out, reload_sets[i], err, sizeof err) != 0)
            return 2;
    return config_finalize(out, err, sizeof err) == 0 ? 0 : 2;
}

struct reload_job {
    char report[8192];
    int rc;
    atomic_bool done;
};

static void *reload_thread(void *arg)
{
    struct reload_job *j = arg;
    j->rc = ctlsock_reload(&cs, j->report, sizeof j->report);
    atomic_store(&j->done, true);
    return NULL;
}

static int reload_while_ticking(const char *const *sets, char *report, size_t len)
{
    static struct reload_job j;
    reload_sets = sets;
    cs.reload = reload_source;
    atomic_store(&j.done, false);
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, reload_thread, &j), 0);
    while (!atomic_load(&j.done))
        if (atomic_load(&cs.pending) && r.ticks < MAX_T - 1)
            tick();
        else
            sched_yield();
    pthread_join(th, NULL);
    snprintf(report, len, "%s", j.report);
    return j.rc;
}

/* A reload that moves sup.load_cell.min and .max together to 5000 .. 8000 lbf (from -200 ..
 * 4000): each alone against the other's running value crosses them (5000 above 4000), so set
 * one by one the min would be refused and the max applied, half a change. Both are applied at
 * one tick boundary (two SET events at the same time), and the restart-only parameter in the
 * same file is reported and left as it runs. */
static void test_reload_all_together(void **st)
{
    (void)st;
    start();
    for (int i = 0; i < 100; i++)
        tick();
    struct sup_event e;
    while (sup_next_event(&sup, &e))
        ;
    double leak = cfg.plant.c_m_m3ps_pa;
    char report[8192];
    static const char *const sets[] = {"sup.load_cell.min=5000", "sup.load_cell.max=8000",
                                       "plant.leakage=0.006", NULL};
    int n = reload_while_ticking(sets, report, sizeof report);
    print_message("%s", report);
    assert_int_equal(n, 2);
    assert_non_null(strstr(report, "reload: sup.load_cell.min -200 lbf -> 5000 lbf\n"));
    assert_non_null(strstr(report, "reload: sup.load_cell.max 4000 lbf -> 8000 lbf\n"));
    assert_non_null(strstr(report, "reload: 2 live parameters set (applied at tick "));
    assert_non_null(strstr(report, "reload: plant.leakage changed"));
    assert_non_null(strstr(report, "restart-only, at the next start"));
    assert_null(strstr(report, "error"));
    assert_near_lt(sup.cfg.load_cell.min, 5000 * LBF, 1e-6);
    assert_near_lt(sup.cfg.load_cell.max, 8000 * LBF, 1e-6);
    assert_true(cs.cfg->plant.c_m_m3ps_pa == leak);
    int sets_seen = 0;
    uint64_t t_first = 0;
    while (sup_next_event(&sup, &e)) {
        if (e.kind != SUPE_SET)
            continue;
        if (sets_seen++ == 0)
            t_first = e.t_ns;
        assert_true(e.t_ns == t_first); /* one tick boundary */
        const char *name = param_table[e.code].name;
        assert_true(!strcmp(name, "sup.load_cell.min") || !strcmp(name, "sup.load_cell.max"));
    }
    assert_int_equal(sets_seen, 2);
    /* Every live parameter fits one change's events. */
    int live = 0;
    for (size_t i = 0; i < param_count; i++)
        live += param_live(&param_table[i]);
    assert_true(live <= CTLSOCK_STAGED_MAX);
    stop();
}

/* A reload whose live changes hold only with a restart-only change of the same file: the file
 * is valid whole (comp.ref_model_hz 100 Hz is below a tenth of the 0.5 ms tick's rate), but the
 * tick stays 1 ms until a restart, and 100 Hz at 1 ms is refused. Then none of the live
 * changes is applied (pid.kp, fine alone, neither: the change is one), and the report names
 * them and the reason. */
static void test_reload_refused_whole(void **st)
{
    (void)st;
    start();
    for (int i = 0; i < 100; i++)
        tick();
    static struct accum_config before;
    before = *cs.cfg;
    double kp = cs.coef[cs.active].pressure.kp;
    char report[8192];
    static const char *const sets[] = {"pid.kp=0.003", "comp.ref_model_hz=100", "sim.tick=0.5ms",
                                       NULL};
    int n = reload_while_ticking(sets, report, sizeof report);
    print_message("%s", report);
    assert_int_equal(n, -1);
    assert_non_null(strstr(report, "reload: loop.period changed"));
    assert_non_null(strstr(report, "reload: refused, nothing changed (pid.kp, comp.ref_model_hz): "
                                   "control: reference model 100 Hz must be > 0 and below "
                                   "100 Hz at this step"));
    assert_null(strstr(report, "live parameters set"));
    assert_false(atomic_load(&cs.pending));
    assert_true(cs.coef[cs.active].pressure.kp == kp);
    assert_memory_equal(cs.cfg, &before, sizeof before);
    /* The same file without the change that needs the restart: applied whole. */
    static const char *const fixed[] = {"pid.kp=0.003", "comp.ref_model_hz=50", NULL};
    n = reload_while_ticking(fixed, report, sizeof report);
    assert_int_equal(n, 2);
    assert_non_null(strstr(report, "reload: 2 live parameters set (applied at tick "));
    assert_near_lt(cs.coef[cs.active].pressure.kp, 0.003 / PSI, 1e-15);
    assert_true(cs.coef[cs.active].ref_model_hz == 50.0);
    stop();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_command_parsing),
        cmocka_unit_test(test_pressure_gain_bumpless),
        cmocka_unit_test(test_tension_gain_bumpless),
        cmocka_unit_test(test_set_while_running),
        cmocka_unit_test(test_refusals_change_nothing),
        cmocka_unit_test(test_reload_all_together),
        cmocka_unit_test(test_reload_refused_whole),
    };
    return accum_run_tests(tests, NULL, NULL);
}
