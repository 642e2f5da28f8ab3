# armhil: `make run` runs the stack, `make test` runs the tests. Both do all
# the set-up: .venv with pinned Python packages, C codecs generated from
# dbc/arm.dbc by cantools, the firmware built.
#
# Plain `make` builds the product only: the venv (armctl), the generated
# sources, build/armfw and build/libfwcore.so (`armctl kin` loads it), the
# Python packages byte-compiled.
# `make test` (and test-fast, test-soak: the tiers, mk/test.mk) builds
# everything the tests need first (`make test-builds`), then runs pytest; no
# test runs make itself. The rest lives in mk/, one file per purpose,
# included in this order:
#   mk/gen.mk       generated sources: the cantools codec, the core's defaults
#                   and armfw's option table from configs/ (codegen)
#   mk/core.mk      the firmware core, one template for its variants: native
#                   (static + shared), sanitised, fuzz, Cortex-M (core-arm)
#   mk/port.mk      the Linux port, build/armfw
#   mk/busmodel.mk  the CAN bus model's engine, build/libbusmodel.so
#   mk/test.mk      test, test-fast, test-soak, and the test-only builds
#                   (test-builds, ctrl-testhook, port-probes, sanitize-test)
#   mk/checks.mk    floatfree, doc-figures
#   mk/fuzz.mk      fuzz, fuzz-build, fuzz-corpus
#   mk/bench.mk     bench, bench-kin, bench-steps, bench-lockstep
#   mk/protocol.mk  protocol-doc, busload
#   mk/vcan.mk      test-vcan
#   mk/screenshot.mk  screenshot (a recording in the Rerun web viewer, headless)
#   mk/mutants.mk   mutants (the firmware and the judges broken on purpose: the tests must catch each)
#   mk/coverage.mk  coverage (the scenarios on a gcov build: lines, branches, states, faults)
#   mk/m4.mk        m4, m4-test-builds: the core on a bare-metal Cortex-M4
#                   image under QEMU (firmware/port/m4)
#   mk/soak.mk      soak-long (make run's stack for hours at a high real-time
#                   factor, checked at the end; not in make test)
PY       ?= python3
# Builds run one job per core unless -j was given (a fresh clone's builds
# took 52 s serially, 23 s with -j2, on this 2-core machine).
ifeq (,$(filter -j%,$(MAKEFLAGS)))
MAKEFLAGS += -j$(shell nproc 2>/dev/null || echo 1)
endif
VENV     := .venv
BIN      := $(VENV)/bin
BUILD    := build
GEN      := $(BUILD)/gen
STAMP    := $(VENV)/.installed
NS       := scripts/armhil-ns

CC       ?= gcc
WARN     := -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow
CFLAGS   ?= -O2 -g

GOALS    ?= configs/demo_path.csv
SUMMARY  ?= $(BUILD)/demo_summary.json
PAYLOAD  ?=
GAINS    ?= default
RRD      ?=
MODE     ?= lockstep
RTF      ?= 1.0
RUN      ?= default
SCHED    ?= fifo
VIEWER   ?= auto
CONNECT  ?=
CANLOG   ?=
DECIMATE ?= 1
# the recording's segments (defaults in configs/recording.toml; rosbag2's option names)
MAX_BAG_DURATION ?=
MAX_BAG_SIZE ?=
KEEP     ?=
# the firmware: linux (build/armfw) or m4 (the Cortex-M4 image under QEMU, mk/m4.mk)
TARGET   ?= linux
FIRMWARE_linux := $(BUILD)/armfw
FIRMWARE_m4    := $(BUILD)/m4/armfw-m4.elf
FIRMWARE := $(or $(FIRMWARE_$(TARGET)),$(error TARGET must be linux or m4, got '$(TARGET)'))
TRACE_OPTS = --viewer $(VIEWER) $(if $(CONNECT),--connect $(CONNECT)) $(if $(CANLOG),--canlog $(CANLOG)) \
             --decimate $(DECIMATE)
SPLIT_OPTS = $(if $(MAX_BAG_DURATION),--max-bag-duration $(MAX_BAG_DURATION)) \
             $(if $(MAX_BAG_SIZE),--max-bag-size $(MAX_BAG_SIZE)) $(if $(KEEP),--keep $(KEEP))

.PHONY: all venv firmware pyc run demo clean
all: venv firmware pyc

venv: $(STAMP)
# uv installs the pinned packages in ~30 s where pip takes ~70 s here (pip
# fetches one at a time); pip is the fallback where uv cannot be had or
# cannot reach the index (uv does not read pip.conf). --compile-bytecode as
# pip does: with PYTHONDONTWRITEBYTECODE set (it is, on this machine) nothing
# else ever writes the .pyc files, and every process would compile numpy,
# python-can, cantools and rerun from source (5.6 s against 1.7 s to import
# them; make test's pytest 404 s against 311 s).
UV_VERSION ?= 0.13.15
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@echo "venv: installing the pinned packages into $(VENV)"
	@if $(BIN)/python -m pip install -q --disable-pip-version-check uv==$(UV_VERSION) && \
	    $(BIN)/python -m uv pip install -q --compile-bytecode --python $(BIN)/python -e '.[test]'; then :; else \
	    echo "venv: uv could not install them; pip instead (slower)"; \
	    $(BIN)/python -m pip install -q --disable-pip-version-check -e '.[test]'; fi
	@touch $@

# The project's own modules byte-compiled (compileall; the .pyc files go in
# __pycache__, ignored by git), once per change: with PYTHONDONTWRITEBYTECODE
# set, as on this machine, Python never writes them itself, and each of make
# test's processes would compile what it imports from source again (0.2-0.3 s
# each).
PY_PKGS := protocol host sim_bridge rig tuning cli
pyc: $(BUILD)/pyc.stamp
$(BUILD)/pyc.stamp: $(shell find $(PY_PKGS) -name '*.py') | $(STAMP)
	@mkdir -p $(@D)
	@$(BIN)/python -m compileall -q -j 0 $(PY_PKGS) >/dev/null
	@touch $@

firmware: $(BUILD)/armfw $(BUILD)/libfwcore.so $(BUILD)/libarmfw_inproc.so $(BUILD)/libbusmodel.so

include mk/gen.mk mk/core.mk mk/port.mk mk/busmodel.mk mk/test.mk mk/checks.mk mk/fuzz.mk mk/bench.mk \
        mk/protocol.mk mk/vcan.mk mk/screenshot.mk mk/mutants.mk \
        mk/coverage.mk mk/m4.mk mk/soak.mk

# make run [MODE=lockstep|realtime] [RTF=1.0] [SCHED=fifo|normal] [RUN=name] [GAINS=preset]
#          [PAYLOAD=kg] [RRD=file] [VIEWER=auto|none|spawn|web] [CONNECT=url] [CANLOG=file]
#          [DECIMATE=N] [TARGET=linux|m4] [MAX_BAG_DURATION=S] [MAX_BAG_SIZE=SIZE] [KEEP=N|SIZE|all]
run: all $(FIRMWARE)
	@ARMHIL_VIEWER=$(VIEWER) ARMHIL_CONNECT=$(CONNECT) ARMHIL_PYTHON=$(BIN)/python \
	$(NS) run --run $(RUN) -- $(BIN)/armctl run --run $(RUN) --firmware $(FIRMWARE) \
	    --mode $(MODE) --rtf $(RTF) --sched $(SCHED) --gains $(GAINS) $(if $(PAYLOAD),--payload $(PAYLOAD)) \
	    $(if $(RRD),--rrd $(RRD)) $(TRACE_OPTS) $(SPLIT_OPTS)

demo: all $(FIRMWARE)
	$(BIN)/armctl demo --firmware $(FIRMWARE) --goals $(GOALS) --summary $(SUMMARY) --gains $(GAINS) \
	    $(if $(PAYLOAD),--payload $(PAYLOAD)) $(if $(RRD),--rrd $(RRD)) \
	    $(if $(CANLOG),--canlog $(CANLOG))

clean:
	rm -rf $(BUILD) .run
