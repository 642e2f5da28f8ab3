/*
 * fw/fixed.h: integer fixed-point arithmetic for the firmware core.
 *
 * What it is for: the kinematics (fw/kin.h) and any other core module that
 * needs saturating arithmetic or trigonometry without an FPU. Integer only:
 * no float, no double, no libm, no statics (const tables only), no
 * allocation; every function is pure and reentrant (ISR-safe).
 *
 * Q formats (QN: value = integer / 2^N), always named in the identifier:
 *   _q28  angles in rad, int32: range +-8 rad, LSB 3.7e-9 rad
 *   _q30  dimensionless ratios (sin, cos, cosines of law-of-cosines), int32:
 *         range +-2, LSB 9.3e-10; 1.0 = FW_Q30_ONE
 *   _q24  lengths in m (see fw/kin.h), int32: range +-128 m, LSB 6.0e-8 m
 * Products are formed in int64 and rounded to nearest when shifted back.
 * Signed right shifts are arithmetic (gcc/clang/arm-none-eabi-gcc define them so).
 *
 * Method choice, by measured error and cost. Error: tests/core/test_kin.py::
 * test_fixed_math_error (100k random inputs each, against numpy doubles; the
 * worst cases go to build/kin_accuracy.json). Cost: bench/bench_kin.c
 * (`make bench-kin`) on the x86-64 build machine (Xeon, gcc 12 -O2), libm
 * double for comparison; Cortex-M4 notes from the instruction mix
 * (single-cycle 32x32->64 multiply, no 64-bit divider: __aeabi_ldivmod).
 *   sin/cos: quadrant reduction in Q56 (pi/2 to 2^-57) + Taylor polynomials to
 *     x^11 (sin) and x^12 (cos) by Horner in Q31 on |x| <= pi/4.
 *     Error max 1.2e-9 (1.3 LSB of Q30) over the whole int32 Q28 input range.
 *     Cost 8.0 ns for the pair (libm sin + cos: 8.6 ns); 13 multiplies, no
 *     table, no division. Not chosen: CORDIC rotation (30 dependent steps,
 *     several times slower for the same error); a 256-entry table with
 *     linear interpolation (1 KiB of const, error ~2e-5: too coarse for
 *     the FK budget without a second-order term).
 *   atan2: hybrid CORDIC: 10 vectoring steps in int64 after normalising the
 *     inputs to 60 bits, then atan(u) = u - u^3/3 of the residual u = y/x
 *     (|u| < 2^-9, one 64-bit division); the steps are branch-free.
 *     Error max 3.7e-9 rad (1 LSB of Q28). Cost 27 ns (libm: 11 ns; with if/else steps
 *     31 ns). Measured first and replaced: pure 30-step CORDIC in int32,
 *     error 2.2e-8 rad and 116 ns (its data-dependent branches mispredict;
 *     on an M4 without a 64-bit divider it is ~150 cycles with no libcall,
 *     the alternative to re-measure there).
 *   acos: atan2(sqrt((1 - c)(1 + c)), c); the product (1 - c)(1 + c) is exact
 *     in Q60, so nothing is lost near c = +-1 beyond acos' own conditioning.
 *     Error max 4.1e-9 rad (1.1 LSB of Q28); argument clamped to [-1, 1].
 *   sqrt: Newton iteration on 1/sqrt with a 12-entry seed table (multiplies
 *     only), then an exact correction: the result is round(sqrt(x)) exactly
 *     (checked against math.isqrt). Cost 10 ns. Measured first and replaced:
 *     digit-by-digit (32 steps, exact too), 91 ns.
 * The kinematics use these in int64 where it matters (fw_atan2_i64_q28, Q48
 * squared lengths): see kin.c.
 */
#ifndef FW_FIXED_H
#define FW_FIXED_H

#include <stdint.h>

#define FW_Q30_ONE ((int32_t)1 << 30)

/* pi and pi/2 in Q28 rad, rounded to nearest. The wrap period is exactly
 * 2 * FW_PI_Q28 (3.5e-9 rad above the true 2 pi) so that (-pi, pi] tiles
 * the integers without a gap or an overlap. */
#define FW_PI_Q28       ((int32_t)843314857)
#define FW_HALF_PI_Q28  ((int32_t)421657428)
#define FW_TWO_PI_Q28   ((int64_t)2 * FW_PI_Q28)

/* ---- saturating arithmetic -------------------------------------------- */

/* v clamped to [INT32_MIN, INT32_MAX]. */
int32_t fw_sat_i32(int64_t v);

/* a + b and a - b, saturated to int32. */
int32_t fw_add_sat_i32(int32_t a, int32_t b);
int32_t fw_sub_sat_i32(int32_t a, int32_t b);

/* (a * b) / 2^frac_bits rounded to nearest, saturated to int32. Multiplies
 * two values of formats Qm and Qn into Q(m + n - frac_bits).
 * frac_bits must be 1..62. */
int32_t fw_mul_sat_q(int32_t a, int32_t b, unsigned frac_bits);

/* v / 2^n rounded to nearest (halves away from -inf), n in 1..62. */
int64_t fw_rshift_round_i64(int64_t v, unsigned n);

/* num / den in Q30 (num * 2^30 / den), truncated toward zero, for den > 0.
 * Both may be any int64 of a common scale. |result| is saturated at 4.0
 * (4 * 2^30). den <= 0 returns 0 (misuse: callers check). */
int64_t fw_div_q30_i64(int64_t num, int64_t den);

/* ---- angles ----------------------------------------------------------- */

/* a wrapped into (-pi, pi] (Q28 rad). Accepts any int64 Q28 angle. */
int32_t fw_wrap_pi_q28(int64_t a_rad_q28);

/* sin and cos of any int32 Q28 angle, in Q30. Either pointer may be NULL. */
void fw_sincos_q30(int32_t a_rad_q28, int32_t *sin_q30, int32_t *cos_q30);
int32_t fw_sin_q30(int32_t a_rad_q28);
int32_t fw_cos_q30(int32_t a_rad_q28);

/* atan2(y, x) in Q28 rad, range (-pi, pi]; y and x share any scale.
 * atan2(0, 0) = 0 (the caller decides what an undefined angle means). */
int32_t fw_atan2_q28(int32_t y, int32_t x);
int32_t fw_atan2_i64_q28(int64_t y, int64_t x);

/* acos(c) in Q28 rad, range [0, pi]; c in Q30, clamped to [-1, 1] first
 * (so a rounding overshoot at the workspace shells gives 0 or pi, not NaN). */
int32_t fw_acos_q28(int32_t c_q30);

/* ---- roots ------------------------------------------------------------ */

/* sqrt(x) rounded to nearest, saturated to UINT32_MAX. sqrt of a Q(2n)
 * value is the Qn value (e.g. Q48 m^2 -> Q24 m, Q60 -> Q30). */
uint32_t fw_sqrt_u64(uint64_t x);

#endif /* FW_FIXED_H */
