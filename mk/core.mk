# mk/core.mk: the firmware core (firmware/core), compiled by one template
# for each of its variants:
#   native  build/native/, gcc with -mgeneral-regs-only (no floating point
#           can compile): build/libfwcore.a (armfw, bench) and
#           build/libfwcore.so (ctypes: armctl kin, the Python tests)
#   csan    build/csan/, -fsanitize=address,undefined (the sanitised tests)
#   fuzz    build/fuzz/, clang with fuzzer coverage and the sanitizers
#   arm     build/arm/, Cortex-M4 soft float (`make core-arm`)
# Every variant compiles the same sources with the same warnings and the same
# explicit include paths; only the compiler and its flags differ. The
# generated codec (build/gen/arm.c) is compiled alongside, without -Wconversion
# (cantools' code is not ours to fix) and with -ffunction-sections so that the
# double-valued *_is_in_phys_range helpers it always emits are never linked.
CORE_SRCS := $(sort $(wildcard firmware/core/src/*.c))
CORE_INC  := -Ifirmware/core/include -I$(GEN)
DEPFLAGS  := -MMD -MP

# $(call core_variant,NAME,COMPILER,FLAGS,CORE_ONLY_FLAGS,AR,LIBRARY)
#   objects in build/NAME/{core,gen}/, the static library LIBRARY;
#   CORE_ONLY_FLAGS apply to the core's sources, not to the codec.
define core_variant
$(1)_OBJS := $$(CORE_SRCS:firmware/core/src/%.c=$(BUILD)/$(1)/core/%.o) $(BUILD)/$(1)/gen/arm.o
$(1)_LIB  := $(6)
$(BUILD)/$(1)/core/%.o: firmware/core/src/%.c | $$(GEN_HDRS)
	@mkdir -p $$(@D)
	$(2) $(3) $(4) $$(WARN) $$(DEPFLAGS) $$(CORE_INC) -c $$< -o $$@
$(BUILD)/$(1)/gen/arm.o: $(GEN)/arm.c $(GEN)/arm.h
	@mkdir -p $$(@D)
	$(2) $(3) -Wall -Werror -c $$< -o $$@
$(6): $$($(1)_OBJS)
	@mkdir -p $$(@D)
	rm -f $$@ && $(5) rcs $$@ $$^
-include $$(wildcard $(BUILD)/$(1)/core/*.d)
endef

ARM_CC     ?= arm-none-eabi-gcc
ARM_AR     ?= arm-none-eabi-ar
FUZZ_CC    ?= clang
SAN_CC     ?= $(CC)
SECTIONS   := -ffunction-sections -fdata-sections
SAN        := -fsanitize=address,undefined -fno-sanitize-recover=all
NATIVE_FLAGS := -std=c11 $(CFLAGS) -fPIC $(SECTIONS)
CSAN_FLAGS   := -std=c11 -O1 -g -fno-omit-frame-pointer $(SAN)
FUZZ_FLAGS   := -std=c11 -D_GNU_SOURCE -O1 -g -fno-omit-frame-pointer $(SAN)
# the Cortex-M4 target, soft float: every Cortex-M build and check uses it
ARM_MCU := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
ARM_FLAGS    := $(ARM_MCU) -std=c11 -O2 $(SECTIONS)

# The native core (not the codec) compiles with -mgeneral-regs-only: floating
# point in the core is a compile error (and `make floatfree` checks the rest).
$(eval $(call core_variant,native,$(CC),$(NATIVE_FLAGS),-mgeneral-regs-only,ar,$(BUILD)/libfwcore.a))
$(eval $(call core_variant,csan,$(SAN_CC),$(CSAN_FLAGS),,ar,$(BUILD)/csan/libfwcore.a))
$(eval $(call core_variant,fuzz,$(FUZZ_CC),$(FUZZ_FLAGS) -fsanitize=fuzzer-no-link,,ar,$(BUILD)/fuzz/libfwcore.a))
$(eval $(call core_variant,arm,$(ARM_CC),$(ARM_FLAGS),,$(ARM_AR),$(BUILD)/arm/libfwcore.a))

# Shared build of the native core for ctypes (armctl kin, the Python tests).
$(BUILD)/libfwcore.so: $(native_OBJS)
	$(CC) -shared -Wl,--gc-sections -o $@ $^

.PHONY: core-arm
core-arm: $(arm_LIB)
