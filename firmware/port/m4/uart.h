/*
 * uart.h: UART0 of the board (CMSDK APB UART, board.h), 8N1, as the image's
 * one link to the host: SLCAN lines and the boot configuration (main.c).
 *
 * Receive: an interrupt moves each byte into a ring the main loop reads.
 * The UART holds one byte; when the ring is full the interrupt leaves the
 * byte in the UART (no byte is dropped), and the emulated UART then takes
 * no more from the host until it is read (QEMU's cmsdk-apb-uart only
 * accepts a byte while RXFULL is clear): back-pressure instead of loss.
 * fw_m4_uart_getc() reads that held byte once the ring has room again.
 *
 * Transmit: blocking, byte by byte, waiting while TXFULL (under QEMU the
 * byte leaves at once unless the host stops reading the socket).
 *
 * Thread/ISR safety: one main-loop caller; the ring has one producer (the
 * RX interrupt) and one consumer (fw_m4_uart_getc). Not for use from other
 * interrupts, except fw_m4_uart_panic_write.
 */
#ifndef FW_M4_UART_H
#define FW_M4_UART_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FW_M4_UART_RX_RING 1024u  /* bytes; a power of two */

/* Enables TX, RX and the RX interrupt at baud_hz (BAUDDIV = core clock /
 * baud_hz; QEMU's socket backend ignores the rate, a real line would not). */
void fw_m4_uart_init(uint32_t baud_hz);

/* The next received byte: true and *byte, or false when none is waiting. */
bool fw_m4_uart_getc(uint8_t *byte);

/* Is a byte waiting (in the ring or held in the UART)? For the main loop's
 * "anything to do before sleeping" check, with interrupts masked. */
bool fw_m4_uart_rx_pending(void);

/* Sends n bytes (blocking). */
void fw_m4_uart_write(const char *s, size_t n);
void fw_m4_uart_puts(const char *s);

/* For fw_m4_halt: enables TX if needed and writes with bounded waits, from
 * any context. */
void fw_m4_uart_panic_write(const char *s);

/* Receive statistics (counters only grow). */
typedef struct {
    uint32_t rx_bytes;      /* bytes taken from the UART */
    uint32_t rx_held;       /* times the ring was full and the UART held a byte */
    uint32_t tx_bytes;
} fw_m4_uart_stats_t;
void fw_m4_uart_stats(fw_m4_uart_stats_t *st);

#endif /* FW_M4_UART_H */
