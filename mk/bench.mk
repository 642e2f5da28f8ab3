# mk/bench.mk: benchmarks (numbers for the notes; never timed tests).
#   make bench            all of them
#   make bench-steps      step-response metrics per joint and gain preset, on the plant
#   make bench-lockstep   lockstep loop speed (simulated ticks per wall second)
#   make bench-kin        kinematics ns per call: fixed-point core vs double C
#                         (libm) vs numpy
#   make bench-sweep      trials per minute: 1 worker, the local pool, Ray local
#   make bench-ff         the feed-forward and the 30 kg settling tail
#   make busload          (mk/protocol.mk) computed bus load
.PHONY: bench bench-steps bench-lockstep bench-kin bench-sweep bench-ff
bench: bench-kin bench-steps bench-lockstep busload

bench-steps: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/step_table.py --json $(BUILD)/step_table.json

bench-lockstep: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/lockstep_speed.py

# The C timing driver links the native core; the double-precision build of
# the same algorithm (bench/kin_double.c) is compiled alongside.
$(BUILD)/bench_kin: bench/bench_kin.c bench/kin_double.c $(native_LIB)
	$(CC) -std=c11 -O2 -D_POSIX_C_SOURCE=199309L -Ifirmware/core/include -o $@ \
	    bench/bench_kin.c bench/kin_double.c $(native_LIB) -lm

bench-kin: $(BUILD)/bench_kin $(BUILD)/libfwcore.so $(STAMP)
	$(BIN)/python bench/bench_kin.py --driver $(BUILD)/bench_kin

# armtune makes its own private namespaces: no armhil-ns prefix
bench-sweep: all
	$(BIN)/python bench/sweep_throughput.py --json $(BUILD)/sweep_throughput.json

# the feed-forward's effect on the 30 kg settling tail (needs configs/gains/tuned-30kg.toml)
bench-ff: all
	$(BIN)/python bench/ff_tail.py --json $(BUILD)/ff_tail.json
