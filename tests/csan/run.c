/*
 * tests/csan/run.c: the runner of the core's host unit tests under
 * -fsanitize=address,undefined -fno-sanitize-recover=all
 * (build/csan/test_core_sanitized: `make sanitize-test`, mk/test.mk; run by
 * tests/fuzz/test_sanitized.py).
 *
 * The point is the sanitizers: every public entry point of the core is
 * driven through its edge cases (extreme angles, positions, gains, errors,
 * rates; frames of every kind in every state), so that any undefined
 * behaviour or out-of-bounds access aborts the run with a report. The
 * checks are what the headers promise on those edges (bounds, reasons,
 * state changes), not the numerics the Python tests cover. The suites, one
 * file per subject (test_*.c), drive the core on the test harness (tests/harness)
 * with the default configuration, fw_ctrl_cfg_default() (configs/, every
 * watchdog on), the one the stack runs.
 *
 * Output (TAP): one line per test, "ok N NAME" or "not ok N NAME", its
 * failed checks above it; then "1..N", "# failed K" and "# checks made M".
 * Exit status: 0 when all passed, 1 otherwise (a sanitizer abort exits
 * earlier, without the "1..N" line).
 */
#include <stdio.h>

#include "suite.h"

static int g_tests, g_failed_tests;

static void run(const char *name, void (*fn)(void))
{
    const unsigned long before = th_check_failures();
    fn();
    g_tests++;
    if (th_check_failures() != before) {
        g_failed_tests++;
        printf("not ok %d %s\n", g_tests, name);
    } else {
        printf("ok %d %s\n", g_tests, name);
    }
    fflush(stdout);
}

int main(void)
{
    th_check_keep_going();
#define CSAN_RUN(fn) run(#fn, fn);
    CSAN_TESTS(CSAN_RUN)
    printf("1..%d\n# failed %d\n# checks made %lu\n", g_tests, g_failed_tests, th_check_made());
    return g_failed_tests == 0 ? 0 : 1;
}
