/* check.h - the tests' comparisons of numbers, which say on failure what they compared: the
 * expressions as written, their values and the tolerance or limit. Each is the plain C test it
 * replaces, with the same operator (strict stays strict), on doubles, each argument evaluated
 * once: a NaN fails every one of them, as it failed the comparison it replaces.
 *
 *   assert_near(a, e, tol)        |a - e| <= tol
 *   assert_near_lt(a, e, tol)     |a - e| <  tol
 *   assert_near_rel(a, e, rel)    |a - e| <= rel |e|
 *   assert_below(a, limit)        a <  limit
 *   assert_at_most(a, limit)      a <= limit
 *   assert_above(a, limit)        a >  limit
 *   assert_at_least(a, limit)     a >= limit
 *   assert_within(a, lo, hi)      lo < a < hi
 *
 * And the test programs' main: accum_run_tests(tests, setup, teardown) is
 * cmocka_run_group_tests, which runs only the case ACCUM_TEST_FILTER names (a cmocka test
 * filter: a name, or a pattern with * and ?) if it is set, and with ACCUM_TEST_LIST set prints
 * the cases' names, one a line, and runs none (tests/each_alone.sh runs each case alone). */
#ifndef CHECK_H
#define CHECK_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define assert_near(a, e, tol)    check_near_((a), (e), (tol), 1, #a, #e, #tol, __FILE__, __LINE__)
#define assert_near_lt(a, e, tol) check_near_((a), (e), (tol), 0, #a, #e, #tol, __FILE__, __LINE__)
#define assert_near_rel(a, e, rel)                                                                 \
    check_near_rel_((a), (e), (rel), #a, #e, #rel, __FILE__, __LINE__)
#define assert_below(a, limit)   check_cmp_((a), (limit), CHECK_LT_, #a, #limit, __FILE__, __LINE__)
#define assert_at_most(a, limit) check_cmp_((a), (limit), CHECK_LE_, #a, #limit, __FILE__, __LINE__)
#define assert_above(a, limit)   check_cmp_((a), (limit), CHECK_GT_, #a, #limit, __FILE__, __LINE__)
#define assert_at_least(a, limit)                                                                  \
    check_cmp_((a), (limit), CHECK_GE_, #a, #limit, __FILE__, __LINE__)
#define assert_within(a, lo, hi) check_within_((a), (lo), (hi), #a, #lo, #hi, __FILE__, __LINE__)

#define accum_run_tests(tests, setup, teardown)                                                    \
    (check_filter_((tests), sizeof(tests) / sizeof((tests)[0]))                                    \
         ? 0                                                                                       \
         : cmocka_run_group_tests(tests, setup, teardown))

enum check_op_ { CHECK_LT_, CHECK_LE_, CHECK_GT_, CHECK_GE_ };

/* An expression and its value: "x = 1.5", or only "1.5" where the expression is that number. */
static inline const char *check_show_(char *buf, size_t len, const char *expr, double v)
{
    char num[40];
    snprintf(num, sizeof num, "%.12g", v);
    char *end;
    double lit = strtod(expr, &end);
    if (end != expr && *end == '\0' && lit == v)
        snprintf(buf, len, "%s", expr);
    else
        snprintf(buf, len, "%s = %s", expr, num);
    return buf;
}

static inline void check_near_(double a, double e, double tol, int or_equal, const char *as,
                               const char *es, const char *ts, const char *file, int line)
{
    double d = fabs(a - e);
    if (or_equal ? d <= tol : d < tol)
        return;
    char ba[256], be[256], bt[256];
    print_error("ERROR: %s not within %s (%s) of %s: |difference| %.6g\n",
                check_show_(ba, sizeof ba, as, a), check_show_(bt, sizeof bt, ts, tol),
                or_equal ? "<=" : "<", check_show_(be, sizeof be, es, e), d);
    _fail(file, line);
}

static inline void check_near_rel_(double a, double e, double rel, const char *as, const char *es,
                                   const char *rs, const char *file, int line)
{
    double d = fabs(a - e);
    if (d <= rel * fabs(e))
        return;
    char ba[256], be[256], br[256];
    print_error("ERROR: %s not within %s relative (<=) of %s: |difference| %.6g, %.6g of it\n",
                check_show_(ba, sizeof ba, as, a), check_show_(br, sizeof br, rs, rel),
                check_show_(be, sizeof be, es, e), d, d / fabs(e));
    _fail(file, line);
}

static inline void check_cmp_(double a, double limit, enum check_op_ op, const char *as,
                              const char *ls, const char *file, int line)
{
    static const char *const what[] = {"below", "at most", "above", "at least"};
    static const char *const sym[] = {"<", "<=", ">", ">="};
    int ok = op == CHECK_LT_   ? a < limit
             : op == CHECK_LE_ ? a <= limit
             : op == CHECK_GT_ ? a > limit
                               : a >= limit;
    if (ok)
        return;
    char ba[256], bl[256];
    print_error("ERROR: %s not %s (%s) %s\n", check_show_(ba, sizeof ba, as, a), what[op], sym[op],
                check_show_(bl, sizeof bl, ls, limit));
    _fail(file, line);
}

static inline void check_within_(double a, double lo, double hi, const char *as, const char *los,
                                 const char *his, const char *file, int line)
{
    if (lo < a && a < hi)
        return;
    char ba[256], bl[256], bh[256];
    print_error("ERROR: %s not strictly between %s and %s\n", check_show_(ba, sizeof ba, as, a),
                check_show_(bl, sizeof bl, los, lo), check_show_(bh, sizeof bh, his, hi));
    _fail(file, line);
}

/* ACCUM_TEST_LIST and ACCUM_TEST_FILTER (above): 1 where the cases were listed, nothing to run. */
static inline int check_filter_(const struct CMUnitTest *tests, size_t n)
{
    if (getenv("ACCUM_TEST_LIST")) {
        for (size_t i = 0; i < n; i++)
            printf("%s\n", tests[i].name);
        return 1;
    }
    const char *f = getenv("ACCUM_TEST_FILTER");
    if (f && *f)
        cmocka_set_test_filter(f);
    return 0;
}

#endif
