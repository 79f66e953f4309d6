/* scene.h - internal view of a committed scene, for the job. */
#ifndef PVACC_SCENE_H
#define PVACC_SCENE_H

#include "context.h"
#include "occluder_bounds.h"

/* The Embree scene holds coordinates relative to center (in float); the
 * re-centring itself is done in double. */
RTCScene pv_scene_embree(const pvacc_scene *scene);
void pv_scene_frame(const pvacc_scene *scene, double center[3], double *half_extent);
int pv_scene_is_committed(const pvacc_scene *scene);
/* Where occluders can be; NULL when turned off (pvacc_scene_set_occluder_bounds). */
const pv_occluder_bounds *pv_scene_bounds(const pvacc_scene *scene);

#endif
