/* internal_mset.h — acquire/'s private cache of decoded dark frames (hdr.c), made by the
 * manifest reader (mset.c). A set's few dark files are read once, not once per bracket:
 * the sensor-sized EXR darks were most of the cost of merging thousands of small windows. */
#ifndef CLS_INTERNAL_MSET_H
#define CLS_INTERNAL_MSET_H
#include "cls_acquire.h"

struct cls_dark_cache *cls_dark_cache_new(void); /* NULL when out of memory (no cache then) */
void cls_dark_cache_free(struct cls_dark_cache *c);

#endif
