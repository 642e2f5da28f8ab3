/*
 * harness/check.h: TH_CHECK, the one check of the C test programs: the
 * sanitised unit tests (tests/csan), the fuzz harnesses (fuzz/) and the tick
 * benchmark (bench/bench_tick.c).
 *
 *   TH_CHECK(cond);                  cond must hold
 *   TH_CHECK(cond, fmt, value...);   the same; a failure also prints the
 *                                     values, formatted as by printf(fmt, ...)
 *
 * A failure reports where, what and (with fmt) the values, as TAP
 * diagnostics:
 *   #   tests/csan/test_motion.c:41: check failed: st == FW_GOAL_REJECTED
 *   #     status 1 reason 0
 * By default it goes to stderr and the program abort()s: a fuzzer saves the
 * input as a crash, a benchmark stops rather than time a broken run. A test
 * runner calls th_check_keep_going() first: failures then go to stdout,
 * between its "ok" / "not ok" lines, are counted (th_check_failures()) and
 * the program carries on.
 *
 * cond is evaluated once; the values only when the check fails. At most 9
 * values. A condition with a comma outside parentheses must be put in
 * parentheses, as for any macro argument. One thread: the counts are plain
 * statics.
 */
#ifndef TH_CHECK_H
#define TH_CHECK_H

#include <stdbool.h>

/* Report failures on stdout, count them, and return (instead of aborting). */
void th_check_keep_going(void);

/* Checks evaluated, and of those failed, since the program started. */
unsigned long th_check_made(void);
unsigned long th_check_failures(void);

#define TH_CHECK(...)                                                         \
    TH_CHECK_PICK_(__VA_ARGS__, TH_CHECK_VALUES_, TH_CHECK_VALUES_,         \
                    TH_CHECK_VALUES_, TH_CHECK_VALUES_, TH_CHECK_VALUES_,   \
                    TH_CHECK_VALUES_, TH_CHECK_VALUES_, TH_CHECK_VALUES_,   \
                    TH_CHECK_VALUES_, TH_CHECK_VALUES_, TH_CHECK_BARE_,     \
                    TH_CHECK_NO_VALUES_)(#__VA_ARGS__, __VA_ARGS__)

/* ---- the machinery behind TH_CHECK (not for direct use) ---------------- */

/* The 12th argument: TH_CHECK_BARE_ for a lone condition, else
 * TH_CHECK_VALUES_ (ISO C needs an argument behind "..."). The arguments
 * are spelt as written (#__VA_ARGS__, before any macro in them expands):
 * the report prints that spelling up to its first top-level comma. */
#define TH_CHECK_PICK_(a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, which, ...) which

#define TH_CHECK_BARE_(text, cond)                                            \
    do {                                                                       \
        if (!th_check_tally_((cond) ? true : false)) {                        \
            th_check_failed_(__FILE__, __LINE__, text);                       \
        }                                                                      \
    } while (0)

#define TH_CHECK_VALUES_(text, cond, ...)                                     \
    do {                                                                       \
        if (!th_check_tally_((cond) ? true : false)) {                        \
            th_check_failed_values_(__FILE__, __LINE__, text, __VA_ARGS__);   \
        }                                                                      \
    } while (0)

bool th_check_tally_(bool ok);
void th_check_failed_(const char *file, int line, const char *text);
void th_check_failed_values_(const char *file, int line, const char *text, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

#endif /* TH_CHECK_H */
