# armhil: `make run` runs the stack, `make test` runs the tests. Both do all
# the set-up: .venv with pinned Python packages, C codecs generated from
# dbc/arm.dbc by cantools, the firmware built.
PY       ?= python3
VENV     := .venv
BIN      := $(VENV)/bin
BUILD    := build
GEN      := $(BUILD)/gen
STAMP    := $(VENV)/.installed
NS       := scripts/armhil-ns

CC       ?= gcc
WARN     := -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow
CFLAGS   ?= -O2 -g
CORE_INC := -Ifirmware/core/include -I$(GEN)
CORE_SRCS := $(sort $(wildcard firmware/core/src/*.c))
PORT_SRCS := $(sort $(wildcard firmware/port/linux/*.c))
CORE_OBJS := $(CORE_SRCS:firmware/core/src/%.c=$(BUILD)/core/%.o)
PORT_OBJS := $(PORT_SRCS:firmware/port/linux/%.c=$(BUILD)/port/%.o)
GEN_OBJ  := $(BUILD)/gen/arm.o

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
TRACE_OPTS = --viewer $(VIEWER) $(if $(CONNECT),--connect $(CONNECT)) $(if $(CANLOG),--canlog $(CANLOG)) \
             --decimate $(DECIMATE)

.PHONY: all venv codegen firmware test run demo bench clean
all: venv firmware

venv: $(STAMP)
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check -e '.[test]'
	@touch $@

codegen: $(GEN)/arm.c
# Generated, never edited: cantools writes build/gen/arm.{c,h} from the DBC.
$(GEN)/arm.c $(GEN)/arm.h &: dbc/arm.dbc $(STAMP)
	@mkdir -p $(GEN)
	$(BIN)/cantools generate_c_source --no-floating-point-numbers -o $(GEN) dbc/arm.dbc

firmware: $(BUILD)/armfw $(BUILD)/libfwcore.so

# The generated codec is its own translation unit, compiled without -Wconversion
# (cantools' code is not ours to fix) and with -ffunction-sections so that the
# double-valued *_is_in_phys_range helpers it always emits are never linked.
$(GEN_OBJ): $(GEN)/arm.c
	$(CC) -std=c11 $(CFLAGS) -fPIC -ffunction-sections -fdata-sections -Wall -Werror -c $< -o $@

$(BUILD)/core/%.o: firmware/core/src/%.c $(GEN)/arm.h $(wildcard firmware/core/include/fw/*.h)
	@mkdir -p $(dir $@)
	$(CC) -std=c11 $(CFLAGS) $(WARN) -fPIC -ffunction-sections -mgeneral-regs-only $(CORE_INC) -c $< -o $@

$(BUILD)/port/%.o: firmware/port/linux/%.c $(GEN)/arm.h $(wildcard firmware/core/include/fw/*.h firmware/port/linux/*.h)
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -D_GNU_SOURCE $(CFLAGS) $(WARN) $(CORE_INC) -Ifirmware/port/linux -c $< -o $@

$(BUILD)/libfwcore.a: $(CORE_OBJS) $(GEN_OBJ)
	rm -f $@ && ar rcs $@ $^

# Shared build of the core for the Python tests and `armctl kin` (ctypes).
$(BUILD)/libfwcore.so: $(CORE_OBJS) $(GEN_OBJ)
	$(CC) -shared -Wl,--gc-sections -o $@ $^

$(BUILD)/armfw: $(PORT_OBJS) $(BUILD)/libfwcore.a
	$(CC) -Wl,--gc-sections -o $@ $(PORT_OBJS) $(BUILD)/libfwcore.a -lm

test: all
	$(NS) run --pidfile $(BUILD)/test-netns.pid -- $(BIN)/python -m pytest -q

# make run [MODE=lockstep|realtime] [RTF=1.0] [SCHED=fifo|normal] [RUN=name] [GAINS=preset]
#          [PAYLOAD=kg] [RRD=file] [VIEWER=auto|none|spawn|web] [CONNECT=url] [CANLOG=file]
#          [DECIMATE=N]
run: all
	@ARMHIL_VIEWER=$(VIEWER) ARMHIL_CONNECT=$(CONNECT) ARMHIL_PYTHON=$(BIN)/python \
	$(NS) run --run $(RUN) -- $(BIN)/python -m armhil.stack run --run $(RUN) \
	    --mode $(MODE) --rtf $(RTF) --sched $(SCHED) --gains $(GAINS) $(if $(PAYLOAD),--payload $(PAYLOAD)) \
	    $(if $(RRD),--rrd $(RRD)) $(TRACE_OPTS)

demo: all
	$(NS) run --pidfile $(BUILD)/demo-netns.pid -- $(BIN)/python -m armhil.stack demo \
	    --goals $(GOALS) --summary $(SUMMARY) --gains $(GAINS) \
	    $(if $(PAYLOAD),--payload $(PAYLOAD)) $(if $(RRD),--rrd $(RRD)) --viewer none \
	    $(if $(CANLOG),--canlog $(CANLOG))

clean:
	rm -rf $(BUILD) .run

# Targets contributed per area (kinematics bench, float-free check, fuzzing, ...).
-include $(sort $(wildcard mk/*.mk))
