/* fuzz_ldt.c — the EULUMDAT reader (photometry/ldt.c). */
#include "fuzz_farfield.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    return fuzz_farfield(cls_ldt_read, "input.ldt", data, size);
}
