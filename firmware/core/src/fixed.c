/* fixed.c: integer fixed-point arithmetic; see fw/fixed.h for formats,
 * accuracy and the reasons for each method. */
#include "fw/fixed.h"

#include <stddef.h>

/* ---- helpers ---------------------------------------------------------- */

static unsigned bitlen_u64(uint64_t v)
{
#if defined(__GNUC__)
    return v ? 64u - (unsigned)__builtin_clzll(v) : 0u;
#else
    unsigned n = 0;
    while (v) {
        v >>= 1;
        n++;
    }
    return n;
#endif
}

static uint64_t abs_u64(int64_t v)
{
    return v < 0 ? 0u - (uint64_t)v : (uint64_t)v;
}

/* (a * b) / 2^31 rounded, for |a|, |b| < 2^31 (Horner steps in Q31). */
static int64_t mul_q31(int64_t a, int64_t b)
{
    return (a * b + ((int64_t)1 << 30)) >> 31;
}

/* ---- saturating arithmetic -------------------------------------------- */

int32_t fw_sat_i32(int64_t v)
{
    if (v > INT32_MAX) {
        return INT32_MAX;
    }
    if (v < INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)v;
}

int32_t fw_add_sat_i32(int32_t a, int32_t b)
{
    return fw_sat_i32((int64_t)a + b);
}

int32_t fw_sub_sat_i32(int32_t a, int32_t b)
{
    return fw_sat_i32((int64_t)a - b);
}

int64_t fw_rshift_round_i64(int64_t v, unsigned n)
{
    /* v + half cannot overflow for the ranges the core uses (|v| < 2^62). */
    return (v + ((int64_t)1 << (n - 1u))) >> n;
}

int32_t fw_mul_sat_q(int32_t a, int32_t b, unsigned frac_bits)
{
    /* |a * b| <= 2^62: the rounding add cannot overflow. */
    return fw_sat_i32(fw_rshift_round_i64((int64_t)a * b, frac_bits));
}

int64_t fw_div_q30_i64(int64_t num, int64_t den)
{
    const uint64_t lim = (uint64_t)4 << 30;
    uint64_t an;
    uint64_t ud;
    uint64_t q;
    unsigned bl;

    if (den <= 0) {
        return 0;
    }
    an = abs_u64(num);
    ud = (uint64_t)den;
    if (an / 4u >= ud) {
        q = lim;
    } else {
        /* Keep den below 2^31 so that an * 2^30 (an < 4 den) fits in 64 bits;
         * den keeps >= 30 significant bits, the quotient 30 correct bits. */
        bl = bitlen_u64(ud);
        if (bl > 31u) {
            ud >>= bl - 31u;
            an >>= bl - 31u;
        }
        q = (an << 30) / ud;
        if (q > lim) {
            q = lim;
        }
    }
    return num < 0 ? -(int64_t)q : (int64_t)q;
}

/* ---- angles ----------------------------------------------------------- */

int32_t fw_wrap_pi_q28(int64_t a)
{
    const int64_t pi = FW_PI_Q28;
    const int64_t two_pi = FW_TWO_PI_Q28;

    if (a > pi || a <= -pi) {
        if (a > 3 * pi || a <= -3 * pi) {
            a %= two_pi; /* now in (-2 pi, 2 pi) */
        }
        while (a > pi) {
            a -= two_pi;
        }
        while (a <= -pi) {
            a += two_pi;
        }
    }
    return (int32_t)a;
}

/* pi/2 in Q56 and 2/pi in Q30 for the quadrant reduction. */
#define HALF_PI_Q56   ((int64_t)113187804032455044)
#define TWO_OVER_PI_Q30 ((int64_t)683565276)

void fw_sincos_q30(int32_t a_rad_q28, int32_t *sin_q30, int32_t *cos_q30)
{
    /* Quadrant n = round(a / (pi/2)); the remainder in Q56 is accurate to
     * 2^-55 rad for every int32 input. */
    const int64_t n = ((int64_t)a_rad_q28 * TWO_OVER_PI_Q30 + ((int64_t)1 << 57)) >> 58;
    const int64_t rem_q56 = (int64_t)a_rad_q28 * ((int64_t)1 << 28) - n * HALF_PI_Q56;
    const int64_t x = (rem_q56 + ((int64_t)1 << 24)) >> 25; /* Q31, |x| <= pi/4 */
    const int64_t x2 = mul_q31(x, x);
    int64_t p;
    int64_t s31;
    int64_t c31;
    int64_t s;
    int64_t c;

    /* sin x = x (1 + x2 (-1/3! + x2 (1/5! + x2 (-1/7! + x2 (1/9! - x2/11!))))) */
    p = -54;
    p = 5918 + mul_q31(p, x2);
    p = -426088 + mul_q31(p, x2);
    p = 17895697 + mul_q31(p, x2);
    p = -357913941 + mul_q31(p, x2);
    s31 = x + mul_q31(x, mul_q31(p, x2));

    /* cos x = 1 + x2 (-1/2 + x2 (1/4! + x2 (-1/6! + x2 (1/8! + x2 (-1/10! + x2/12!))))) */
    p = 4;
    p = -592 + mul_q31(p, x2);
    p = 53261 + mul_q31(p, x2);
    p = -2982616 + mul_q31(p, x2);
    p = 89478485 + mul_q31(p, x2);
    p = -1073741824 + mul_q31(p, x2);
    c31 = ((int64_t)1 << 31) + mul_q31(p, x2);

    switch ((uint64_t)n & 3u) {
    case 0: s = s31; c = c31; break;
    case 1: s = c31; c = -s31; break;
    case 2: s = -s31; c = -c31; break;
    default: s = -c31; c = s31; break;
    }
    if (sin_q30 != NULL) {
        *sin_q30 = (int32_t)((s + 1) >> 1);
    }
    if (cos_q30 != NULL) {
        *cos_q30 = (int32_t)((c + 1) >> 1);
    }
}

int32_t fw_sin_q30(int32_t a_rad_q28)
{
    int32_t s;
    fw_sincos_q30(a_rad_q28, &s, NULL);
    return s;
}

int32_t fw_cos_q30(int32_t a_rad_q28)
{
    int32_t c;
    fw_sincos_q30(a_rad_q28, NULL, &c);
    return c;
}

/* atan(2^-i) in Q30 rad. */
static const int32_t cordic_atan_q30[30] = {
    843314857, 497837829, 263043837, 133525159, 67021687, 33543516, 16775851,
    8388437, 4194283, 2097149, 1048576, 524288, 262144, 131072, 65536, 32768,
    16384, 8192, 4096, 2048, 1024, 512, 256, 128, 64, 32, 16, 8, 4, 2
};

int32_t fw_atan2_i64_q28(int64_t y, int64_t x)
{
    const uint64_t ax = abs_u64(x);
    const uint64_t ay = abs_u64(y);
    const unsigned bl = bitlen_u64(ax > ay ? ax : ay);
    int32_t xi;
    int32_t yi;
    int32_t z = 0; /* Q30 */
    int64_t offset = 0;
    unsigned i;

    if (bl == 0u) {
        return 0;
    }
    /* Normalise to 29 bits: |x|, |y| < 2^29, so that the CORDIC gain
     * (1.647) and the sqrt(2) of the diagonal stay below 2^31. */
    if (bl > 29u) {
        x >>= bl - 29u;
        y >>= bl - 29u;
    } else {
        x *= (int64_t)1 << (29u - bl);
        y *= (int64_t)1 << (29u - bl);
    }
    xi = (int32_t)x;
    yi = (int32_t)y;
    if (xi < 0) { /* rotate by pi into the right half plane */
        offset = yi >= 0 ? FW_PI_Q28 : -FW_PI_Q28;
        xi = -xi;
        yi = -yi;
    }
    for (i = 0; i < 30u; i++) {
        const int32_t dx = yi >> i;
        const int32_t dy = xi >> i;
        if (yi > 0) {
            xi += dx;
            yi -= dy;
            z += cordic_atan_q30[i];
        } else {
            xi -= dx;
            yi += dy;
            z -= cordic_atan_q30[i];
        }
    }
    return fw_wrap_pi_q28(offset + ((z + 2) >> 2));
}

int32_t fw_atan2_q28(int32_t y, int32_t x)
{
    return fw_atan2_i64_q28(y, x);
}

int32_t fw_acos_q28(int32_t c_q30)
{
    int64_t c = c_q30;
    uint64_t s2;

    if (c > FW_Q30_ONE) {
        c = FW_Q30_ONE;
    } else if (c < -FW_Q30_ONE) {
        c = -FW_Q30_ONE;
    }
    /* (1 - c)(1 + c) is exact in Q60 (<= 2^60). */
    s2 = (uint64_t)(FW_Q30_ONE - c) * (uint64_t)(FW_Q30_ONE + c);
    return fw_atan2_i64_q28((int64_t)fw_sqrt_u64(s2), c);
}

/* ---- roots ------------------------------------------------------------ */

uint32_t fw_sqrt_u64(uint64_t x)
{
    uint64_t res = 0;
    uint64_t bit = (uint64_t)1 << 62;

    while (bit > x) {
        bit >>= 2;
    }
    while (bit != 0u) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    /* x is now the remainder v - res^2; round up when v > (res + 1/2)^2. */
    if (x > res) {
        res++;
    }
    return res > UINT32_MAX ? UINT32_MAX : (uint32_t)res;
}
