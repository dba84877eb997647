/* mem.c — a hint for the large grids (docs/ARCHITECTURE.md §9, Conventions). */
#define _DEFAULT_SOURCE /* madvise, MADV_HUGEPAGE */
#include "cls_core.h"

#include <stdint.h>
#include <sys/mman.h>

void cls_mem_hint_huge(void *p, size_t bytes) {
#ifdef MADV_HUGEPAGE
    const uintptr_t huge = (uintptr_t)2 << 20;
    if (!p || bytes < 2 * huge) return;
    uintptr_t a = ((uintptr_t)p + huge - 1) & ~(huge - 1);
    uintptr_t e = ((uintptr_t)p + bytes) & ~(huge - 1);
    if (e > a) (void)madvise((void *)a, e - a, MADV_HUGEPAGE); /* a hint: failure changes nothing */
#else
    (void)p;
    (void)bytes;
#endif
}
