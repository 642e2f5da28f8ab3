# Kinematics (issue 3): benchmark, float-free check, Cortex-M build of the core.
#   make bench-kin   ns per call: fixed-point core vs double C (libm) vs numpy
#   make floatfree   no floating point in firmware/core (x86-64 and Cortex-M4)
#   make core-arm    build/arm/libfwcore.a for Cortex-M4 (soft float ABI)
ARM_CC     ?= arm-none-eabi-gcc
ARM_AR     ?= arm-none-eabi-ar
ARM_FLAGS  := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft -std=c11 -O2 -ffunction-sections -fdata-sections
ARM_OBJS   := $(CORE_SRCS:firmware/core/src/%.c=$(BUILD)/arm/core/%.o)

.PHONY: bench-kin floatfree core-arm

floatfree: $(GEN)/arm.h
	CC="$(CC)" ARM_CC="$(ARM_CC)" CORE_INC="$(CORE_INC)" WARN="$(WARN)" scripts/check_floatfree.sh

core-arm: $(BUILD)/arm/libfwcore.a
$(BUILD)/arm/core/%.o: firmware/core/src/%.c $(GEN)/arm.h $(wildcard firmware/core/include/fw/*.h)
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_FLAGS) $(WARN) $(CORE_INC) -c $< -o $@
$(BUILD)/arm/libfwcore.a: $(ARM_OBJS)
	rm -f $@ && $(ARM_AR) rcs $@ $^

# The C timing driver links the host build of the core; the double-precision
# build of the same algorithm (bench/kin_double.c) is compiled alongside.
$(BUILD)/bench_kin: bench/bench_kin.c bench/kin_double.c $(BUILD)/libfwcore.a
	$(CC) -std=c11 -O2 -D_POSIX_C_SOURCE=199309L -Ifirmware/core/include -o $@ \
	    bench/bench_kin.c bench/kin_double.c $(BUILD)/libfwcore.a -lm

bench-kin: $(BUILD)/bench_kin $(BUILD)/libfwcore.so $(STAMP)
	$(BIN)/python bench/bench_kin.py --driver $(BUILD)/bench_kin
