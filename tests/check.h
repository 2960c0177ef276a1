/* Minimal test macros for vibro's test executables: each failure prints the expression and both
 * values; a test executable runs the cases named on its command line (or all) and exits
 * non-zero when any check failed. */
#ifndef VIBRO_CHECK_H
#define VIBRO_CHECK_H

#include <math.h>
#include <stdio.h>
#include <string.h>

static int check_failures = 0;

#define CHECK(c)                                                                          \
    do {                                                                                  \
        if (!(c)) {                                                                       \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #c);         \
            check_failures++;                                                             \
        }                                                                                 \
    } while (0)

/* |a - b| <= tol (absolute) */
#define CHECK_NEAR(a, b, tol)                                                             \
    do {                                                                                  \
        double check_a_ = (a), check_b_ = (b), check_t_ = (tol);                          \
        if (!(fabs(check_a_ - check_b_) <= check_t_)) {                                   \
            fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g, %s = %.17g, |diff| = %.3g > %.3g\n", \
                    __FILE__, __LINE__, #a, check_a_, #b, check_b_, fabs(check_a_ - check_b_), check_t_); \
            check_failures++;                                                             \
        }                                                                                 \
    } while (0)

/* |a - b| <= tol * |b| (relative to the expected value b) */
#define CHECK_REL(a, b, tol)                                                              \
    do {                                                                                  \
        double check_a_ = (a), check_b_ = (b), check_t_ = (tol);                          \
        double check_r_ = fabs(check_a_ - check_b_) / fabs(check_b_);                     \
        if (!(check_r_ <= check_t_)) {                                                    \
            fprintf(stderr, "%s:%d: CHECK_REL failed: %s = %.17g, %s = %.17g, rel = %.3g > %.3g\n", \
                    __FILE__, __LINE__, #a, check_a_, #b, check_b_, check_r_, check_t_);  \
            check_failures++;                                                             \
        }                                                                                 \
    } while (0)

#define CHECK_STR_CONTAINS(hay, needle)                                                   \
    do {                                                                                  \
        const char *check_h_ = (hay), *check_n_ = (needle);                               \
        if (!check_h_ || !strstr(check_h_, check_n_)) {                                   \
            fprintf(stderr, "%s:%d: CHECK_STR_CONTAINS failed: \"%s\" not in \"%s\"\n",   \
                    __FILE__, __LINE__, check_n_, check_h_ ? check_h_ : "(null)");        \
            check_failures++;                                                             \
        }                                                                                 \
    } while (0)

typedef struct check_case {
    const char *name;
    void (*fn)(void);
} check_case;

/* Run the cases named in argv[1..] (all when none); returns the process exit status. */
static inline int check_main(int argc, char **argv, const check_case *cases, int ncases) {
    int ran = 0;
    for (int i = 0; i < ncases; i++) {
        int want = argc < 2;
        for (int a = 1; a < argc; a++)
            if (strcmp(argv[a], cases[i].name) == 0) want = 1;
        if (!want) continue;
        int before = check_failures;
        cases[i].fn();
        ran++;
        fprintf(stderr, "[%s] %s\n", check_failures == before ? " ok " : "FAIL", cases[i].name);
    }
    if (ran == 0) {
        fprintf(stderr, "no test case matched\n");
        return 2;
    }
    return check_failures ? 1 : 0;
}

/* Register each case of a test executable with ctest:
 *   vibro_add_cases(<exe> <label> case1 case2 ...)  (see tests/CMakeLists.txt) */
#endif
