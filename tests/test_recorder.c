/* The flight recorder's ring: it keeps the newest rows across its wrap; a reader racing the loop
 * never keeps a torn or overwritten row (a writer thread at full speed against a ring of 32
 * rows); a fault raised writes one file of the rows before and after it, named for it, with its
 * line in the event log, and a fault raised while one is being gathered makes no second file;
 * the socket's `record` answers with the CSV's header, the rows and "ok", and refuses what it
 * cannot do; a ring too large for the recorder is refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <dirent.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "check.h"
#include "recorder.h"
#include "supervisor.h"

/* A row whose every field says which row it is. */
static void fill(struct rec_row *w, uint64_t i)
{
    memset(w, 0, sizeof *w);
    w->t_s = (double)i;
    for (int k = 0; k < 16; k++) {
        float x = (float)(i % 100000) + (float)k * 0.25f;
        memcpy((char *)w + offsetof(struct rec_row, v_p) + (size_t)k * sizeof x, &x, sizeof x);
    }
    w->mode = (uint8_t)(i % 5);
}

static bool row_is(const struct rec_row *w, uint64_t i)
{
    if (w->t_s != (double)i || w->mode != (uint8_t)(i % 5))
        return false;
    for (int k = 0; k < 16; k++) {
        float x;
        memcpy(&x, (const char *)w + offsetof(struct rec_row, v_p) + (size_t)k * sizeof x,
               sizeof x);
        if (x != (float)(i % 100000) + (float)k * 0.25f)
            return false;
    }
    return true;
}

static struct recorder rec;

/* seconds and after at a tick of 1 s: the ring is seconds + after + 16 rows (its margin). */
static void start(double seconds, double after, const char *dir, const char *events,
                  const struct supervisor *sup)
{
    struct recorder_cfg c = {.seconds_s = seconds, .after_s = after};
    snprintf(c.dir, sizeof c.dir, "%s", dir ? dir : "");
    char err[256];
    assert_int_equal(recorder_init(&rec, &c, 1.0, sup, events, err, sizeof err), 0);
}

static void test_wrap(void **st)
{
    (void)st;
    start(16, 0, NULL, NULL, NULL);
    assert_true(rec.cap == 32);
    struct rec_row w;
    for (uint64_t i = 0; i < 1000; i++) {
        fill(&w, i);
        recorder_push(&rec, &w, i);
    }
    static struct rec_row out[64];
    uint64_t first;
    size_t n = recorder_copy(&rec, 1000 - 16, 1000, out, &first);
    assert_int_equal(n, 16);
    assert_true(first == 1000 - 16);
    for (size_t k = 0; k < n; k++)
        assert_true(row_is(&out[k], first + k));
    /* Asked for more than the ring holds: what it holds, the newest cap rows. */
    n = recorder_copy(&rec, 0, 1000, out, &first);
    assert_int_equal(n, 32);
    assert_true(first == 1000 - 32);
    assert_true(row_is(&out[31], 999));
    recorder_close(&rec);
}

static atomic_bool writer_stop;
static void *writer(void *arg)
{
    (void)arg;
    struct rec_row w;
    for (uint64_t i = 0; !atomic_load(&writer_stop); i++) {
        fill(&w, i);
        recorder_push(&rec, &w, i);
    }
    return NULL;
}

/* The loop's side in a thread pushing as fast as it can, into a ring of 32 rows; the reader
 * asks for the whole ring, whose oldest rows are being overwritten as it copies them: every row
 * it keeps is whole (each field its row's), in order, and the newest are there. */
static void test_race(void **st)
{
    (void)st;
    start(16, 0, NULL, NULL, NULL);
    atomic_store(&writer_stop, false);
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, writer, NULL), 0);
    static struct rec_row out[64];
    unsigned long copies = 0, kept = 0, dropped = 0;
    while (recorder_head(&rec) < 1000) /* the writer under way */
        sched_yield();
    while (copies < 20000 || recorder_head(&rec) < 200000) {
        uint64_t to = recorder_head(&rec), first;
        uint64_t from = to > rec.cap ? to - rec.cap : 0;
        size_t n = recorder_copy(&rec, from, to, out, &first);
        assert_true(first >= from && first + n == to);
        for (size_t k = 0; k < n; k++)
            if (!row_is(&out[k], first + k))
                fail_msg("row %llu torn", (unsigned long long)(first + k));
        copies++;
        kept += n;
        dropped += (unsigned long)(to - from - n);
    }
    atomic_store(&writer_stop, true);
    pthread_join(th, NULL);
    print_message("%lu copies of the whole ring against the writer: %lu rows kept, %lu dropped "
                  "as overwritten meanwhile\n",
                  copies, kept, dropped);
    recorder_close(&rec);
}

static char dir[64];

/* The files in dir named fault-*; their count, the last one's name. */
static int fault_files(char *name, size_t len)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (!strncmp(e->d_name, "fault-", 6)) {
            n++;
            snprintf(name, len, "%s/%s", dir, e->d_name);
        }
    closedir(d);
    return n;
}

static int count_lines(const char *path, char *first, char *last, size_t len)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char line[600];
    int n = 0;
    while (fgets(line, sizeof line, f)) {
        if (n == 1)
            snprintf(first, len, "%s", line);
        snprintf(last, len, "%s", line);
        n++;
    }
    fclose(f);
    return n;
}

/* A pressure fault raised at row 50 (the load-cell one raised at row 52 joins it): 10 rows up to
 * and with the fault's and 3 after, in one file named for the pressure's; the event log names
 * it; the shutdown's own fault writes none; a fault raised after the file is written makes
 * another. */
static void test_fault_file(void **st)
{
    (void)st;
    snprintf(dir, sizeof dir, "/tmp/test_recorder-XXXXXX");
    assert_non_null(mkdtemp(dir));
    char events[128];
    snprintf(events, sizeof events, "%s/ev.log", dir);
    static struct supervisor sup;
    memset(&sup, 0, sizeof sup);
    start(10, 3, dir, events, &sup);
    struct rec_row w;
    uint64_t i = 0;
    for (; i < 60; i++) {
        sup.latched[SUPF_PRESSURE_STALE] = i >= 50;
        sup.latched[SUPF_LOAD_CELL_NAN] = i >= 52;
        fill(&w, i);
        recorder_push(&rec, &w, i * 1000000000ULL);
        int wrote = recorder_poll(&rec, false);
        assert_int_equal(wrote, i == 53);
    }
    char name[400], first[600], last[600];
    assert_int_equal(fault_files(name, sizeof name), 1);
    assert_non_null(strstr(name, "-pressure.stale.csv"));
    assert_int_equal(count_lines(name, first, last, sizeof first), 1 + 13);
    assert_true(!strncmp(first, "41.0000,", 8));
    assert_true(!strncmp(last, "53.0000,", 8));
    char head[600];
    FILE *f = fopen(name, "r");
    assert_non_null(fgets(head, sizeof head, f));
    fclose(f);
    assert_string_equal(head, RECORDER_CSV_HEADER);
    char ev[2][600];
    assert_int_equal(count_lines(events, ev[0], ev[1], sizeof ev[0]), 1);
    assert_non_null(strstr(ev[1], " 50.000 RECORDER "));
    assert_non_null(strstr(ev[1], name));
    assert_non_null(strstr(ev[1], "13 rows, 41.000 .. 53.000 s, 10.000 s before the fault "
                                  "pressure.stale and 3.000 s after"));
    /* The shutdown raises no file. */
    for (; i < 70; i++) {
        sup.latched[SUPF_SHUTDOWN] = true;
        fill(&w, i);
        recorder_push(&rec, &w, i * 1000000000ULL);
        assert_int_equal(recorder_poll(&rec, false), 0);
    }
    /* Acknowledged and raised again: a second file, its name free of the first's; at the end
     * (final) with the rows after it there are. */
    sup.latched[SUPF_PRESSURE_STALE] = false;
    fill(&w, i);
    recorder_push(&rec, &w, i * 1000000000ULL);
    i++;
    sup.latched[SUPF_PRESSURE_STALE] = true;
    fill(&w, i);
    recorder_push(&rec, &w, i * 1000000000ULL);
    assert_int_equal(recorder_poll(&rec, true), 1);
    assert_int_equal(fault_files(name, sizeof name), 2);
    assert_int_equal((int)rec.files, 2);
    recorder_close(&rec);
    char cmd[200];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

/* The command over a socketpair: its reply whole in buf. */
static void ask(const char *line, char *buf, size_t len, int *taken)
{
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    *taken = recorder_serve(&rec, line, sv[0]);
    close(sv[0]);
    size_t n = 0;
    ssize_t r;
    while (n < len - 1 && (r = read(sv[1], buf + n, len - 1 - n)) > 0)
        n += (size_t)r;
    buf[n] = '\0';
    close(sv[1]);
}

static void test_serve(void **st)
{
    (void)st;
    static char buf[65536];
    int taken;
    start(0, 0, NULL, NULL, NULL);
    ask("record 5", buf, sizeof buf, &taken);
    assert_int_equal(taken, 1);
    assert_string_equal(buf, "error: the recorder is off (recorder.seconds = 0)\n");
    recorder_close(&rec);
    start(20, 2, NULL, NULL, NULL);
    struct rec_row w;
    for (uint64_t i = 0; i < 100; i++) {
        fill(&w, i);
        recorder_push(&rec, &w, i);
    }
    ask("status", buf, sizeof buf, &taken);
    assert_int_equal(taken, 0);
    ask("recorder", buf, sizeof buf, &taken);
    assert_int_equal(taken, 0);
    ask("record 5", buf, sizeof buf, &taken);
    assert_int_equal(taken, 1);
    assert_true(!strncmp(buf, RECORDER_CSV_HEADER, strlen(RECORDER_CSV_HEADER)));
    assert_non_null(strstr(buf, "\n95.0000,"));
    assert_null(strstr(buf, "\n94.0000,"));
    assert_non_null(strstr(buf, "\nok 5 rows, 95.0000 .. 99.0000 s, every 1000 ms\n"));
    ask("record 0", buf, sizeof buf, &taken);
    assert_non_null(strstr(buf, "\n99.0000,"));
    assert_non_null(strstr(buf, "\nok 1 rows, 99.0000 .. 99.0000 s"));
    ask("record", buf, sizeof buf, &taken);
    assert_non_null(strstr(buf, "\nok 22 rows, 78.0000 .. 99.0000 s"));
    ask("record 23", buf, sizeof buf, &taken);
    assert_string_equal(buf, "error: record 23: more than the recorder keeps, 22 s "
                             "(recorder.seconds + recorder.after)\n");
    ask("record 0x10", buf, sizeof buf, &taken);
    assert_string_equal(buf, "error: record 0x10: SECONDS must be a number, 0 or more\n");
    ask("record -1", buf, sizeof buf, &taken);
    assert_string_equal(buf, "error: record -1: SECONDS must be a number, 0 or more\n");
    ask("record 1 2", buf, sizeof buf, &taken);
    assert_string_equal(buf, "error: record: unexpected '2' (record takes 1 argument, SECONDS)\n");
    recorder_close(&rec);
}

/* An hour at 1 kHz fits (3.6 million rows); at 10 kHz it is refused, naming the parameters. */
static void test_size_limit(void **st)
{
    (void)st;
    char err[256];
    struct recorder_cfg c = {.seconds_s = 3600, .after_s = 2};
    assert_int_equal(recorder_check(&c, 1e-3, err, sizeof err), 0);
    assert_int_equal(recorder_check(&c, 1e-4, err, sizeof err), -1);
    assert_non_null(strstr(err,
                           "recorder.seconds 3600 s and recorder.after 2 s at loop.period 0.1 ms "
                           "are 36030000 rows"));
    c.seconds_s = 0;
    assert_int_equal(recorder_check(&c, 1e-6, err, sizeof err), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wrap),       cmocka_unit_test(test_race),
        cmocka_unit_test(test_fault_file), cmocka_unit_test(test_serve),
        cmocka_unit_test(test_size_limit),
    };
    return accum_run_tests(tests, NULL, NULL);
}
