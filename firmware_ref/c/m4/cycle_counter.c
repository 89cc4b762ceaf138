/*
 * cycle_counter.c - counts the instructions of each ladder_step call in the
 * Cortex-M4 harness under QEMU (docs/pil.md, "Instructions per cycle").
 *
 * Linked into the counting build only, with -Wl,--wrap=ladder_step: the harness's
 * call of ladder_step lands in __wrap_ladder_step, which reads SysTick's current
 * value (SYST_CVR, counting down from 2^24 - 1 at the processor clock) before and
 * after __real_ladder_step. Under `qemu-system-arm -icount shift=N` every guest
 * instruction advances QEMU's virtual clock by exactly 2^N ns, so SysTick ticks in
 * proportion to the instructions executed. A calibration loop of a known instruction
 * count (2 per iteration: subs, bne) gives ticks per instruction, an empty measured
 * region the cost of the two reads themselves. When the harness returns, one line
 *
 *     # m4_ticks calibration_instructions=I calibration_ticks=T overhead_ticks=O
 *       cycles=C total_ticks=S min_ticks=A max_ticks=B max_cycle=K
 *
 * (one line, '#': the protocol's debug output) reaches stdout; tools/bench/m4.py turns it
 * into instructions per cycle. K counts the cycles of the whole run from 0.
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>

#include "ladder_cycle.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u) /* control and status */
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u) /* reload value */
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u) /* current value */
#define SYST_CSR_ENABLE_PROCESSOR_CLOCK 0x5u         /* ENABLE | CLKSOURCE, no interrupt */
#define SYST_MASK 0xFFFFFFu                          /* the 24-bit counter */
#define LOOP_ITERATIONS_SHORT UINT32_C(1000)
#define LOOP_ITERATIONS_LONG UINT32_C(3000)

void __real_ladder_step(ladder_state_t *s, const ladder_inputs_t *inputs, ladder_outputs_t *out);
void __wrap_ladder_step(ladder_state_t *s, const ladder_inputs_t *inputs, ladder_outputs_t *out);

static uint32_t overhead_ticks, calibration_ticks;
static uint32_t min_ticks = UINT32_MAX, max_ticks, max_cycle, cycles;
static uint64_t total_ticks;

/* Ticks from start to end of the down-counter (one wrap at most). */
static uint32_t ticks_between(uint32_t start, uint32_t end)
{
    return (start - end) & SYST_MASK;
}

/* 2 * iterations instructions: subs and bne per iteration. */
static uint32_t __attribute__((noinline)) loop_ticks(uint32_t iterations)
{
    const uint32_t start = SYST_CVR;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(iterations) : : "cc");
    return ticks_between(start, SYST_CVR);
}

static void __attribute__((constructor)) start_counter(void)
{
    uint32_t start;
    SYST_RVR = SYST_MASK;
    SYST_CVR = 0u;
    SYST_CSR = SYST_CSR_ENABLE_PROCESSOR_CLOCK;
    start = SYST_CVR;
    overhead_ticks = ticks_between(start, SYST_CVR);
    calibration_ticks = loop_ticks(LOOP_ITERATIONS_LONG) - loop_ticks(LOOP_ITERATIONS_SHORT);
}

void __wrap_ladder_step(ladder_state_t *s, const ladder_inputs_t *inputs, ladder_outputs_t *out)
{
    const uint32_t start = SYST_CVR;
    uint32_t ticks;
    __real_ladder_step(s, inputs, out);
    ticks = ticks_between(start, SYST_CVR);
    total_ticks += ticks;
    if (ticks < min_ticks) {
        min_ticks = ticks;
    }
    if (ticks > max_ticks) {
        max_ticks = ticks;
        max_cycle = cycles;
    }
    ++cycles;
}

/* When the harness returns (exit runs the destructors). */
static void __attribute__((destructor)) report_counts(void)
{
    printf("# m4_ticks calibration_instructions=%" PRIu32 " calibration_ticks=%" PRIu32
           " overhead_ticks=%" PRIu32 " cycles=%" PRIu32 " total_ticks=%" PRIu64 " min_ticks=%" PRIu32
           " max_ticks=%" PRIu32 " max_cycle=%" PRIu32 "\n",
           UINT32_C(2) * (LOOP_ITERATIONS_LONG - LOOP_ITERATIONS_SHORT), calibration_ticks, overhead_ticks, cycles,
           total_ticks, cycles > 0u ? min_ticks : 0u, max_ticks, max_cycle);
    fflush(stdout);
}
