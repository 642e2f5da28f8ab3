/*
 * board.h: the registers of the emulated board this port runs on, QEMU's
 * `-M mps2-an386` (ARM MPS2 with a Cortex-M4, AN386), and of the Cortex-M4
 * core itself (SysTick, SCB, NVIC: the same on every Cortex-M4 part).
 *
 * Only the peripherals the port uses: UART0 (CMSDK APB UART) and SysTick.
 * Register offsets and bits are CMSDK's (ARM DDI0479) as QEMU 7.2 models
 * them (hw/char/cmsdk-apb-uart.c); the UART's interrupt numbers are
 * QEMU's mps2.c wiring (UART0 RX = IRQ 0, TX = IRQ 1).
 *
 * Clock: QEMU drives the board's peripherals and SysTick's processor clock
 * at SYSCLK = 25 MHz (FW_M4_CORE_HZ). With `-icount shift=0` one guest
 * instruction is one ns of virtual time, so SysTick counts once per 40
 * instructions, deterministically (the port measures the factor at boot:
 * main.c). On a real STM32F405 the core clock would be 168 MHz; only
 * FW_M4_CORE_HZ changes.
 */
#ifndef FW_M4_BOARD_H
#define FW_M4_BOARD_H

#include <stdint.h>

#ifndef FW_M4_CORE_HZ
#define FW_M4_CORE_HZ 25000000u
#endif

#define FW_M4_REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* CMSDK APB UART0 */
#define FW_M4_UART0_BASE        0x40004000u
#define FW_M4_UART_DATA         FW_M4_REG(FW_M4_UART0_BASE + 0x00u)
#define FW_M4_UART_STATE        FW_M4_REG(FW_M4_UART0_BASE + 0x04u)
#define FW_M4_UART_CTRL         FW_M4_REG(FW_M4_UART0_BASE + 0x08u)
#define FW_M4_UART_INTSTATUS    FW_M4_REG(FW_M4_UART0_BASE + 0x0Cu)  /* write 1 to clear */
#define FW_M4_UART_BAUDDIV      FW_M4_REG(FW_M4_UART0_BASE + 0x10u)  /* >= 16 */
#define FW_M4_UART_STATE_TXFULL (1u << 0)
#define FW_M4_UART_STATE_RXFULL (1u << 1)
#define FW_M4_UART_CTRL_TX_EN   (1u << 0)
#define FW_M4_UART_CTRL_RX_EN   (1u << 1)
#define FW_M4_UART_CTRL_RX_INTEN (1u << 3)
#define FW_M4_UART_INT_RX       (1u << 1)
#define FW_M4_UART0_RX_IRQ      0u

/* CMSDK APB timer 0 (a 32-bit down-counter at SYSCLK, IRQ 8) */
#define FW_M4_TIMER0_CTRL       FW_M4_REG(0x40000000u)
#define FW_M4_TIMER0_VALUE      FW_M4_REG(0x40000004u)
#define FW_M4_TIMER0_RELOAD     FW_M4_REG(0x40000008u)
#define FW_M4_TIMER0_INTCLEAR   FW_M4_REG(0x4000000Cu)
#define FW_M4_TIMER_CTRL_EN     (1u << 0)
#define FW_M4_TIMER_CTRL_IRQEN  (1u << 3)
#define FW_M4_TIMER0_IRQ        8u

/* SysTick */
#define FW_M4_SYST_CSR          FW_M4_REG(0xE000E010u)
#define FW_M4_SYST_RVR          FW_M4_REG(0xE000E014u)
#define FW_M4_SYST_CVR          FW_M4_REG(0xE000E018u)
#define FW_M4_SYST_CSR_ENABLE   (1u << 0)
#define FW_M4_SYST_CSR_TICKINT  (1u << 1)
#define FW_M4_SYST_CSR_CORECLK  (1u << 2)
#define FW_M4_SYST_RELOAD_MAX   0x00FFFFFFu

/* SCB and NVIC */
#define FW_M4_SCB_ICSR          FW_M4_REG(0xE000ED04u)
#define FW_M4_SCB_ICSR_PENDSTSET (1u << 26)
#define FW_M4_SCB_ICSR_PENDSTCLR (1u << 25)
#define FW_M4_NVIC_ISER0        FW_M4_REG(0xE000E100u)

/* Interrupt masking (PRIMASK) and sleep. */
static inline uint32_t fw_m4_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask) : : "memory");
    return primask;
}

static inline void fw_m4_irq_restore(uint32_t primask)
{
    __asm__ volatile("msr primask, %0" : : "r"(primask) : "memory");
}

/* Sleeps until an interrupt is pending; with PRIMASK set it still wakes
 * (the interrupt is then taken once PRIMASK is cleared), which is what
 * makes "check for work, then sleep" race-free (main.c). */
static inline void fw_m4_wait_for_interrupt(void)
{
    __asm__ volatile("dsb\n\twfi" : : : "memory");
}

#endif /* FW_M4_BOARD_H */
