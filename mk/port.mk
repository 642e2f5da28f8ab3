# mk/port.mk: test builds of the Linux port's CAN link (firmware/port/linux),
# independent of the generated codec and of main.c:
#   build/port_probe        tests/port/link_probe.c + the link sources
#   build/port_probe_asan   the same under ASan/UBSan (tests/port decode fuzz)
#   build/libpycan_msgpack.so  the msgpack codec alone, for ctypes
PORTLINK_DIR   := firmware/port/linux
PORTLINK_SRCS  := $(addprefix $(PORTLINK_DIR)/,can_link.c can_socketcan.c can_udpmc.c \
                    pycan_msgpack.c netguard.c)
PORTLINK_HDRS  := $(addprefix $(PORTLINK_DIR)/,can_link.h pycan_msgpack.h netguard.h) \
                  firmware/core/include/fw/can_frame.h
PORTLINK_FLAGS := -std=c11 -D_GNU_SOURCE $(WARN) -Ifirmware/core/include -I$(PORTLINK_DIR)
PORTLINK_SAN   := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined \
                  -fno-sanitize-recover=all

.PHONY: port-probes
port-probes: $(BUILD)/port_probe $(BUILD)/port_probe_asan $(BUILD)/libpycan_msgpack.so
firmware: port-probes

$(BUILD)/port_probe: tests/port/link_probe.c $(PORTLINK_SRCS) $(PORTLINK_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(PORTLINK_FLAGS) $(CFLAGS) -o $@ $< $(PORTLINK_SRCS)

$(BUILD)/port_probe_asan: tests/port/link_probe.c $(PORTLINK_SRCS) $(PORTLINK_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(PORTLINK_FLAGS) $(PORTLINK_SAN) -o $@ $< $(PORTLINK_SRCS)

$(BUILD)/libpycan_msgpack.so: $(PORTLINK_DIR)/pycan_msgpack.c $(PORTLINK_DIR)/pycan_msgpack.h \
                              firmware/core/include/fw/can_frame.h
	@mkdir -p $(dir $@)
	$(CC) $(PORTLINK_FLAGS) $(CFLAGS) -fPIC -shared -o $@ $<
