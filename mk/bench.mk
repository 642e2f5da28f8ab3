# Benchmarks (numbers for the issues' notes; never timed tests).
#   make bench            all of them
#   make bench-steps      step-response metrics per joint and gain preset, on the plant
#   make bench-lockstep   lockstep loop speed (simulated ticks per wall second)
#   make bench-sweep      trials per minute: 1 worker, the local pool, Ray local
#   make bench-ff         the feed-forward and the 30 kg settling tail
#   make bench-kin        (mk/kin.mk) kinematics ns per call
#   make busload          (mk/protocol.mk) computed bus load
.PHONY: bench bench-steps bench-lockstep bench-sweep bench-ff
bench: bench-kin bench-steps bench-lockstep busload

bench-steps: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/step_table.py --json $(BUILD)/step_table.json

bench-lockstep: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/lockstep_speed.py

# armtune makes its own private namespaces: no armhil-ns prefix
bench-sweep: all
	$(BIN)/python bench/sweep_throughput.py --json $(BUILD)/sweep_throughput.json

# the feed-forward's effect on the 30 kg settling tail (needs configs/gains/tuned-30kg.toml)
bench-ff: all
	$(BIN)/python bench/ff_tail.py --json $(BUILD)/ff_tail.json
