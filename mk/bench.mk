# Benchmarks (numbers for the issues' notes; never timed tests).
#   make bench            all of them
#   make bench-steps      step-response metrics per joint and gain preset, on the plant
#   make bench-lockstep   lockstep loop speed (simulated ticks per wall second)
#   make bench-kin        (mk/kin.mk) kinematics ns per call
#   make busload          (mk/protocol.mk) computed bus load
.PHONY: bench bench-steps bench-lockstep
bench: bench-kin bench-steps bench-lockstep busload

bench-steps: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/step_table.py --json $(BUILD)/step_table.json

bench-lockstep: all
	$(NS) run --pidfile $(BUILD)/bench-netns.pid -- $(BIN)/python bench/lockstep_speed.py
