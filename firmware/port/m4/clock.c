/* clock.c: SysTick as tick source and 64-bit counter (clock.h). */
#include "clock.h"

#include "board.h"
#include "startup.h"

static volatile uint32_t g_wraps;
static uint32_t g_period = FW_M4_CLOCK_FREE;
static uint32_t g_taken;

void fw_m4_clock_start(uint32_t period_counts)
{
    FW_M4_SYST_CSR = 0u;
    FW_M4_SCB_ICSR = FW_M4_SCB_ICSR_PENDSTCLR;
    g_period = period_counts;
    g_wraps = 0u;
    g_taken = 0u;
    FW_M4_SYST_RVR = period_counts - 1u;
    FW_M4_SYST_CVR = 0u;    /* any write clears it: the count starts from the reload */
    FW_M4_SYST_CSR = FW_M4_SYST_CSR_ENABLE | FW_M4_SYST_CSR_TICKINT | FW_M4_SYST_CSR_CORECLK;
}

void fw_m4_systick_isr(void)
{
    g_wraps++;
}

uint64_t fw_m4_clock_now(void)
{
    const uint32_t primask = fw_m4_irq_save();
    uint32_t wraps = g_wraps;
    uint32_t cvr = FW_M4_SYST_CVR;
    if ((FW_M4_SCB_ICSR & FW_M4_SCB_ICSR_PENDSTSET) != 0u) {
        /* a wrap the interrupt has not counted yet (masked): read again,
         * after it for sure */
        cvr = FW_M4_SYST_CVR;
        wraps++;
    }
    fw_m4_irq_restore(primask);
    /* SysTick raises its interrupt as it reaches 0, reloads on the next
     * count, and starts (CVR written) at 0: after each wrap the count reads
     * 0, RVR, RVR-1, ..., 1. */
    const uint32_t in_period = cvr == 0u ? 0u : g_period - cvr;
    return (uint64_t)wraps * g_period + in_period;
}

uint32_t fw_m4_clock_take_periods(void)
{
    const uint32_t wraps = g_wraps;
    const uint32_t n = wraps - g_taken;
    g_taken = wraps;
    return n;
}

bool fw_m4_clock_periods_pending(void)
{
    return g_wraps != g_taken;
}

void fw_m4_clock_nap(uint32_t counts)
{
    FW_M4_TIMER0_CTRL = 0u;
    FW_M4_TIMER0_INTCLEAR = 1u;
    FW_M4_TIMER0_RELOAD = counts;
    FW_M4_TIMER0_VALUE = counts;
    FW_M4_NVIC_ISER0 = 1u << FW_M4_TIMER0_IRQ;
    FW_M4_TIMER0_CTRL = FW_M4_TIMER_CTRL_EN | FW_M4_TIMER_CTRL_IRQEN;
}

void fw_m4_timer0_isr(void)
{
    FW_M4_TIMER0_CTRL = 0u;     /* once */
    FW_M4_TIMER0_INTCLEAR = 1u;
}

uint32_t fw_m4_clock_calibrate(uint32_t loops)
{
    const uint32_t primask = fw_m4_irq_save();
    const uint64_t t0 = fw_m4_clock_now();
    uint32_t n = loops;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    const uint64_t t1 = fw_m4_clock_now();
    fw_m4_irq_restore(primask);
    return (uint32_t)(t1 - t0);
}
