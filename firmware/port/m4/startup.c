/* startup.c: the vector table, the reset handler (stack paint, .data, .bss,
 * main), the fault handlers and the safe halt (startup.h). */
#include "startup.h"

#include <stddef.h>

#include "board.h"
#include "uart.h"

/* linker symbols (link.ld) */
extern uint32_t fw_m4_stack_bottom[], fw_m4_stack_top[];
extern uint32_t fw_m4_data_start[], fw_m4_data_end[], fw_m4_data_load[];
extern uint32_t fw_m4_bss_start[], fw_m4_bss_end[];

int main(void);
_Noreturn void fw_m4_reset(void);
static void fault_isr(void);
static void unexpected_isr(void);

/* The Cortex-M vector table: the initial stack pointer, then the handlers
 * (system exceptions 1..15, then external interrupts). A struct rather than
 * one array so that the first word can be a data pointer and the rest
 * function pointers without a conversion ISO C forbids. */
#define FW_M4_IRQ_COUNT 32
typedef struct {
    uint32_t *initial_sp;
    void (*handler[15 + FW_M4_IRQ_COUNT])(void);
} vector_table_t;

_Static_assert(FW_M4_UART0_RX_IRQ == 0u && FW_M4_TIMER0_IRQ == 8u,
               "the table below puts UART0 RX at IRQ 0 and timer 0 at IRQ 8");
#define UNEXPECTED8 unexpected_isr, unexpected_isr, unexpected_isr, unexpected_isr, \
                    unexpected_isr, unexpected_isr, unexpected_isr, unexpected_isr
__attribute__((section(".vectors"), used))
static const vector_table_t vectors = {
    .initial_sp = fw_m4_stack_top,
    .handler = {
        [0] = fw_m4_reset,                  /* 1 reset */
        [1] = fault_isr,                    /* 2 NMI */
        [2] = fault_isr,                    /* 3 HardFault */
        [3] = fault_isr,                    /* 4 MemManage */
        [4] = fault_isr,                    /* 5 BusFault */
        [5] = fault_isr,                    /* 6 UsageFault */
        [10] = unexpected_isr,              /* 11 SVCall */
        [11] = unexpected_isr,              /* 12 DebugMonitor */
        [13] = unexpected_isr,              /* 14 PendSV */
        [14] = fw_m4_systick_isr,           /* 15 SysTick */
        /* external interrupts: UART0 RX (IRQ 0), timer 0 (IRQ 8), every other one unexpected */
        [15] = fw_m4_uart0_rx_isr,
        unexpected_isr, unexpected_isr, unexpected_isr, unexpected_isr,
        unexpected_isr, unexpected_isr, unexpected_isr,
        fw_m4_timer0_isr, unexpected_isr, unexpected_isr, unexpected_isr,      /* IRQ 8: timer 0 */
        unexpected_isr, unexpected_isr, unexpected_isr, unexpected_isr,
        UNEXPECTED8, UNEXPECTED8,
    },
};

_Noreturn void fw_m4_reset(void)
{
    /* Paint the stack below this function's own frame (the hardware has
     * set SP to fw_m4_stack_top); 64 bytes of margin for the frame. */
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (volatile uint32_t *p = fw_m4_stack_bottom; p < sp - 16; p++) {
        *p = FW_M4_STACK_PAINT;
    }
    for (uint32_t *src = fw_m4_data_load, *dst = fw_m4_data_start; dst < fw_m4_data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = fw_m4_bss_start; dst < fw_m4_bss_end;) {
        *dst++ = 0u;
    }
    (void)main();
    fw_m4_halt("main returned");
}

uint32_t fw_m4_stack_size_bytes(void)
{
    return (uint32_t)((uintptr_t)fw_m4_stack_top - (uintptr_t)fw_m4_stack_bottom);
}

uint32_t fw_m4_stack_used_bytes(void)
{
    const volatile uint32_t *p = fw_m4_stack_bottom;
    while (p < fw_m4_stack_top && *p == FW_M4_STACK_PAINT) {
        p++;
    }
    return (uint32_t)((uintptr_t)fw_m4_stack_top - (uintptr_t)p);
}

_Noreturn void fw_m4_halt(const char *why)
{
    (void)fw_m4_irq_save();
    FW_M4_SYST_CSR = 0u;        /* no more ticks: nothing runs after this */
    fw_m4_uart_panic_write("!halt ");
    fw_m4_uart_panic_write(why);
    fw_m4_uart_panic_write("\r");
    for (;;) {
        fw_m4_wait_for_interrupt();
    }
}

static void fault_isr(void)
{
    fw_m4_halt("fault exception");
}

static void unexpected_isr(void)
{
    fw_m4_halt("unexpected exception");
}
