/* host_shim.c: what the ctypes tests of the M4 port's hardware-free modules
 * need beyond their headers (compiled into build/m4/libfwm4_host.so). */
#include <stddef.h>

#include "bootrec.h"
#include "slcan.h"

size_t fw_m4test_sizeof_bootrec(void) { return sizeof(fw_bootrec_t); }
size_t fw_m4test_sizeof_reader(void) { return sizeof(fw_slcan_reader_t); }
size_t fw_m4test_sizeof_state(void) { return sizeof(fw_slcan_state_t); }
size_t fw_m4test_sizeof_frame(void) { return sizeof(fw_can_frame_t); }
size_t fw_m4test_sizeof_problem(void) { return sizeof(fw_cfg_problem_t); }
fw_ctrl_cfg_t *fw_m4test_bootrec_cfg(fw_bootrec_t *b) { return &b->cfg; }
unsigned fw_m4test_bootrec_refused(const fw_bootrec_t *b) { return b->refused; }
unsigned fw_m4test_bootrec_taken(const fw_bootrec_t *b) { return b->taken; }
void fw_m4test_state_set(fw_slcan_state_t *st, int open, int may_open)
{
    st->open = open != 0;
    st->may_open = may_open != 0;
}
int fw_m4test_state_open(const fw_slcan_state_t *st) { return st->open; }
