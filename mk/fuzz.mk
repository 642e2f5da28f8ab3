# mk/fuzz.mk: fuzzing with libFuzzer + ASan/UBSan (clang and its runtimes:
# Debian clang and libclang-rt-14-dev, the latter only "recommended").
#   make fuzz          build both harnesses and run each for FUZZ_SECONDS
#                      (default 60); fails on any crash, leak, sanitizer report
#                      or invariant violation (artefacts in build/fuzz/artifacts/)
#   make fuzz FUZZ_RUNS=N [FUZZ_SEED=1]
#                      N inputs each instead, from a fixed seed and the
#                      checked-in seeds alone: the same inputs every time, so
#                      the verdict does not depend on luck or the machine's
#                      speed (.ci/run; the time-bounded search is .ci/nightly's)
#   make fuzz-build    only build build/fuzz/fuzz_ctrl, build/fuzz/fuzz_pycan_msgpack
#   make fuzz-corpus   regenerate the checked-in seed corpus (fuzz/corpus/)
#                      from dbc/arm.dbc with cantools and python-can
# fuzz_ctrl runs the core with the default configuration (configs/: every
# watchdog on); its inputs' first bytes vary it, one bit switching the
# watchdogs off unless FUZZ_CTRL_WATCHDOGS=on is set (fuzz/fuzz_ctrl.c). The
# code under test is the core's fuzz variant (mk/core.mk); the harnesses are
# compiled with the same flags and warnings.
FUZZ_SECONDS ?= 60
FUZZ_RUNS    ?=
FUZZ_SEED    ?= 1
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_HARNESSES := ctrl pycan_msgpack
FUZZ_BINS    := $(FUZZ_HARNESSES:%=$(FUZZ_DIR)/fuzz_%)
# libFuzzer options for `make fuzz`: inputs are small programs; a per-input
# timeout far above the slowest seed catches hangs.
FUZZ_OPTS    ?= -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
FUZZ_MAXLEN_ctrl := 4096
FUZZ_MAXLEN_pycan_msgpack := 512
FUZZ_HARNESS_FLAGS := $(FUZZ_FLAGS) -fsanitize=fuzzer-no-link

.PHONY: fuzz fuzz-build fuzz-corpus
fuzz-build: $(FUZZ_BINS)

# The harnesses (fuzz/*.c), the port's codec and the test harness (mk/test.mk's
# c_objects and th_objs), all with the harness flags; fuzz_ctrl links the
# harness and the core's fuzz variant, fuzz_pycan_msgpack the codec and TH_CHECK.
$(eval $(call c_objects,$(FUZZ_DIR),fuzz,$(FUZZ_CC),$(FUZZ_HARNESS_FLAGS) $(TH_INC) -I$(PORT_DIR)))
$(eval $(call c_objects,$(FUZZ_DIR)/port,$(PORT_DIR),$(FUZZ_CC),$(FUZZ_HARNESS_FLAGS) $(PORT_INC)))
$(eval $(call c_objects,$(FUZZ_DIR)/harness,tests/harness,$(FUZZ_CC),$(FUZZ_HARNESS_FLAGS) $(TH_INC)))

$(FUZZ_DIR)/fuzz_ctrl: $(call th_objs,$(FUZZ_DIR)) $(fuzz_LIB)
$(FUZZ_DIR)/fuzz_pycan_msgpack: $(FUZZ_DIR)/port/pycan_msgpack.o $(FUZZ_DIR)/harness/check.o
$(FUZZ_BINS): $(FUZZ_DIR)/fuzz_%: $(FUZZ_DIR)/fuzz_%.o
	$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=fuzzer -o $@ $^

# Each harness starts from the checked-in seeds (read only) and a working
# corpus under build/ that keeps what earlier runs found. libFuzzer exits
# non-zero on the first crash, so the recipe (and make) fails.
# With FUZZ_RUNS the working corpus starts empty each time (corpus-runs/),
# so that a tree's earlier finds do not change which inputs run, and the
# harness runs without address-space randomisation (setarch -R) and with an
# empty environment (env -i; FUZZ_CTRL_WATCHDOGS passed on): the compares
# libFuzzer feeds back include addresses, which move with the randomisation
# and with the environment's size on the stack, and two runs from one seed
# parted after a few thousand inputs.
fuzz: $(FUZZ_BINS)
	@set -e; norand=; \
	if [ -n "$(FUZZ_RUNS)" ]; then \
	    if setarch "$$(uname -m)" -R true 2>/dev/null; then norand="env -i $${FUZZ_CTRL_WATCHDOGS:+FUZZ_CTRL_WATCHDOGS=$$FUZZ_CTRL_WATCHDOGS} setarch $$(uname -m) -R"; \
	    else echo "fuzz: setarch -R refused here: runs from one seed may differ"; fi; \
	fi; \
	for h in $(FUZZ_HARNESSES); do \
	    if [ -n "$(FUZZ_RUNS)" ]; then \
	        work=$(FUZZ_DIR)/corpus-runs/$$h; rm -rf $$work; \
	        budget="-runs=$(FUZZ_RUNS) -seed=$(FUZZ_SEED) -reload=0"; \
	        echo "fuzz: $$h for $(FUZZ_RUNS) inputs from seed $(FUZZ_SEED)"; \
	    else \
	        work=$(FUZZ_DIR)/corpus/$$h; budget="-max_total_time=$(FUZZ_SECONDS)"; \
	        echo "fuzz: $$h for $(FUZZ_SECONDS) s"; \
	    fi; \
	    mkdir -p $$work $(FUZZ_DIR)/artifacts; \
	    max=$(FUZZ_MAXLEN_ctrl); [ $$h = ctrl ] || max=$(FUZZ_MAXLEN_pycan_msgpack); \
	    $$norand $(FUZZ_DIR)/fuzz_$$h $$work fuzz/corpus/$$h \
	        $$budget -max_len=$$max $(FUZZ_OPTS) \
	        -artifact_prefix=$(FUZZ_DIR)/artifacts/$$h- 2>&1 \
	        | tee $(FUZZ_DIR)/$$h.log | grep -E '^(#[0-9]+[[:space:]]+(INITED|DONE)|stat::|==|SUMMARY|fuzz_|  |#   |.*runtime error|Test unit written)' ; \
	    test $${PIPESTATUS[0]} -eq 0 || { echo "fuzz: $$h failed, see $(FUZZ_DIR)/$$h.log"; exit 1; }; \
	done
fuzz: SHELL := /bin/bash

fuzz-corpus: $(STAMP)
	$(BIN)/python fuzz/gen_corpus.py --dbc dbc/arm.dbc --out fuzz/corpus
