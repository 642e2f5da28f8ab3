# Benchmarks (issue 11; numbers for notes and the README, never timed tests).
#   make bench            one table, every figure measured in one run (<= 5 min):
#                         bench/bench.py -> build/bench.json (see README "Benchmarks")
#   make bench-ablation   each optimisation's before/after: the lockstep loop with
#                         one old path at a time (ARMHIL_OLD_PATHS), side by side
#   make bench-lockstep   only the lockstep loop section (baseline, untraced, traced)
#   make bench-steps      step-response metrics per joint and gain preset, on the plant
#   make bench-kin        (mk/kin.mk) kinematics ns per call, fixed vs double vs numpy
#   make busload          (mk/protocol.mk) computed bus load
# BENCH_ARGS passes options to bench/bench.py (e.g. --only loop --rounds 3).
BENCH_ARGS ?=
BENCH_NS   := $(NS) run --pidfile $(BUILD)/bench-netns.pid --
BENCH_BINS := $(BUILD)/bench_kin $(BUILD)/bench_tick $(BUILD)/rtt_probe
BENCH_PORT_SRCS := $(filter-out %/main.c,$(PORT_SRCS))

.PHONY: bench bench-ablation bench-steps bench-lockstep bench-bins
bench-bins: $(BENCH_BINS)

bench: all $(BENCH_BINS)
	$(BENCH_NS) $(BIN)/python bench/bench.py $(BENCH_ARGS)

bench-ablation: all $(BENCH_BINS)
	$(BENCH_NS) $(BIN)/python bench/bench.py --ablation $(BENCH_ARGS)

bench-lockstep: all $(BENCH_BINS)
	$(BENCH_NS) $(BIN)/python bench/bench.py --only loop $(BENCH_ARGS)

bench-steps: all
	$(BENCH_NS) $(BIN)/python bench/step_table.py --json $(BUILD)/step_table.json

# One control step and one goal, timed in C on the host build of the core.
$(BUILD)/bench_tick: bench/bench_tick.c fuzz/fz_ctrl_cfg.h $(BUILD)/libfwcore.a
	$(CC) -std=c11 -O2 -D_POSIX_C_SOURCE=199309L $(WARN) $(CORE_INC) -Ifuzz -o $@ \
	    bench/bench_tick.c $(BUILD)/libfwcore.a -lm

# The firmware's round trip, on the firmware's own link code and generated codec.
$(BUILD)/rtt_probe: bench/rtt_probe.c $(BENCH_PORT_SRCS) $(GEN_OBJ) $(wildcard firmware/port/linux/*.h)
	$(CC) -std=c11 -D_GNU_SOURCE $(CFLAGS) $(WARN) $(CORE_INC) -Ifirmware/port/linux -o $@ \
	    bench/rtt_probe.c $(BENCH_PORT_SRCS) $(GEN_OBJ)
