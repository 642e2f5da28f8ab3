# mk/test.mk: the test suite in its tiers, and what the tests need built, all
# of it before pytest starts (no test runs make).
#
# Every test module is in one tier (tests/tier_policy.py):
#   make test-fast   -m unit: no bus, no namespace, no firmware process (the
#                    core through ctypes, the protocol, plant physics, host
#                    units, what armctl's parser answers); no armhil-ns
#   make test        -m "not soak": unit and stack (firmware and plant, buses,
#                    namespaces), inside scripts/armhil-ns
#   make test-soak   -m soak: long wall-clock runs (make run held for a
#                    minute, beside busy loops), inside scripts/armhil-ns;
#                    SOAK_MARK="soak and not nightly" leaves out the longest
#   make test-search the property tests (Hypothesis) as a random search: new
#                    seeds every run, what it finds kept in build/hypothesis
#                    (.ci/nightly; .ci/run passes --hypothesis-seed=1 for
#                    the same search every run; make test runs fixed examples)
# Each prints its wall time. PYTEST_ARGS adds pytest options (a path, -k,
# -x); TEST_XDIST / FAST_XDIST set pytest-xdist's workers (why -n 2: below).
#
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
#   clang is installed; the firmware mutants (mk/mutants.mk) the rig tests must catch
have = $(shell command -v $(firstword $(1)) 2>/dev/null)

.PHONY: test test-fast test-soak test-search test-builds ctrl-testhook port-probes sanitize-test
PYTEST_ARGS ?=
# pytest-xdist: 2 workers on 2 cores. Most stack tests wait on a lockstep
# ping-pong or a child process and leave a core idle; --dist loadfile keeps
# a module's tests, and so its module-scoped stack or rig, on one worker.
TEST_XDIST  ?= -n 2 --dist loadfile
FAST_XDIST  ?= -n 2
PYTEST      := $(BIN)/python -m pytest -q
# $(call timed,NAME,COMMAND): COMMAND, then NAME's wall time and exit status
timed = t0=$$(date +%s); $(2); rc=$$?; \
	echo "$(1): $$(( $$(date +%s) - t0 )) s wall, exit $$rc"; exit $$rc

test-fast: all test-builds
	@$(call timed,test-fast,$(PYTEST) -m unit $(FAST_XDIST) $(PYTEST_ARGS))

test: all test-builds
	@$(call timed,test,$(NS) run --pidfile $(BUILD)/test-netns.pid -- \
	    $(PYTEST) -m "not soak" $(TEST_XDIST) $(PYTEST_ARGS))

# serial: a soak is a wall-clock run beside busy loops. SOAK_MARK picks
# (.ci/run: "soak and not nightly"; .ci/nightly: "soak and nightly")
SOAK_MARK ?= soak
test-soak: all test-builds
	@$(call timed,test-soak,$(NS) run --pidfile $(BUILD)/soak-netns.pid -- \
	    $(PYTEST) -m "$(SOAK_MARK)" $(PYTEST_ARGS))

test-search: all test-builds
	@$(call timed,test-search,$(PYTEST) -m hypothesis --hypothesis-profile=search $(PYTEST_ARGS))

test-builds: ctrl-testhook port-probes sanitize-test bench-bins mutant-builds \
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
# firmware/port/sim's handler (every port's) is tested here too, sanitised.
CSAN_SRCS := $(sort $(wildcard tests/csan/*.c))
CSAN_OBJS := $(CSAN_SRCS:tests/csan/%.c=$(BUILD)/csan/tests/%.o) $(BUILD)/csan/sim/fw_sim.o
$(eval $(call c_objects,$(BUILD)/csan/tests,tests/csan,$(SAN_CC),$(CSAN_FLAGS) $(TH_INC) -I$(SIM_DIR)))
$(eval $(call c_objects,$(BUILD)/csan/sim,$(SIM_DIR),$(SAN_CC),$(CSAN_FLAGS) $(CORE_INC)))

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
