/* fuzz_ies.c — the IES LM-63 reader (photometry/ies.c). A TILT=<file> line names a file of
 * the harness's folder, or is refused as outside it. */
#include "fuzz_farfield.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    return fuzz_farfield(cls_ies_read, "input.ies", data, size);
}
