# mk/fuzz.mk: bad input (issue 5 item 5): fuzzing and sanitised host tests.
#   make fuzz           build both libFuzzer harnesses and run each for
#                       FUZZ_SECONDS (default 60); fails on any crash, leak,
#                       sanitizer report or invariant violation (artefacts in
#                       build/fuzz/artifacts/)
#   make fuzz-build     only build build/fuzz/fuzz_ctrl, build/fuzz/fuzz_pycan_msgpack
#   make fuzz-corpus    regenerate the checked-in seed corpus (fuzz/corpus/)
#                       from dbc/arm.dbc with cantools and python-can
#   make sanitize-test  build build/csan/test_core_sanitized: the core's host
#                       unit tests under -fsanitize=address,undefined
#                       (tests/fuzz/test_sanitized.py runs it)
#   make ctrl-testhook  build/libctrl_testhook.so, the ctypes face of fw_ctrl
#                       for tests/fuzz/test_frame_storm.py (part of `firmware`)
# The harnesses need clang with its sanitizer/fuzzer runtimes (Debian: clang
# and libclang-rt-14-dev, the latter only "recommended" by clang-14).
FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 60
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_CFLAGS  := -std=c11 -D_GNU_SOURCE -O1 -g -fno-omit-frame-pointer $(FUZZ_SAN)
FUZZ_INC     := $(CORE_INC) -Ifirmware/port/linux -Ifuzz
FUZZ_HDRS    := $(wildcard firmware/core/include/fw/*.h firmware/port/linux/*.h fuzz/*.h) $(GEN)/arm.h
FUZZ_CORE    := $(CORE_SRCS:firmware/core/src/%.c=$(FUZZ_DIR)/core/%.o) $(FUZZ_DIR)/gen/arm.o
FUZZ_HARNESSES := ctrl pycan_msgpack
FUZZ_BINS    := $(FUZZ_HARNESSES:%=$(FUZZ_DIR)/fuzz_%)
# libFuzzer options for `make fuzz`: inputs are small programs; a per-input
# timeout far above the slowest seed catches hangs.
FUZZ_OPTS    ?= -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
FUZZ_MAXLEN_ctrl := 4096
FUZZ_MAXLEN_pycan_msgpack := 512

SAN_CC       ?= $(CC)
SAN_DIR      := $(BUILD)/csan
SAN_CFLAGS   := -std=c11 -O1 -g -fno-omit-frame-pointer $(FUZZ_SAN)
SAN_CORE     := $(CORE_SRCS:firmware/core/src/%.c=$(SAN_DIR)/core/%.o) $(SAN_DIR)/gen/arm.o

.PHONY: fuzz fuzz-build fuzz-corpus sanitize-test ctrl-testhook
firmware: ctrl-testhook

# ---- libFuzzer harnesses (clang) -------------------------------------------
# The code under test gets coverage instrumentation (fuzzer-no-link) and the
# sanitizers; only the harnesses are held to the project's -Werror set (the
# core is held to it by gcc in the main build, cantools' code by nobody).
fuzz-build: $(FUZZ_BINS)

$(FUZZ_DIR)/core/%.o: firmware/core/src/%.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Wall -Wextra $(CORE_INC) -c $< -o $@
$(FUZZ_DIR)/gen/arm.o: $(GEN)/arm.c $(GEN)/arm.h
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Wall -c $< -o $@
$(FUZZ_DIR)/port/pycan_msgpack.o: firmware/port/linux/pycan_msgpack.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Wall -Wextra $(FUZZ_INC) -c $< -o $@
$(FUZZ_DIR)/%.o: fuzz/%.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link $(WARN) $(FUZZ_INC) -c $< -o $@

$(FUZZ_DIR)/fuzz_ctrl: $(FUZZ_DIR)/fuzz_ctrl.o $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer -o $@ $^
$(FUZZ_DIR)/fuzz_pycan_msgpack: $(FUZZ_DIR)/fuzz_pycan_msgpack.o $(FUZZ_DIR)/port/pycan_msgpack.o
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer -o $@ $^

# Each harness starts from the checked-in seeds (read only) and a working
# corpus under build/ that keeps what earlier runs found. libFuzzer exits
# non-zero on the first crash, so the recipe (and make) fails.
fuzz: $(FUZZ_BINS)
	@set -e; for h in $(FUZZ_HARNESSES); do \
	    mkdir -p $(FUZZ_DIR)/corpus/$$h $(FUZZ_DIR)/artifacts; \
	    echo "fuzz: $$h for $(FUZZ_SECONDS) s"; \
	    max=$(FUZZ_MAXLEN_ctrl); [ $$h = ctrl ] || max=$(FUZZ_MAXLEN_pycan_msgpack); \
	    $(FUZZ_DIR)/fuzz_$$h $(FUZZ_DIR)/corpus/$$h fuzz/corpus/$$h \
	        -max_total_time=$(FUZZ_SECONDS) -max_len=$$max $(FUZZ_OPTS) \
	        -artifact_prefix=$(FUZZ_DIR)/artifacts/$$h- 2>&1 \
	        | tee $(FUZZ_DIR)/$$h.log | grep -E '^(#[0-9]+[[:space:]]+(INITED|DONE)|stat::|==|SUMMARY|fuzz_|  |.*runtime error|Test unit written)' ; \
	    test $${PIPESTATUS[0]} -eq 0 || { echo "fuzz: $$h failed, see $(FUZZ_DIR)/$$h.log"; exit 1; }; \
	done
fuzz: SHELL := /bin/bash

fuzz-corpus: $(STAMP)
	$(BIN)/python fuzz/gen_corpus.py --dbc dbc/arm.dbc --out fuzz/corpus

# ---- sanitised host unit tests of the core (gcc or clang) -------------------
sanitize-test: $(SAN_DIR)/test_core_sanitized

$(SAN_DIR)/core/%.o: firmware/core/src/%.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(SAN_CC) $(SAN_CFLAGS) $(WARN) $(CORE_INC) -c $< -o $@
$(SAN_DIR)/gen/arm.o: $(GEN)/arm.c $(GEN)/arm.h
	@mkdir -p $(dir $@)
	$(SAN_CC) $(SAN_CFLAGS) -Wall -c $< -o $@
$(SAN_DIR)/test_core_sanitized: tests/csan/test_core_sanitized.c $(SAN_CORE) $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(SAN_CC) $(SAN_CFLAGS) $(WARN) $(CORE_INC) -Ifuzz -o $@ $< $(SAN_CORE)

# ---- ctypes helper (tests/fuzz/test_frame_storm.py) -------------------------
ctrl-testhook: $(BUILD)/libctrl_testhook.so
$(BUILD)/libctrl_testhook.so: fuzz/ctrl_testhook.c fuzz/fz_ctrl_cfg.h $(BUILD)/libfwcore.so
	$(CC) -std=c11 $(CFLAGS) $(WARN) -fPIC -shared $(CORE_INC) -Ifuzz -o $@ $< \
	    -L$(BUILD) -l:libfwcore.so -Wl,-rpath,'$$ORIGIN'
