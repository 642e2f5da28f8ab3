# mk/port.mk: the Linux port (firmware/port/linux) and build/armfw, the
# firmware on the virtual target: the port's sources, armfw's generated
# option table, and the native core (build/libfwcore.a). The port includes
# the core's public headers and its own, never the generated codec.
PORT_DIR  := firmware/port/linux
PORT_SRCS := $(sort $(wildcard $(PORT_DIR)/*.c))
PORT_INC  := -Ifirmware/core/include -I$(PORT_DIR)
PORT_FLAGS := -std=c11 -D_GNU_SOURCE $(CFLAGS) $(WARN) $(DEPFLAGS) $(PORT_INC)
PORT_OBJS := $(PORT_SRCS:$(PORT_DIR)/%.c=$(BUILD)/port/%.o) $(BUILD)/port/armfw_options.o

$(BUILD)/port/%.o: $(PORT_DIR)/%.c
	@mkdir -p $(@D)
	$(CC) $(PORT_FLAGS) -c $< -o $@
$(BUILD)/port/armfw_options.o: $(GEN)/armfw_options.c
	@mkdir -p $(@D)
	$(CC) $(PORT_FLAGS) -c $< -o $@
-include $(wildcard $(BUILD)/port/*.d)

$(BUILD)/armfw: $(PORT_OBJS) $(native_LIB)
	$(CC) -Wl,--gc-sections -o $@ $(PORT_OBJS) $(native_LIB) -lm
