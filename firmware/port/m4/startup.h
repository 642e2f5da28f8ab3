/*
 * startup.h: what the reset code (startup.c) leaves for the rest of the
 * image: the vector table, the painted stack and the way to stop.
 *
 * At reset the stack (link.ld: the bottom FW_M4_STACK_SIZE bytes of RAM) is
 * painted with FW_M4_STACK_PAINT below the reset handler's own frame, .data
 * is copied from flash and .bss zeroed, then main() runs. Nothing here
 * allocates.
 */
#ifndef FW_M4_STARTUP_H
#define FW_M4_STARTUP_H

#include <stdint.h>

#define FW_M4_STACK_PAINT 0xC5C5C5C5u

/* The stack's size, and the most of it ever used since reset: the bytes
 * from the top down to the lowest word no longer holding the paint (an
 * upper bound by at most one word that happened to be written with the
 * paint value). Safe to call at any time; scans the stack, so not in a
 * timed path. */
uint32_t fw_m4_stack_size_bytes(void);
uint32_t fw_m4_stack_used_bytes(void);

/* Stops for good in the safe state: interrupts off, no frame is ever sent
 * again (so no torque: a drive's outputs stay off and its brake engaged),
 * after one line "!halt WHY\r" on the UART (best effort: bounded waits, the
 * UART enabled if it was not). Used for a refused boot configuration, a
 * fault exception and FW_ASSERT. */
_Noreturn void fw_m4_halt(const char *why);

/* Interrupt handlers the vector table names (defined by their modules). */
void fw_m4_systick_isr(void);   /* clock.c */
void fw_m4_uart0_rx_isr(void);  /* uart.c */
void fw_m4_timer0_isr(void);    /* clock.c */

#endif /* FW_M4_STARTUP_H */
