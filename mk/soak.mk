# mk/soak.mk: make soak-long, make run's stack for many simulated hours at a
# high real-time factor, driven and checked from outside (bench/soak_long.py:
# goals along the demo path, gain changes, e-stops and clears; at the end no
# fault it did not ask for, no frame lost, every segment verified, each
# process's RSS and the disk per simulated hour). Not part of make test or
# make test-soak: it takes hours (docs/benchmarks.md, "make soak-long").
#   make soak-long [SOAK_HOURS=8] [SOAK_RTF=4] [SOAK_SEGMENT=600] [SOAK_ARGS=...]
# SOAK_RTF paces lockstep (8 simulated hours in 2 h at 4); 0 paces nothing,
# as fast as the loop runs. Paced by default because "no frame lost" holds at
# a rate the tracer and the host keep up with: unpaced under load here they
# fell behind and lost frames (docs/benchmarks.md, "make soak-long"). A line
# of progress a minute on stderr; Ctrl-C stops it with a report of the hours
# it made. The
# report: build/soak-long/STAMP/report.md (and .json), the recording beside it.
SOAK_HOURS   ?= 8
SOAK_RTF     ?= 4
SOAK_SEGMENT ?= 600
SOAK_ARGS    ?=

.PHONY: soak-long
soak-long: all
	$(NS) run --pidfile $(BUILD)/soak-long-netns.pid -- $(BIN)/python bench/soak_long.py \
	    --sim-hours $(SOAK_HOURS) --rtf $(SOAK_RTF) --segment-s $(SOAK_SEGMENT) \
	    --logs $(BUILD)/soak-long $(SOAK_ARGS)
