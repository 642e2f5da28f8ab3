/* uart.c: UART0 with an interrupt-fed receive ring and blocking transmit
 * (uart.h). */
#include "uart.h"

#include "board.h"
#include "startup.h"

_Static_assert((FW_M4_UART_RX_RING & (FW_M4_UART_RX_RING - 1u)) == 0u, "ring size: a power of two");

static volatile uint8_t g_ring[FW_M4_UART_RX_RING];
static volatile uint32_t g_head;    /* written by the ISR only */
static volatile uint32_t g_tail;    /* written by the main loop only */
static volatile uint32_t g_rx_bytes, g_rx_held, g_tx_bytes;

void fw_m4_uart_init(uint32_t baud_hz)
{
    FW_M4_UART_CTRL = 0u;
    FW_M4_UART_BAUDDIV = FW_M4_CORE_HZ / baud_hz;
    FW_M4_UART_INTSTATUS = 0xFu;
    FW_M4_UART_CTRL = FW_M4_UART_CTRL_TX_EN | FW_M4_UART_CTRL_RX_EN | FW_M4_UART_CTRL_RX_INTEN;
    FW_M4_NVIC_ISER0 = 1u << FW_M4_UART0_RX_IRQ;
}

/* Moves held bytes into the ring while it has room. Called by the ISR and,
 * with interrupts masked, by the main loop (after the ring was full). */
static void drain_uart(void)
{
    while ((FW_M4_UART_STATE & FW_M4_UART_STATE_RXFULL) != 0u) {
        const uint32_t head = g_head;
        if (head - g_tail >= FW_M4_UART_RX_RING) {
            g_rx_held++;
            return;         /* the UART keeps the byte: back-pressure */
        }
        g_ring[head & (FW_M4_UART_RX_RING - 1u)] = (uint8_t)FW_M4_UART_DATA;
        g_head = head + 1u;
        g_rx_bytes++;
    }
}

void fw_m4_uart0_rx_isr(void)
{
    /* The RX interrupt status is set by each arrival and cleared here. */
    FW_M4_UART_INTSTATUS = FW_M4_UART_INT_RX;
    drain_uart();
}

bool fw_m4_uart_getc(uint8_t *byte)
{
    uint32_t tail = g_tail;
    if (g_head == tail) {
        /* Empty ring: a byte the ISR left in the UART while the ring was
         * full raises no new interrupt; take it here. */
        const uint32_t primask = fw_m4_irq_save();
        drain_uart();
        fw_m4_irq_restore(primask);
        if (g_head == tail) {
            return false;
        }
    }
    *byte = g_ring[tail & (FW_M4_UART_RX_RING - 1u)];
    g_tail = tail + 1u;
    return true;
}

bool fw_m4_uart_rx_pending(void)
{
    return g_head != g_tail || (FW_M4_UART_STATE & FW_M4_UART_STATE_RXFULL) != 0u;
}

void fw_m4_uart_write(const char *s, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        while ((FW_M4_UART_STATE & FW_M4_UART_STATE_TXFULL) != 0u) {
        }
        FW_M4_UART_DATA = (uint8_t)s[k];
    }
    g_tx_bytes += (uint32_t)n;
}

void fw_m4_uart_puts(const char *s)
{
    size_t n = 0;
    while (s[n] != '\0') {
        n++;
    }
    fw_m4_uart_write(s, n);
}

void fw_m4_uart_panic_write(const char *s)
{
    if ((FW_M4_UART_CTRL & FW_M4_UART_CTRL_TX_EN) == 0u) {
        FW_M4_UART_BAUDDIV = FW_M4_CORE_HZ / 115200u;
        FW_M4_UART_CTRL |= FW_M4_UART_CTRL_TX_EN;
    }
    for (; *s != '\0'; s++) {
        for (uint32_t spin = 0; spin < 1000000u &&
             (FW_M4_UART_STATE & FW_M4_UART_STATE_TXFULL) != 0u; spin++) {
        }
        FW_M4_UART_DATA = (uint8_t)*s;
    }
}

void fw_m4_uart_stats(fw_m4_uart_stats_t *st)
{
    st->rx_bytes = g_rx_bytes;
    st->rx_held = g_rx_held;
    st->tx_bytes = g_tx_bytes;
}
