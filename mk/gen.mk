# mk/gen.mk: generated sources, never edited, all in build/gen/.
#   make codegen   all of them:
#     arm.{c,h}           the frame codec, by cantools from dbc/arm.dbc
#     fw_cfg_default.h    the core's default configuration (nano-SI values)
#     armfw_options.c     armfw's option table
#   the last two by scripts/gen_fw_config.py from firmware/options.toml and
#   configs/*.toml (and the DBC, for the goal's wire resolution), so the
#   firmware's defaults are the TOML's.
GEN_CODEC   := $(GEN)/arm.c $(GEN)/arm.h
GEN_CONFIG  := $(GEN)/fw_cfg_default.h $(GEN)/armfw_options.c
GEN_HDRS    := $(GEN)/arm.h $(GEN)/fw_cfg_default.h
OPTIONS_TOML := firmware/options.toml

.PHONY: codegen
codegen: $(GEN_CODEC) $(GEN_CONFIG)

$(GEN_CODEC) &: dbc/arm.dbc $(STAMP)
	@mkdir -p $(GEN)
	$(BIN)/cantools generate_c_source --no-floating-point-numbers -o $(GEN) dbc/arm.dbc

$(GEN_CONFIG) &: $(OPTIONS_TOML) $(wildcard configs/*.toml configs/gains/*.toml) dbc/arm.dbc \
                 scripts/gen_fw_config.py host/armhil/launch/firmware.py $(STAMP)
	@mkdir -p $(GEN)
	$(BIN)/python scripts/gen_fw_config.py --options $(OPTIONS_TOML) --out $(GEN)
