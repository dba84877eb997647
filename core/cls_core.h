/* cls_core.h — the core module of libcls: status and context, geometry, rays, the
 * two-plane light field (canned light source), its .cls.exr file format, far-field
 * tables and the camera model. An umbrella over the topic headers:
 *   cls_ctx.h        status, context, limits, size arithmetic
 *   cls_io.h         output and input files, paths inside files, JSON keys, memory hint
 *   cls_geom.h       vectors, boxes, rays and ray streams, emitters, frames, quantities,
 *                    random streams
 *   cls_lightfield.h the light field and its .cls.exr file
 *   cls_farfield.h   far-field intensity tables
 *   cls_camera.h     the camera and goniometer rig
 *   cls_exr.h        OpenEXR float images and the ZIP encoder guard
 *   cls_reduce.h     combining the sums of one computation spread over processes (MPI)
 *
 * Conventions (docs/ARCHITECTURE.md §9): every fallible function returns cls_status and keeps the
 * message in a cls_ctx; out-parameters come first; whatever a caller receives through
 * `**out` it owns and frees with the matching _free, which accepts NULL. The library never
 * prints and never exits. Lengths are metres; the lamp frame has +z on the main emission
 * axis; photometric angles are type C: gamma from +z, C from +x counter-clockwise seen
 * from above the luminaire (the -z side), so C90 is along -y (LM-63, EULUMDAT). */
#ifndef CLS_CORE_H
#define CLS_CORE_H

#include "cls_ctx.h"
#include "cls_io.h"
#include "cls_geom.h"
#include "cls_lightfield.h"
#include "cls_farfield.h"
#include "cls_camera.h"
#include "cls_exr.h"
#include "cls_reduce.h"

#include <math.h>
#include <stdio.h>

#endif
