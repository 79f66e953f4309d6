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

/* 16 float ulps.  Measured: the whole C and Blender suites (planes at every
 * tilt, the fixtures at 1e-3 and 1e4 scale and 1e6 m from the origin, shared
 * edges, coplanar duplicates) pass with 1 ulp and fail with 0, so this is a
 * 16x margin; the lift is then 1.9e-6 of the face size plus the distance
 * from the scene's centre (0.25 um for the calculator's 60 mm cell in its 1 mm
 * recess: an Acc bias of ~2e-5 near its walls, 8x less than with 128 ulps). */
#define PV_OFFSET_ULPS 16.0

void pv_ray_origin(const double relative_position[3], const double normal[3], double size, float origin[3])
{
    double magnitude = fmax(fabs(relative_position[0]), fmax(fabs(relative_position[1]), fabs(relative_position[2])));
    double lift = PV_OFFSET_ULPS * FLT_EPSILON * (magnitude + size);
    for (int k = 0; k < 3; ++k) origin[k] = (float)(relative_position[k] + lift * normal[k]);
}
