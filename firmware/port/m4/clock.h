/*
 * clock.h: SysTick, the image's only clock: the control tick in real time
 * and the instruction counter behind the budget figures (main.c).
 *
 * SysTick counts down at the processor clock (FW_M4_CORE_HZ) from its
 * reload value and interrupts at each wrap; this module counts the wraps.
 *   fw_m4_clock_start(period)   (re)starts it with a period of `period`
 *                                counts: FW_M4_CORE_HZ / rate_hz for the
 *                                real-time tick, FW_M4_CLOCK_FREE (the
 *                                24-bit maximum) as a free-running counter.
 *   fw_m4_clock_now()            counts since the start, 64-bit: wraps *
 *                                period + the current count; correct also
 *                                with interrupts masked over a wrap (it
 *                                reads SysTick's pending bit).
 *   fw_m4_clock_take_periods()   how many periods ended since the last call.
 *
 * Under QEMU with -icount shift=0 a count is a fixed number of guest
 * instructions (40 on mps2-an386: 1 ns per instruction, 25 MHz); the port
 * measures the factor against a loop of known length (fw_m4_clock_calibrate).
 * Instructions are not cycles: on a real Cortex-M4 loads, branches,
 * divisions and flash wait states cost more than one cycle.
 *
 * ISR safety: the wrap count is written by the SysTick interrupt only.
 */
#ifndef FW_M4_CLOCK_H
#define FW_M4_CLOCK_H

#include <stdbool.h>
#include <stdint.h>

#define FW_M4_CLOCK_FREE 0x01000000u   /* counts per wrap of the free-running counter */

void fw_m4_clock_start(uint32_t period_counts);
uint64_t fw_m4_clock_now(void);
uint32_t fw_m4_clock_take_periods(void);

/* Has a period ended that fw_m4_clock_take_periods has not taken yet? */
bool fw_m4_clock_periods_pending(void);

/* A nap: timer 0 interrupts once, `counts` from now (any earlier nap is
 * replaced). Why: QEMU 7.2's CMSDK UART takes the host's next byte only on a
 * pass of QEMU's main loop after the guest has read the last one, and the
 * model does not ask for that pass (it never calls
 * qemu_chr_fe_accept_input); each time the vCPU goes idle QEMU makes one
 * pass, but a pass that re-enables the socket only polls it on the next.
 * Sleeping in short naps for a while after each byte makes those passes
 * (measured here: a 22-byte encoder line and its answers took 6 ms
 * without naps, 2 ms with 32 naps of 1 us). A real MCU's UART needs none
 * of this; the naps never run inside a measured call. */
void fw_m4_clock_nap(uint32_t counts);

/* Counts taken by `loops` iterations of a two-instruction loop (subs, bne),
 * run with interrupts masked: the calibration of counts against
 * instructions (2 * loops instructions, plus a few of call overhead that
 * the caller removes by measuring two lengths). */
uint32_t fw_m4_clock_calibrate(uint32_t loops);

#endif /* FW_M4_CLOCK_H */
