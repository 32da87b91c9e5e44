/* Bare-metal driver for counting the C controller's instructions on a Cortex-M4 under QEMU
 * (bench/bench_ftadrc_c.py): the recorded samples (samples.h, made by the bench) through
 * ftadrc_sample, one call of mark() before each sample and after the last, so that the
 * instruction trace can be cut per sample. Exits through semihosting.
 */
#include "ftadrc.h"
#include "samples.h"          /* N_SAMPLES, static const float/double samples[N][10] */

extern unsigned long __bss_start, __bss_end, __stack_top;
void reset(void);
int main(void);

__attribute__((section(".vectors"), used))
static void (*const vectors[2])(void) = {(void (*)(void))&__stack_top, reset};

__attribute__((noinline)) void mark(int algorithm, long k)
{
    __asm__ volatile("" : : "r"(algorithm), "r"(k) : "memory");
}

static void semihost_exit(void)
{
    register int r0 __asm__("r0") = 0x18;          /* SYS_EXIT */
    register int r1 __asm__("r1") = 0x20026;       /* ADP_Stopped_ApplicationExit */
    __asm__ volatile("bkpt 0xab" : : "r"(r0), "r"(r1) : "memory");
}

void reset(void)
{
    unsigned long *p;
    for (p = &__bss_start; p < &__bss_end; p++)
        *p = 0;
#if defined(__ARM_FP)
    *(volatile unsigned long *)0xE000ED88 |= 0xFUL << 20;    /* CPACR: enable CP10, CP11 */
    __asm__ volatile("dsb\n isb");
#endif
    main();
    semihost_exit();
    for (;;) {
    }
}

static ftadrc_controller c;
static ftadrc_outputs out;
volatile ftadrc_real sink;

int main(void)
{
    ftadrc_params p;
    int a;
    long k;
    for (a = 0; a < 2; a++) {
        ftadrc_default_params(&p);
        p.algorithm = a;
        ftadrc_init(&c, &p);
        for (k = 0; k < N_SAMPLES; k++) {
            mark(a, k);
            ftadrc_sample(&c, samples[k], samples[k] + 3, samples[k] + 6, samples[k][9], &out);
        }
        mark(a, k);
        sink = out.duty[0];
    }
    return 0;
}
