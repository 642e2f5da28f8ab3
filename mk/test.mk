# mk/test.mk: what the tests need built, all of it before pytest starts
# (`make test` depends on test-builds; no test runs make):
#   make test-builds    everything below that this machine's tools allow
#   make ctrl-testhook  build/libctrl_testhook.so: a ctypes face of fw_ctrl
#                       (fuzz/ctrl_testhook.c) over build/libfwcore.so
#   make port-probes    build/port_probe (+ _asan): tests/port/link_probe.c
#                       over the port's CAN link; build/libpycan_msgpack.so:
#                       the msgpack codec alone, for ctypes
#   make sanitize-test  build/csan/test_core_sanitized: the core's host unit
#                       tests (tests/csan, on the test harness tests/harness) over the
#                       sanitised core
#   build/arm/arm_kin_check  the Cortex-M4 build of the kinematics for
#                       qemu-arm (tests/core/test_floatfree.py), when
#                       arm-none-eabi-gcc is installed
#   the fuzz harnesses (mk/fuzz.mk), whose seed corpus the tests replay, when
#   clang is installed
have = $(shell command -v $(firstword $(1)) 2>/dev/null)

.PHONY: test-builds ctrl-testhook port-probes sanitize-test
test-builds: ctrl-testhook port-probes sanitize-test bench-bins \
             $(if $(call have,$(ARM_CC)),$(BUILD)/arm/arm_kin_check) \
             $(if $(call have,$(FUZZ_CC)),fuzz-build)
test-builds: $(if $(CI)$(call have,$(ARM_CC)),m4-test-builds)

ctrl-testhook: $(BUILD)/libctrl_testhook.so
$(BUILD)/libctrl_testhook.so: fuzz/ctrl_testhook.c $(BUILD)/libfwcore.so
	$(CC) -std=c11 $(CFLAGS) $(WARN) -fPIC -shared -Ifirmware/core/include -o $@ $< \
	    -L$(BUILD) -l:libfwcore.so -Wl,-rpath,'$$ORIGIN'

# The CAN link alone (no core, no codec, no main.c): the probes here and the
# round-trip benchmark (mk/bench.mk) link these sources of the port.
LINK_SRCS := $(addprefix $(PORT_DIR)/,can_link.c can_socketcan.c can_udpmc.c pycan_msgpack.c netguard.c)
LINK_HDRS := $(addprefix $(PORT_DIR)/,can_link.h pycan_msgpack.h netguard.h) \
             firmware/core/include/fw/can_frame.h
LINK_FLAGS := -std=c11 -D_GNU_SOURCE $(WARN) $(PORT_INC)

port-probes: $(BUILD)/port_probe $(BUILD)/port_probe_asan $(BUILD)/libpycan_msgpack.so
$(BUILD)/port_probe: tests/port/link_probe.c $(LINK_SRCS) $(LINK_HDRS)
	@mkdir -p $(@D)
	$(CC) $(LINK_FLAGS) $(CFLAGS) -o $@ $< $(LINK_SRCS)
$(BUILD)/port_probe_asan: tests/port/link_probe.c $(LINK_SRCS) $(LINK_HDRS)
	@mkdir -p $(@D)
	$(CC) $(LINK_FLAGS) -O1 -g -fno-omit-frame-pointer $(SAN) -o $@ $< $(LINK_SRCS)
$(BUILD)/libpycan_msgpack.so: $(PORT_DIR)/pycan_msgpack.c $(PORT_DIR)/pycan_msgpack.h \
                              firmware/core/include/fw/can_frame.h
	@mkdir -p $(@D)
	$(CC) $(LINK_FLAGS) $(CFLAGS) -fPIC -shared -o $@ $<

# $(call c_objects,OUT,SRC,COMPILER,FLAGS): one rule for every C file of the
# test programs: OUT/%.o from SRC/%.c, with the warnings and dependency
# files; FLAGS are the variant's (mk/core.mk) and the include paths.
define c_objects
$(1)/%.o: $(2)/%.c | $$(GEN_HDRS)
	@mkdir -p $$(@D)
	$(3) $(4) $$(WARN) $$(DEPFLAGS) -c $$< -o $$@
-include $$(wildcard $(1)/*.d)
endef

# The C test harness (tests/harness: frames by the codec, a fake clock, TH_CHECK),
# compiled in each variant that links it: $(call th_objs,VARIANT_DIR).
TH_SRCS := $(sort $(wildcard tests/harness/*.c))
TH_INC  := $(CORE_INC) -Itests
th_objs  = $(TH_SRCS:tests/harness/%.c=$(1)/harness/%.o)
$(eval $(call c_objects,$(BUILD)/csan/harness,tests/harness,$(SAN_CC),$(CSAN_FLAGS) $(TH_INC)))

# The sanitised unit tests: the runner and a suite per subject (tests/csan).
CSAN_SRCS := $(sort $(wildcard tests/csan/*.c))
CSAN_OBJS := $(CSAN_SRCS:tests/csan/%.c=$(BUILD)/csan/tests/%.o)
$(eval $(call c_objects,$(BUILD)/csan/tests,tests/csan,$(SAN_CC),$(CSAN_FLAGS) $(TH_INC)))

sanitize-test: $(BUILD)/csan/test_core_sanitized
$(BUILD)/csan/test_core_sanitized: $(CSAN_OBJS) $(call th_objs,$(BUILD)/csan) $(csan_LIB)
	$(SAN_CC) $(CSAN_FLAGS) -o $@ $^

# The kinematics for Cortex-M4 as a freestanding program for qemu-arm; the
# test compares its output with build/libfwcore.so's, bit for bit.
$(BUILD)/arm/arm_kin_check: tests/core/arm_kin_check.c firmware/core/src/fixed.c \
                            firmware/core/src/kin.c $(wildcard firmware/core/include/fw/*.h)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_MCU) -std=c11 -O2 -ffreestanding -nostdlib \
	    -static $(WARN) -Ifirmware/core/include -o $@ $< firmware/core/src/fixed.c \
	    firmware/core/src/kin.c -lgcc
