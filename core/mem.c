/* mem.c — a hint for the large grids, and the memory a process may fill (docs/ARCHITECTURE.md §9, Conventions). */
#define _DEFAULT_SOURCE /* madvise, MADV_HUGEPAGE, _SC_PHYS_PAGES */
#include "cls_core.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <unistd.h>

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

uint64_t cls_mem_physical(void) {
    long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);
    uint64_t m = pages > 0 && size > 0 ? (uint64_t)pages * (uint64_t)size : 0;
    FILE *f = fopen("/sys/fs/cgroup/memory.max", "r"); /* "max" or a byte count */
    if (f) {
        char line[64];
        if (fgets(line, sizeof line, f)) {
            char *end;
            unsigned long long v = strtoull(line, &end, 10);
            if (end != line && v > 0 && (m == 0 || v < m)) m = v;
        }
        fclose(f);
    }
    return m;
}
