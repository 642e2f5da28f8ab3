/*
 * fw/assert.h: FW_ASSERT, the core's answer to misuse by its caller.
 *
 * Misuse is a programming error of the code that calls the core (a NULL
 * pointer, a controller run with a configuration fw_ctrl_cfg_check()
 * refused, an outbox whose count was corrupted), never something a frame
 * from the bus can cause: bad input is answered, counted and survived
 * (fw/ctrl.h). Runtime trouble gets a return code and a counter; misuse
 * gets FW_ASSERT, which does not return.
 *
 * Overridable in two ways:
 *   - define FW_ASSERT(cond) before this header is first included (e.g. on
 *     the compiler's command line) to replace the check itself;
 *   - or keep the check and link your own fw_assert_failed(): the core's
 *     default (src/assert.c, its own object in the library) is then not
 *     pulled in. It calls __builtin_trap(): on a Cortex-M a HardFault (the
 *     port's fault handler decides: safe state, reset), on a host a SIGILL
 *     that a fuzzer or a debugger reports with the stack.
 * fw_assert_failed() must not return.
 */
#ifndef FW_ASSERT_H
#define FW_ASSERT_H

/* file and line of the failed check, and its text */
_Noreturn void fw_assert_failed(const char *file, int line, const char *what);

#ifndef FW_ASSERT
#define FW_ASSERT(cond)                                        \
    do {                                                       \
        if (!(cond)) {                                         \
            fw_assert_failed(__FILE__, __LINE__, #cond);       \
        }                                                      \
    } while (0)
#endif

#endif /* FW_ASSERT_H */
