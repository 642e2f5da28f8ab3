# mk/bench.mk: benchmarks (numbers for docs/benchmarks.md, never timed tests).
#   make bench            one table, every figure measured in one run (~10 min):
#                         bench/bench.py -> build/bench.json (docs/benchmarks.md);
#                         a section that fails says why in its row, the rest runs
#   make bench-lockstep   only the loop section (ceiling, baseline, lockstep, traced)
#   make bench-steps      step-response metrics per joint and gain preset, on the plant
#   make bench-kin        kinematics ns per call: fixed-point core vs double C (libm) vs numpy
#   make bench-sweep      trials per minute: 1 worker, the local pool, Ray local
#   make bench-ff         the feed-forward and the 30 kg settling tail
#   make busload          (mk/protocol.mk) computed bus load
# BENCH_ARGS passes options to bench/bench.py (e.g. --only loop,rig --rounds 5).
# An optimisation's before/after is measured by building the revision before
# it (git worktree add ../old REV && make -C ../old) and running both in one
# run, never by a switch in the hot loop (docs/benchmarks.md, "Cuts").
BENCH_ARGS ?=
BENCH_NS   := $(NS) run --pidfile $(BUILD)/bench-netns.pid --
BENCH_BINS := $(BUILD)/bench_kin $(BUILD)/bench_tick $(BUILD)/rtt_probe
# the M4 rows where the Cortex-M toolchain is installed (the section says so otherwise)
BENCH_M4   := $(if $(shell command -v arm-none-eabi-gcc 2>/dev/null),m4)

.PHONY: bench bench-steps bench-lockstep bench-bins bench-kin bench-sweep bench-ff
bench-bins: $(BENCH_BINS)

bench: all $(BENCH_BINS) $(BENCH_M4)
	$(BENCH_NS) $(BIN)/python bench/bench.py $(BENCH_ARGS)

bench-lockstep: all $(BENCH_BINS)
	$(BENCH_NS) $(BIN)/python bench/bench.py --only loop $(BENCH_ARGS)

bench-steps: all
	$(BENCH_NS) $(BIN)/python bench/step_table.py --json $(BUILD)/step_table.json

# The C timing drivers (bench/*.c, and the test harness that bench_tick builds its
# frames with) by mk/test.mk's c_objects template, on the native core.
BENCH_FLAGS := -std=c11 -O2 -D_POSIX_C_SOURCE=199309L
$(eval $(call c_objects,$(BUILD)/bench,bench,$(CC),$(BENCH_FLAGS) $(TH_INC)))
$(eval $(call c_objects,$(BUILD)/bench/harness,tests/harness,$(CC),$(BENCH_FLAGS) $(TH_INC)))

# kinematics: the fixed-point core beside the double-precision build of the
# same algorithm (bench/kin_double.c); one control step and one goal (bench_tick)
$(BUILD)/bench_kin: $(BUILD)/bench/bench_kin.o $(BUILD)/bench/kin_double.o $(native_LIB)
$(BUILD)/bench_tick: $(BUILD)/bench/bench_tick.o $(call th_objs,$(BUILD)/bench) $(native_LIB)
$(BUILD)/bench_kin $(BUILD)/bench_tick:
	$(CC) -o $@ $^ -lm

bench-kin: $(BUILD)/bench_kin $(BUILD)/libfwcore.so $(STAMP)
	$(BIN)/python bench/bench_kin.py --driver $(BUILD)/bench_kin

# The firmware's round trip, on the firmware's own link code (mk/test.mk's
# LINK_SRCS, the CAN link alone: a port of its own, without the controller)
# and generated codec.
$(BUILD)/rtt_probe: bench/rtt_probe.c $(LINK_SRCS) $(BUILD)/native/gen/arm.o \
                    $(wildcard $(PORT_DIR)/*.h)
	$(CC) -std=c11 -D_GNU_SOURCE $(CFLAGS) $(WARN) $(CORE_INC) -I$(PORT_DIR) -o $@ \
	    bench/rtt_probe.c $(LINK_SRCS) $(BUILD)/native/gen/arm.o

# armtune makes its own private namespaces: no armhil-ns prefix
bench-sweep: all
	$(BIN)/python bench/sweep_throughput.py --json $(BUILD)/sweep_throughput.json

# the feed-forward's effect on the 30 kg settling tail (needs configs/gains/tuned-30kg.toml)
bench-ff: all
	$(BIN)/python bench/ff_tail.py --json $(BUILD)/ff_tail.json
