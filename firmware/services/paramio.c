/* paramio.c - see paramio.h. */
#include "paramio.h"
#include "ctlsock.h"
#include "sockclient.h"

#include <assert.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The reader's longest line, its newline apart (inih's INI_MAX_LINE, 200, holds the newline). */
#define INI_LINE_MAX 199

/* Whether the number text, read in the unit of scale s as unit_parse reads it (strtod, then
 * times s), gives si: the same double, its sign too (-0 is not 0). */
static bool reads_as(const char *num, double s, double si)
{
    double v = strtod(num, NULL) * s;
    return v == si && signbit(v) == signbit(si);
}

/* num, found with `prec` digits, written out in whole: "780" rather than "7.8e+02" (%g's
 * exponent once the integer part has more digits than the precision). The number it reads as
 * is the same; kept as it is if the text would not read back (it does, being nearer). */
static void widen(char *num, size_t len, int prec, double s, double si)
{
    double d = strtod(num, NULL);
    double a = fabs(d);
    int digits = a >= 1.0 ? (int)floor(log10(a)) + 1 : 0;
    if (digits <= prec || digits > 17)
        return;
    char wide[40];
    snprintf(wide, sizeof wide, "%.*g", digits, d);
    if (reads_as(wide, s, si))
        snprintf(num, len, "%s", wide);
}

/* The shortest "%.*g" text of a double near si / s that reads back as si in the unit of scale
 * s. The quotient is rounded, and so is the product on the way back: the double whose text
 * reads back may be a few units in the last place from it. Returns false if none does. */
static bool exact_in(double si, double s, char *num, size_t len)
{
    const double y0 = si / s;
    for (int prec = 1; prec <= 17; prec++) {
        double up = y0, down = y0;
        for (int k = 0; k <= 4; k++) {
            snprintf(num, len, "%.*g", prec, up);
            if (!reads_as(num, s, si))
                snprintf(num, len, "%.*g", prec, down);
            if (reads_as(num, s, si)) {
                widen(num, len, prec, s, si);
                return true;
            }
            up = nextafter(up, INFINITY);
            down = nextafter(down, -INFINITY);
        }
    }
    return false;
}

int param_format_exact(const struct accum_config *c, const struct param_def *p, char *buf,
                       size_t len, char *err, size_t errlen)
{
    if (p->type != PT_REAL) {
        param_format(c, p, buf, len); /* whole numbers, choices, booleans and texts are exact */
        return 0;
    }
    double si = param_value_si(c, p);
    char num[40];
    if (!isfinite(si)) {
        snprintf(err, errlen, "%s: not a finite value", p->name);
        return -1;
    }
    if (exact_in(si, unit_scale(p->q, p->unit), num, sizeof num)) {
        snprintf(buf, len, "%s%s%s", num, p->unit[0] ? " " : "", p->unit);
        return 0;
    }
    /* A value entered in another unit (5.4 MPa for a psi parameter) may have no number in the
     * display unit that reads back to it; in another unit of its quantity it has one, in the SI
     * unit always (times 1 is exact). A unit without a symbol cannot be named: a bare number is
     * read in the display unit. */
    for (int i = 0; i < p->q->n; i++) {
        const struct unit *u = &p->q->units[i];
        if (!u->sym[0] || !strcmp(u->sym, p->unit) || !exact_in(si, u->scale, num, sizeof num))
            continue;
        snprintf(buf, len, "%s %s", num, u->sym);
        return 0;
    }
    snprintf(err, errlen, "%s: %.17g %s (SI) has no text that reads back to it", p->name, si,
             p->q->units[0].sym);
    return -1;
}

/* The section of a name: up to its last dot ("" for a top-level name), and the key after it. */
static size_t section_len(const char *name)
{
    const char *dot = strrchr(name, '.');
    return dot ? (size_t)(dot - name) : 0;
}

static const char *key_of(const char *name)
{
    const char *dot = strrchr(name, '.');
    return dot ? dot + 1 : name;
}

static bool same_section(const char *a, const char *b)
{
    size_t n = section_len(a);
    return n == section_len(b) && strncmp(a, b, n) == 0;
}

int param_ini_check(const struct param_def *p, const char *value, char *err, size_t errlen)
{
    size_t n = strlen(value);
    size_t line = strlen(key_of(p->name)) + 3 + n;
    if (n && (isspace((unsigned char)value[0]) || isspace((unsigned char)value[n - 1]))) {
        snprintf(err, errlen,
                 "%s: '%s' begins or ends with white space, which the INI reader strips", p->name,
                 value);
        return -1;
    }
    for (size_t i = 0; i < n; i++) {
        if (value[i] == ';' && (i == 0 || isspace((unsigned char)value[i - 1]))) {
            snprintf(err, errlen,
                     "%s: '%s' has a ';' after white space, where the INI reader ends the value "
                     "(an inline comment)",
                     p->name, value);
            return -1;
        }
    }
    if (line > INI_LINE_MAX) {
        snprintf(err, errlen, "%s: its INI line would be %zu characters, the reader's most %d",
                 p->name, line, INI_LINE_MAX);
        return -1;
    }
    return 0;
}

/* The most parameters the INI order is built for (the table has some 470). */
#define INI_ORDER_MAX 2048

/* The INI order into ord: the table's indices, top-level names first, then each section in the
 * order the table first names it, its names in table order. A section named again further down
 * the table (can.*, model.*) is written once. Returns 0, or -1 with the message. */
static int ini_order(size_t *ord, char *err, size_t errlen)
{
    if (param_count > INI_ORDER_MAX) {
        snprintf(err, errlen, "%zu parameters: the INI order is built for %d", param_count,
                 INI_ORDER_MAX);
        return -1;
    }
    static_assert(INI_ORDER_MAX <= 65535, "the section lengths' type");
    unsigned short sec[INI_ORDER_MAX]; /* each name's section length */
    bool taken[INI_ORDER_MAX] = {false};
    size_t n = 0;
    for (size_t i = 0; i < param_count; i++) {
        sec[i] = (unsigned short)section_len(param_table[i].name);
        if (sec[i] == 0)
            ord[n++] = i;
    }
    for (size_t i = 0; i < param_count; i++) {
        if (sec[i] == 0 || taken[i])
            continue;
        /* the section's first name: it and every later one of the section */
        for (size_t j = i; j < param_count; j++) {
            if (sec[j] == sec[i] && !taken[j] &&
                !strncmp(param_table[j].name, param_table[i].name, sec[i])) {
                ord[n++] = j;
                taken[j] = true;
            }
        }
    }
    return 0;
}

size_t params_ini_count(void)
{
    return param_count + 1;
}

/* The text of position k (see params_ini_chunk) into buf. Returns its length, or -1. */
static int ini_position(const struct accum_config *c, const size_t *ord, size_t k, char *buf,
                        size_t len, char *err, size_t errlen)
{
    if (k == 0)
        return snprintf(buf, len,
                        "# accumctl parameters: every one, its value in its display unit (a value "
                        "entered in\n# another unit that the display unit cannot give back "
                        "exactly is in the SI unit);\n# read back by --config to the same "
                        "values. 'accumctl params' says what each one is.\n");
    const struct param_def *p = &param_table[ord[k - 1]];
    char val[512], head[160] = "";
    if (param_format_exact(c, p, val, sizeof val, err, errlen) != 0)
        return -1;
    if (p->type == PT_STRING && param_ini_check(p, val, err, errlen) != 0)
        return -1;
    size_t sec = section_len(p->name);
    if (sec && (k == 1 || !same_section(param_table[ord[k - 2]].name, p->name)))
        snprintf(head, sizeof head, "\n[%.*s]\n", (int)sec, p->name);
    return snprintf(buf, len, "%s%s =%s%s\n", head, key_of(p->name), val[0] ? " " : "", val);
}

size_t params_ini_chunk(const struct accum_config *c, size_t from, char *buf, size_t len, char *err,
                        size_t errlen)
{
    size_t used = 0, k = from;
    if (len == 0) {
        snprintf(err, errlen, "no room for the INI text");
        return (size_t)-1;
    }
    buf[0] = '\0';
    size_t ord[INI_ORDER_MAX];
    if (ini_order(ord, err, errlen) != 0)
        return (size_t)-1;
    for (; k < params_ini_count(); k++) {
        char line[1024];
        int n = ini_position(c, ord, k, line, sizeof line, err, errlen);
        if (n < 0)
            return (size_t)-1;
        if (used + (size_t)n + 1 > len) {
            if (k == from) {
                snprintf(err, errlen, "no room for the INI text of position %zu", k);
                return (size_t)-1;
            }
            break;
        }
        memcpy(buf + used, line, (size_t)n + 1);
        used += (size_t)n;
    }
    return k;
}

int params_write_ini(const struct accum_config *c, FILE *out, char *err, size_t errlen)
{
    size_t ord[INI_ORDER_MAX];
    if (ini_order(ord, err, errlen) != 0)
        return -1;
    for (size_t k = 0; k < params_ini_count(); k++) {
        char line[1024];
        if (ini_position(c, ord, k, line, sizeof line, err, errlen) < 0)
            return -1;
        fputs(line, out);
    }
    return 0;
}

int params_print_diff(const struct accum_config *a, const struct accum_config *b, FILE *out,
                      char *err, size_t errlen)
{
    int n = 0;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        double va = param_value_si(a, p), vb = param_value_si(b, p);
        /* by the bits: -0 and 0 read differently too */
        if (p->type == PT_STRING ? !param_differs(a, b, p) : memcmp(&va, &vb, sizeof va) == 0)
            continue;
        char ta[512], tb[512];
        if (param_format_exact(a, p, ta, sizeof ta, err, errlen) != 0 ||
            param_format_exact(b, p, tb, sizeof tb, err, errlen) != 0)
            return -1;
        if (p->type == PT_STRING)
            fprintf(out, "%s: \"%s\" -> \"%s\"\n", p->name, ta, tb);
        else
            fprintf(out, "%s: %s -> %s\n", p->name, ta, tb);
        n++;
    }
    return n;
}

void params_dump_reply(const struct accum_config *cfg, unsigned long gen, const char *from,
                       char *out, size_t len)
{
    char *end = NULL;
    errno = 0;
    unsigned long k = from[0] ? strtoul(from, &end, 10) : 0;
    if (from[0] && (end == from || *end || errno || !isdigit((unsigned char)from[0]) ||
                    k >= params_ini_count())) {
        snprintf(out, len, "error: dump %s: FROM must be a whole number 0 .. %zu\n", from,
                 params_ini_count() - 1);
        return;
    }
    char err[512];
    const size_t tail = 80; /* the ok line */
    size_t next =
        len > tail ? params_ini_chunk(cfg, k, out, len - tail, err, sizeof err) : (size_t)-1;
    if (next == (size_t)-1) {
        snprintf(out, len, "error: dump: %s\n", len > tail ? err : "no room for the reply");
        return;
    }
    size_t used = strlen(out);
    snprintf(out + used, len - used, "ok dump %zu %zu %lu\n", next, params_ini_count(), gen);
}

/* The chunks' text, as the lines come: the whole configuration's. */
struct dump_text {
    char buf[1 << 17];
    size_t used;
};

static int dump_line(void *user, const char *line)
{
    struct dump_text *t = user;
    size_t n = strlen(line);
    if (t->used + n + 1 >= sizeof t->buf)
        return -1;
    memcpy(t->buf + t->used, line, n);
    t->buf[t->used + n] = '\n';
    t->used += n + 1;
    return 0;
}

/* "dump FROM" once: its chunk into t, its "ok dump NEXT COUNT GEN" read into next and gen.
 * Returns 0, or the client's 1 or 2 with the message. */
static int dump_chunk(const char *path, size_t from, struct dump_text *t, size_t *next,
                      unsigned long *gen, char *err, size_t errlen)
{
    char cmd[32];
    snprintf(cmd, sizeof cmd, "dump %zu", from);
    /* A server that takes no connection or never answers must not hold the client for ever. */
    const struct sockclient_req q = {.path = path,
                                     .line = cmd,
                                     .deadline_s = CTLSOCK_CLIENT_TIMEOUT_S,
                                     .sink = dump_line,
                                     .user = t};
    static struct sockclient_reply r;
    int rc = sockclient_request(&q, &r);
    size_t count;
    char junk;
    if (r.end == SOCKCLIENT_SINK) {
        snprintf(err, errlen, "--socket %s: dump: more than %zu bytes", path, sizeof t->buf - 1);
        return 1;
    }
    if (rc == 2) {
        snprintf(err, errlen, "%s%s", r.err,
                 r.end == SOCKCLIENT_NO_SERVER ? " (is accumctl run going?)" : "");
        /* 1: a server that did not answer in time, or in whole */
        return r.end == SOCKCLIENT_SLOW || r.end == SOCKCLIENT_ENDED ? 1 : 2;
    }
    if (rc != 0 || sscanf(r.last, "ok dump %zu %zu %lu%c", next, &count, gen, &junk) != 3 ||
        count != params_ini_count() || *next <= from || *next > count) {
        snprintf(err, errlen, "--socket %s: dump: %s", path, r.last);
        return 1;
    }
    return 0;
}

int params_dump_client(const char *path, FILE *out, char *err, size_t errlen)
{
    static struct dump_text text;
    /* A set or a reload between two chunks would join two configurations: start again, a few
     * times (an operator's sets are seconds apart; each dump is a few milliseconds). */
    for (int attempt = 0; attempt < 5; attempt++) {
        size_t from = 0;
        unsigned long gen0 = 0;
        bool again = false;
        text.used = 0;
        while (from < params_ini_count()) {
            size_t next;
            unsigned long gen;
            int rc = dump_chunk(path, from, &text, &next, &gen, err, errlen);
            if (rc)
                return rc;
            if (from == 0)
                gen0 = gen;
            else if (gen != gen0) {
                again = true;
                break;
            }
            from = next;
        }
        if (again)
            continue;
        fwrite(text.buf, 1, text.used, out);
        return 0;
    }
    snprintf(err, errlen,
             "--socket %s: dump: the configuration kept changing while it was read (5 tries)",
             path);
    return 1;
}

/* Text for a Markdown table's cell: a | would end the cell. */
static void md_cell(FILE *out, const char *s)
{
    for (; *s; s++) {
        if (*s == '|')
            fputc('\\', out);
        fputc(*s, out);
    }
}

/* The dotted name's first part ("pid" of "pid.kp"), or "" for a name without a dot. */
static size_t md_section(const char *name, char *buf, size_t len)
{
    const char *dot = strchr(name, '.');
    size_t n = dot ? (size_t)(dot - name) : 0;
    if (n >= len)
        n = len - 1;
    memcpy(buf, name, n);
    buf[n] = '\0';
    return n;
}

static void md_row(const struct accum_config *d, const struct param_def *p, FILE *out);

void params_write_markdown(const struct accum_config *d, FILE *out)
{
    fprintf(out,
            "# Parameters\n\n"
            "Every parameter of accumctl and accumlab, from the parameter table itself: this page "
            "is\nwritten by `accumctl params --markdown > docs/parameters.md`, and the test "
            "`params_doc`\nfails when it differs from the table. Do not edit it by hand.\n\n"
            "A configuration starts from the defaults below, then `--preset NAME`, then `--config "
            "FILE`\n(an INI file: `name = value` lines, `[section]` for the dotted names), then "
            "each\n`--set name=value` in order. A value may carry any unit of its quantity "
            "(`780psi`,\n`5.4MPa`, `561ft/min`); a bare number is in the unit shown. *live*: may "
            "change while\nthe controller runs (`accumctl set`, SIGHUP's reload, a recipe); "
            "*restart*: read at\nthe start only. *for*: line = the controller and the daemon on "
            "a real line; model =\nthe controller's model of the plant (set it to the line's); "
            "sim = the simulated plant\nand run only (accumlab).\n");
    /* A section a table, in the order the table first names it; its rows in table order. */
    for (size_t k = 0; k < param_count; k++) {
        char sec[64], seen[64];
        md_section(param_table[k].name, sec, sizeof sec);
        bool first = true;
        for (size_t j = 0; j < k && first; j++)
            first = md_section(param_table[j].name, seen, sizeof seen) != strlen(sec) ||
                    strcmp(seen, sec) != 0;
        if (!first)
            continue;
        fprintf(out, "\n## %s\n\n", sec[0] ? sec : "The strategy and its set-points");
        fprintf(out, "| name | default | range | units taken | set | for | what it is |\n"
                     "|---|---|---|---|---|---|---|\n");
        for (size_t i = k; i < param_count; i++) {
            const struct param_def *p = &param_table[i];
            char here[64];
            md_section(p->name, here, sizeof here);
            if (strcmp(here, sec) != 0)
                continue;
            md_row(d, p, out);
        }
    }
}

/* One parameter's row. */
static void md_row(const struct accum_config *d, const struct param_def *p, FILE *out)
{
    char val[64], range[256], units[256] = "";
    param_format(d, p, val, sizeof val);
    param_range_text(p, ", ", "characters", range, sizeof range);
    if (p->type == PT_REAL && p->q && p->q->n > 1)
        unit_list(p->q, units, sizeof units);
    fprintf(out, "| `%s` | ", p->name);
    md_cell(out, val[0] ? val : "\"\"");
    fputs(" | ", out);
    md_cell(out, range);
    fputs(" | ", out);
    md_cell(out, units);
    fprintf(out, " | %s | %s | ", (p->flags & PF_LIVE) ? "live" : "restart", param_group(p));
    md_cell(out, p->help);
    fputs(" |\n", out);
}
