/* ray_origin.c - scale-independent ray origins that never hit their own face.
 *
 * Embree works in float relative to the scene centre.  The face under a point
 * is known to within a few ulps of its coordinates (vertex rounding and the
 * intersection test's own rounding), i.e. about eps * (|p| + face size).
 * Lifting the origin by a fixed multiple of that bound along the normal clears
 * the face whatever the scale of the scene or its distance from the world
 * origin (cf. Waechter & Binder, Ray Tracing Gems, 2019), while staying far
 * below any geometric detail the user could model at that precision. */
#include <float.h>
#include <math.h>

#include "estimator.h"

/* 2^7 float ulps: a margin of ~40x over the worst rounding measured in tests. */
#define PV_OFFSET_ULPS 128.0

void pv_ray_origin(const double relative_position[3], const double normal[3], double size, float origin[3])
{
    double magnitude = fmax(fabs(relative_position[0]), fmax(fabs(relative_position[1]), fabs(relative_position[2])));
    double lift = PV_OFFSET_ULPS * FLT_EPSILON * (magnitude + size);
    for (int k = 0; k < 3; ++k) origin[k] = (float)(relative_position[k] + lift * normal[k]);
}
