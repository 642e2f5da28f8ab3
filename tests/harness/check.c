/* harness/check.c: TH_CHECK's counts and failure reports (harness/check.h). */
#include "harness/check.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

static bool g_keep_going;
static unsigned long g_made, g_failed;

void th_check_keep_going(void) { g_keep_going = true; }
unsigned long th_check_made(void) { return g_made; }
unsigned long th_check_failures(void) { return g_failed; }

bool th_check_tally_(bool ok)
{
    g_made++;
    return ok;
}

/* The length of the condition in TH_CHECK's arguments as written: up to
 * the first comma outside parentheses, brackets, braces and literals. */
static int cond_length(const char *text)
{
    int depth = 0;
    const char *p = text;
    for (; *p != '\0' && !(*p == ',' && depth == 0); p++) {
        if (*p == '(' || *p == '[' || *p == '{') {
            depth++;
        } else if (*p == ')' || *p == ']' || *p == '}') {
            depth--;
        } else if (*p == '"' || *p == '\'') {
            const char quote = *p;
            while (p[1] != '\0' && p[1] != quote) {
                p += p[1] == '\\' && p[2] != '\0' ? 2 : 1;
            }
            if (p[1] != '\0') {
                p++;
            }
        }
    }
    return (int)(p - text);
}

static FILE *report(const char *file, int line, const char *text)
{
    FILE *to = g_keep_going ? stdout : stderr;
    g_failed++;
    fflush(stdout);   /* what the program printed before the failure comes first */
    fprintf(to, "#   %s:%d: check failed: %.*s\n", file, line, cond_length(text), text);
    return to;
}

static void done(FILE *to)
{
    fflush(to);
    if (!g_keep_going) {
        abort();
    }
}

void th_check_failed_(const char *file, int line, const char *text)
{
    done(report(file, line, text));
}

void th_check_failed_values_(const char *file, int line, const char *text, const char *fmt, ...)
{
    FILE *to = report(file, line, text);
    va_list ap;
    va_start(ap, fmt);
    fputs("#     ", to);
    vfprintf(to, fmt, ap);
    fputc('\n', to);
    va_end(ap);
    done(to);
}
