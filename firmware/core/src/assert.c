/* assert.c: the default handler of FW_ASSERT (fw/assert.h): stop here.
 * Its own translation unit so that a program linking the static library
 * with its own fw_assert_failed() replaces it. */
#include "fw/assert.h"

_Noreturn void fw_assert_failed(const char *file, int line, const char *what)
{
    (void)file;
    (void)line;
    (void)what;
    __builtin_trap();
}
