/* arm_kin_check.c: the kinematics on the Cortex-M4 instruction set, run
 * under qemu-arm (Linux user mode) by tests/core/test_floatfree.py.
 * Freestanding (no libc: raw write/exit system calls), the core compiled with
 * -mcpu=cortex-m4 -mthumb -mfloat-abi=soft. Prints FK, IK and Jacobian
 * results for inputs from an LCG as integers; the test requires them to be
 * bit-identical to the x86-64 build's (integer arithmetic has one answer). */
#include <stdint.h>

#include "fw/fixed.h"
#include "fw/kin.h"

static void sys_exit(int code)
{
    register int r0 __asm__("r0") = code;
    register int r7 __asm__("r7") = 1;
    __asm__ volatile("svc 0" : : "r"(r0), "r"(r7));
    for (;;) {
    }
}

static void sys_write(const char *buf, unsigned n)
{
    register int r0 __asm__("r0") = 1;
    register const char *r1 __asm__("r1") = buf;
    register unsigned r2 __asm__("r2") = n;
    register int r7 __asm__("r7") = 4;
    __asm__ volatile("svc 0" : "+r"(r0) : "r"(r1), "r"(r2), "r"(r7) : "memory");
}

typedef struct {
    char buf[256];
    unsigned n;
} line_t;

static void put_i(line_t *l, int32_t v)
{
    char tmp[12];
    unsigned k = 0;
    uint32_t u = v < 0 ? 0u - (uint32_t)v : (uint32_t)v;
    do {
        tmp[k++] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u != 0u);
    if (v < 0) {
        l->buf[l->n++] = '-';
    }
    while (k > 0u) {
        l->buf[l->n++] = tmp[--k];
    }
    l->buf[l->n++] = ' ';
}

static void flush(line_t *l)
{
    l->buf[l->n++] = '\n';
    sys_write(l->buf, l->n);
    l->n = 0;
}

/* the same LCG as the test: x <- x * 1664525 + 1013904223 (mod 2^32) */
static int32_t lcg(uint32_t *x, int32_t lo, uint32_t span)
{
    *x = *x * 1664525u + 1013904223u;
    return lo + (int32_t)(*x % span);
}

void _start(void)
{
    fw_kin_cfg_t cfg;
    uint32_t seed = 12345u;
    unsigned i, j, k;
    line_t l;

    l.n = 0;
    cfg.l_m_q24[0] = FW_Q24_ONE;
    cfg.l_m_q24[1] = FW_Q24_ONE;
    cfg.l_m_q24[2] = FW_Q24_ONE;
    for (j = 0; j < 3u; j++) {
        cfg.q_min_rad_q28[j] = -843287672; /* -3.1415 */
        cfg.q_max_rad_q28[j] = 843287672;
    }
    cfg.z_min_m_q24 = -FW_Q24_ONE / 2; /* a floor the elbow can be below */
    cfg.shell_tol_m_q24 = 1678;        /* 0.1 mm */
    for (i = 0; i < 500u; i++) {
        int32_t q[3], p[3], t[3], J[3][3];
        fw_kin_solutions_t s;
        fw_kin_reason_t r;

        for (j = 0; j < 3u; j++) {
            q[j] = lcg(&seed, -FW_PI_Q28, 2u * (uint32_t)FW_PI_Q28);
            t[j] = lcg(&seed, -2 * FW_Q24_ONE, 4u * (uint32_t)FW_Q24_ONE);
        }
        t[2] += FW_Q24_ONE;
        fw_kin_fk(&cfg, q, p);
        fw_kin_jacobian(&cfg, q, J);
        r = fw_kin_ik(&cfg, t, 0, &s);
        put_i(&l, (int32_t)r);
        for (j = 0; j < 3u; j++) {
            put_i(&l, p[j]);
        }
        for (j = 0; j < 3u; j++) {
            for (k = 0; k < 3u; k++) {
                put_i(&l, J[j][k]);
            }
        }
        for (j = 0; j < FW_KIN_MAX_SOLUTIONS; j++) {
            for (k = 0; k < 3u; k++) {
                put_i(&l, s.q_rad_q28[j][k]);
            }
            put_i(&l, s.within_limits[j] ? 1 : 0);
            put_i(&l, s.clears_floor[j] ? 1 : 0);
        }
        flush(&l);
    }
    sys_exit(0);
}
