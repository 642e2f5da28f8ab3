#!/bin/sh
# check_floatfree.sh: prove that firmware/core is free of floating point.
#
#  (a) x86-64: every firmware/core/src/*.c compiles with -mgeneral-regs-only
#      (float arithmetic is a compile error) and its object references no
#      soft-float helper or libm function (nm -u). -mgeneral-regs-only alone
#      lets double comparisons through as __gedf2 & co. calls: hence nm.
#  (b) Cortex-M4, soft float ABI: the same sources compile with
#      arm-none-eabi-gcc and reference no __aeabi_f*/__aeabi_d*/__aeabi_*2f/
#      __aeabi_*2d (nor the generic __*sf*/__*df* helpers, nor libm).
#      Prints .text/.data/.bss of every object and the total.
#  (c) the linked Cortex-M4 image (M4_ELF, default build/m4/armfw-m4.elf,
#      `make m4`): no symbol of the ELF (arm-none-eabi-nm: what the link
#      kept of the core, the port, libgcc and newlib) is a soft-float helper
#      or a libm function. Skipped when the default ELF is not built; an
#      M4_ELF given that does not exist is an error.
# The generated cantools codec (build/gen/arm.c) is not part of the core and
# is not checked; the core's sources that include its header compile with
# the same include flags as the host build (CORE_INC).
#
# Environment: CC (gcc), ARM_CC (arm-none-eabi-gcc), ARM_MCU (the Cortex-M4
# flags; default mk/core.mk's ARM_MCU, which `make floatfree` passes), CORE_INC,
# WARN, OUT (object directory, default build/floatfree), SRCS (the sources,
# default firmware/core/src/*.c; the test feeds a bad one as the negative
# control), M4_ELF (the image, (c)). Exit 0 clean, 1 found float, 2 a compile
# failed (or no ARM_MCU, or M4_ELF missing), 3 arm-none-eabi-gcc missing (after
# (a) passed).
set -u
cd "$(dirname "$0")/.."
CC=${CC:-gcc}
ARM_CC=${ARM_CC:-arm-none-eabi-gcc}
ARM_MCU=${ARM_MCU:-$(sed -n 's/^ARM_MCU[[:space:]]*:=[[:space:]]*//p' mk/core.mk)}
CORE_INC=${CORE_INC:--Ifirmware/core/include -Ibuild/gen}
WARN=${WARN:--Wall -Wextra -Werror -pedantic -Wconversion -Wshadow}
OUT=${OUT:-build/floatfree}
SRCS=${SRCS:-$(ls firmware/core/src/*.c)}

# soft-float helpers of libgcc (__adddf3, __gedf2, __floatsidf, __fixsfsi,
# __extendsfdf2, __muldc3, ...) and libm entry points
SOFT='^__[a-z]*(sf|df|tf|xf|hf|sc|dc|tc)[0-9a-z]*$'
LIBM='^(sin|cos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|sqrt|cbrt|hypot|exp|exp2|expm1|log|log2|log10|log1p|pow|floor|ceil|trunc|round|lround|llround|rint|lrint|nearbyint|fabs|fmod|remainder|frexp|ldexp|modf|fmin|fmax|copysign)[fl]?$'
AEABI='^__aeabi_(f|d|[a-z0-9]*2(f|d)$)'

status=0
check() { # object pattern...
    obj=$1; shift
    bad=$(nm -u "$obj" | awk '{print $NF}' | grep -E "$@" || true)
    if [ -n "$bad" ]; then
        echo "FLOAT: $obj references: $(echo $bad)"
        status=1
    fi
}

mkdir -p "$OUT/x86" "$OUT/arm"
echo "== x86-64 -mgeneral-regs-only: soft-float / libm references"
for src in $SRCS; do
    obj="$OUT/x86/$(basename "$src" .c).o"
    # shellcheck disable=SC2086
    $CC -std=c11 -O2 $WARN -fPIC -ffunction-sections -mgeneral-regs-only $CORE_INC \
        -c "$src" -o "$obj" || { echo "COMPILE FAILED (x86-64): $src"; exit 2; }
    check "$obj" -e "$SOFT" -e "$LIBM"
done
[ $status -eq 0 ] && echo "ok: $(echo $SRCS | wc -w) sources"

echo "== Cortex-M4 -mfloat-abi=soft: __aeabi float helpers / libm references"
if ! command -v "$ARM_CC" >/dev/null 2>&1; then
    echo "SKIP: $ARM_CC not installed (apt-get install gcc-arm-none-eabi)"
    [ $status -eq 0 ] && exit 3
    exit $status
fi
[ -n "$ARM_MCU" ] || { echo "ARM_MCU unset and not found in mk/core.mk"; exit 2; }
ARM_SIZE=${ARM_SIZE:-$(dirname "$(command -v "$ARM_CC")")/arm-none-eabi-size}
ARM_NM=${ARM_NM:-$(dirname "$(command -v "$ARM_CC")")/arm-none-eabi-nm}
objs=""
for src in $SRCS; do
    obj="$OUT/arm/$(basename "$src" .c).o"
    # shellcheck disable=SC2086
    $ARM_CC $ARM_MCU -std=c11 -O2 -ffunction-sections -fdata-sections $WARN $CORE_INC \
        -c "$src" -o "$obj" \
        || { echo "COMPILE FAILED (cortex-m4): $src"; exit 2; }
    bad=$("$ARM_NM" -u "$obj" | awk '{print $NF}' | grep -E -e "$AEABI" -e "$SOFT" -e "$LIBM" || true)
    if [ -n "$bad" ]; then
        echo "FLOAT: $obj references: $(echo $bad)"
        status=1
    fi
    objs="$objs $obj"
done
[ $status -eq 0 ] && echo "ok: $(echo $SRCS | wc -w) sources"
echo "== Cortex-M4 core size (arm-none-eabi-size, bytes)"
# shellcheck disable=SC2086
"$ARM_SIZE" -t $objs

echo "== Cortex-M4 image: soft-float helpers / libm in the linked ELF"
elf=${M4_ELF:-build/m4/armfw-m4.elf}
if [ ! -f "$elf" ]; then
    if [ -n "${M4_ELF:-}" ]; then echo "MISSING: $elf"; exit 2; fi
    echo "SKIP: $elf not built (make m4)"
    exit $status
fi
bad=$("$ARM_NM" "$elf" | awk 'NF >= 2 {print $NF}' | grep -E -e "$AEABI" -e "$SOFT" -e "$LIBM" | sort -u || true)
if [ -n "$bad" ]; then
    echo "FLOAT: $elf has: $(echo $bad)"
    status=1
else
    echo "ok: $elf ($("$ARM_NM" "$elf" | wc -l) symbols)"
fi
exit $status
