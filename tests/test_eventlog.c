/* test_eventlog.c - the event log's lines as an operator reads them: fault values in their
 * signal's display unit, the source of every change, and the journal's fields of each event
 * (composed without journald); with --journal, the events sent to a running journal and read
 * back with journalctl (77, skipped, where there is none). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <pwd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <syslog.h>
#include <time.h>
#include <unistd.h>

#include "check.h"
#include "ctlsock.h"
#include "eventlog.h"
#include "params.h"
#include "supervisor.h"
#include "units.h"

static void value_is(int fault, double si, const char *num, const char *unit)
{
    char buf[64];
    const char *u = NULL;
    assert_true(eventlog_fault_value(fault, si, buf, sizeof buf, &u));
    print_message("%-20s %-12g SI -> %s %s\n", sup_fault_name(fault), si, buf, u);
    assert_string_equal(buf, num);
    assert_string_equal(u, unit);
}

/* Each fault's value in the display unit of its signal: the pressure's in psi, the load cell's
 * in lbf (sup.*.min's units), a stale reading's age in ms; none for the valve, overrun and
 * shutdown. */
static void test_fault_values(void **state)
{
    (void)state;
    value_is(SUPF_PRESSURE_RANGE, 6.4728e6, "938.8", "psi");
    value_is(SUPF_PRESSURE_RATE, 100 * PSI, "100", "psi");
    value_is(SUPF_PRESSURE_FROZEN, 1e8, "14504", "psi");
    value_is(SUPF_LOAD_CELL_RANGE, 1000 * LBF, "1000", "lbf");
    value_is(SUPF_LOAD_CELL_FROZEN, 1e5, "22481", "lbf");
    value_is(SUPF_PRESSURE_STALE, 0.0512, "51.2", "ms");
    value_is(SUPF_LOAD_CELL_STALE, 0.101, "101", "ms");
    value_is(SUPF_PRESSURE_NAN, NAN, "nan", "");
    char buf[64];
    const char *u;
    assert_false(eventlog_fault_value(SUPF_VALVE, NAN, buf, sizeof buf, &u));
    assert_false(eventlog_fault_value(SUPF_OVERRUN, NAN, buf, sizeof buf, &u));
    assert_false(eventlog_fault_value(SUPF_SHUTDOWN, NAN, buf, sizeof buf, &u));
    assert_false(eventlog_fault_value(SUPF_PRESSURE_STALE, NAN, buf, sizeof buf, &u));
}

static struct sup_event ev(int kind, int code, double value, int reaction, const char *source)
{
    struct sup_event e = {
        .t_ns = 12345000000ULL, .kind = kind, .code = code, .value = value, .reaction = reaction};
    snprintf(e.source, sizeof e.source, "%s", source);
    return e;
}

/* The lines: a fault with its value and unit, err; a state change, notice; a set with the
 * parameter's display unit and its source, info. */
static void test_describe(void **state)
{
    (void)state;
    struct eventlog_fields f;
    struct sup_event e = ev(SUPE_RAISE, SUPF_PRESSURE_RANGE, 6.4728e6, SUP_SAFE_HOLD, "");
    eventlog_describe(&e, &f);
    print_message("%s\n", f.text);
    assert_string_equal(f.text,
                        "12.345 FAULT pressure.range (value 938.8 psi) -> hold the pressure");
    assert_int_equal(f.priority, LOG_ERR);
    e = ev(SUPE_RAISE, SUPF_VALVE, NAN, SUP_SAFE_DISABLE, "");
    eventlog_describe(&e, &f);
    print_message("%s\n", f.text);
    assert_string_equal(f.text, "12.345 FAULT valve -> disable the valve");
    e = ev(SUPE_STATE, SUP_FAULT, NAN, -1, "");
    eventlog_describe(&e, &f);
    assert_string_equal(f.text, "12.345 STATE FAULT");
    assert_int_equal(f.priority, LOG_NOTICE);
    int kp = (int)(param_find("pid.kp") - param_table);
    e = ev(SUPE_SET, kp, 0.003 / PSI, -1, "socket, user alice uid 1000");
    eventlog_describe(&e, &f);
    print_message("%s\n", f.text);
    assert_string_equal(f.text, "12.345 SET pid.kp = 0.003 1/psi (socket, user alice uid 1000)");
    assert_int_equal(f.priority, LOG_INFO);
    e = ev(SUPE_SET, kp, 0.003 / PSI, -1, "HMI 10.0.0.5:50123");
    eventlog_describe(&e, &f);
    assert_string_equal(f.text, "12.345 SET pid.kp = 0.003 1/psi (HMI 10.0.0.5:50123)");
    e = ev(SUPE_SET, (int)(param_find("sup.on_pressure") - param_table), SUP_SAFE_DISABLE, -1,
           "SIGHUP reload");
    eventlog_describe(&e, &f);
    assert_string_equal(f.text, "12.345 SET sup.on_pressure = disable (SIGHUP reload)");
}

/* The journal's fields, composed as they are sent. */
static void test_journal_fields(void **state)
{
    (void)state;
    char out[EVENTLOG_JOURNAL_FIELDS][EVENTLOG_FIELD_MAX];
    struct eventlog_fields f;
    struct sup_event e = ev(SUPE_RAISE, SUPF_PRESSURE_STALE, 0.0512, SUP_SAFE_HOLD, "");
    eventlog_describe(&e, &f);
    int n = eventlog_journal_fields(&f, out);
    for (int i = 0; i < n; i++)
        print_message("  %s\n", out[i]);
    const char *want[] = {
        "MESSAGE=12.345 FAULT pressure.stale (value 51.2 ms) -> hold the pressure",
        "PRIORITY=3",
        "SYSLOG_IDENTIFIER=accumctl",
        "ACCUM_EVENT=FAULT",
        "ACCUM_CODE=pressure.stale",
        "ACCUM_VALUE=51.2",
        "ACCUM_UNIT=ms"};
    assert_int_equal(n, 7);
    for (int i = 0; i < n; i++)
        assert_string_equal(out[i], want[i]);
    e = ev(SUPE_SET, (int)(param_find("pid.kp") - param_table), 0.003 / PSI, -1,
           "recipe thin, socket, user alice uid 1000");
    eventlog_describe(&e, &f);
    n = eventlog_journal_fields(&f, out);
    for (int i = 0; i < n; i++)
        print_message("  %s\n", out[i]);
    assert_int_equal(n, 8);
    assert_string_equal(out[1], "PRIORITY=6");
    assert_string_equal(out[3], "ACCUM_EVENT=SET");
    assert_string_equal(out[4], "ACCUM_CODE=pid.kp");
    assert_string_equal(out[5], "ACCUM_VALUE=0.003");
    assert_string_equal(out[6], "ACCUM_UNIT=1/psi");
    assert_string_equal(out[7], "ACCUM_SOURCE=recipe thin, socket, user alice uid 1000");
    e = ev(SUPE_STATE, SUP_RUN, NAN, -1, "");
    eventlog_describe(&e, &f);
    n = eventlog_journal_fields(&f, out);
    assert_int_equal(n, 5);
    assert_string_equal(out[1], "PRIORITY=5");
    assert_string_equal(out[4], "ACCUM_CODE=RUN");
}

/* events.journal: on, off, and auto by the socket's presence (a socket, not any file). */
static void test_journal_wanted(void **state)
{
    (void)state;
    char dir[] = "/tmp/test_eventlog.XXXXXX";
    assert_non_null(mkdtemp(dir));
    char sock[64], file[64];
    snprintf(sock, sizeof sock, "%s/socket", dir);
    snprintf(file, sizeof file, "%s/file", dir);
    assert_true(eventlog_journal_wanted(EVENTLOG_JOURNAL_ON, sock));
    assert_false(eventlog_journal_wanted(EVENTLOG_JOURNAL_OFF, sock));
    assert_false(eventlog_journal_wanted(EVENTLOG_JOURNAL_AUTO, sock));
    FILE *fp = fopen(file, "w");
    assert_non_null(fp);
    fclose(fp);
    assert_false(eventlog_journal_wanted(EVENTLOG_JOURNAL_AUTO, file));
    int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    snprintf(a.sun_path, sizeof a.sun_path, "%s", sock);
    assert_int_equal(bind(fd, (struct sockaddr *)&a, sizeof a), 0);
    assert_true(eventlog_journal_wanted(EVENTLOG_JOURNAL_AUTO, sock));
    assert_false(eventlog_journal_wanted(EVENTLOG_JOURNAL_OFF, sock));
    close(fd);
    unlink(sock);
    unlink(file);
    rmdir(dir);
}

/* A socket client's source: its user by name and uid, from SO_PEERCRED. */
static void test_peer_source(void **state)
{
    (void)state;
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    char got[SUP_SOURCE_MAX], want[SUP_SOURCE_MAX];
    ctlsock_peer_source(sv[0], got, sizeof got);
    struct passwd *pw = getpwuid(getuid());
    if (pw)
        snprintf(want, sizeof want, "socket, user %s uid %u", pw->pw_name, (unsigned)getuid());
    else
        snprintf(want, sizeof want, "socket, uid %u", (unsigned)getuid());
    print_message("peer: %s\n", got);
    assert_string_equal(got, want);
    close(sv[0]);
    close(sv[1]);
    int fd = socket(AF_INET, SOCK_STREAM, 0); /* no peer credentials: just "socket" */
    ctlsock_peer_source(fd, got, sizeof got);
    assert_string_equal(got, "socket");
    close(fd);
}

/* The file log: the supervisor's events through the ring (the source copied with the SET) to
 * the file's lines. */
static void test_file_lines(void **state)
{
    (void)state;
    static struct supervisor sup;
    struct sup_cfg cfg = {0};
    struct ctl_model m = {0};
    sup_init(&sup, &cfg, &m);
    int kp = (int)(param_find("pid.kp") - param_table);
    sup_note_from(&sup, 1000000000ULL, SUPE_SET, kp, 0.003 / PSI, "HMI 10.0.0.5:50123");
    sup_note(&sup, 2000000000ULL, SUPE_RAISE, SUPF_PRESSURE_RANGE, 6.4728e6);
    char path[] = "/tmp/test_eventlog.XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    static struct eventlog l;
    char err[256];
    assert_int_equal(eventlog_open(&l, path, &sup, err, sizeof err), 0);
    assert_false(l.journal); /* off unless asked for */
    assert_int_equal(eventlog_drain(&l), 2);
    eventlog_close(&l, NULL);
    FILE *f = fopen(path, "r");
    char line[2][320];
    assert_non_null(fgets(line[0], sizeof line[0], f));
    assert_non_null(fgets(line[1], sizeof line[1], f));
    fclose(f);
    unlink(path);
    print_message("%s%s", line[0], line[1]);
    assert_non_null(strstr(line[0], " 1.000 SET pid.kp = 0.003 1/psi (HMI 10.0.0.5:50123)\n"));
    assert_non_null(strstr(line[1], " 2.000 FAULT pressure.range (value 938.8 psi) -> "));
}

/* --journal: a fault and a note sent to the running journal and read back with journalctl. */
static int journal_check(void)
{
    if (access(EVENTLOG_JOURNAL_SOCKET, F_OK) != 0 ||
        system("journalctl -q -n 0 >/dev/null 2>&1") != 0) {
        printf("SKIP: no journal here (%s, journalctl)\n", EVENTLOG_JOURNAL_SOCKET);
        return 77;
    }
    static struct supervisor sup;
    struct sup_cfg cfg = {0};
    struct ctl_model m = {0};
    sup_init(&sup, &cfg, &m);
    sup_note(&sup, 2000000000ULL, SUPE_RAISE, SUPF_PRESSURE_RANGE, 6.4728e6);
    static struct eventlog l;
    char err[256];
    if (eventlog_open(&l, "/dev/null", &sup, err, sizeof err) != 0)
        return 1;
    eventlog_set_journal(&l, EVENTLOG_JOURNAL_ON);
    if (!l.journal) {
        printf("SKIP: built without libsystemd\n");
        return 77;
    }
    char tag[64];
    snprintf(tag, sizeof tag, "journal check %ld.%d", (long)time(NULL), (int)getpid());
    eventlog_note(&l, tag);
    eventlog_drain(&l);
    eventlog_close(&l, NULL);
    char cmd[256];
    snprintf(cmd, sizeof cmd,
             "journalctl -q -o verbose _PID=%d ACCUM_CODE=pressure.range 2>/dev/null",
             (int)getpid());
    for (int tries = 0; tries < 50; tries++) {
        FILE *p = popen(cmd, "r");
        char buf[512];
        int have = 0;
        while (p && fgets(buf, sizeof buf, p)) {
            have |= strstr(buf, "PRIORITY=3") ? 1 : 0;
            have |= strstr(buf, "ACCUM_UNIT=psi") ? 2 : 0;
            have |= strstr(buf, "ACCUM_VALUE=938.8") ? 4 : 0;
            have |= strstr(buf, "ACCUM_EVENT=FAULT") ? 8 : 0;
        }
        if (p)
            pclose(p);
        if (have == 15) {
            printf("journal: the fault is there with PRIORITY=3, ACCUM_EVENT=FAULT, "
                   "ACCUM_VALUE=938.8, ACCUM_UNIT=psi\n");
            return 0;
        }
        struct timespec ts = {0, 100000000};
        nanosleep(&ts, NULL);
    }
    printf("FAIL: the fault is not in the journal (%s)\n", cmd);
    return 1;
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "--journal"))
        return journal_check();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fault_values),   cmocka_unit_test(test_describe),
        cmocka_unit_test(test_journal_fields), cmocka_unit_test(test_journal_wanted),
        cmocka_unit_test(test_peer_source),    cmocka_unit_test(test_file_lines),
    };
    return accum_run_tests(tests, NULL, NULL);
}
