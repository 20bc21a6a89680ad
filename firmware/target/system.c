/* SystemInit for the startup code (startup_ARMCM7.S calls it before the C library starts):
 * enable the FPU, since the code is built with -mfloat-abi=hard and the C library's start-up
 * may already touch the floating-point registers. CPACR bits 20-23: full access to CP10/CP11. */
#include <stdint.h>

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void SystemInit(void);

void SystemInit(void)
{
    CPACR |= 0xFu << 20;
    __asm volatile("dsb\n\tisb" ::: "memory");
}
