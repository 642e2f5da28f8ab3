# file: firmware/core/src/proto.c
# An e-stop that is acknowledged but not obeyed: the state never changes.
s/^    fw_ctrl_enter(cfg, c, FW_STATE_ESTOP, out);$/    (void)cfg; \/* mutant: estop ignored *\//
