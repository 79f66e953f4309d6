/* embree_compat.h - the few places where Embree 3 and Embree 4 differ.
 * Build with -DPVACC_EMBREE4=1 for Embree 4 (Blender 4.x/5.x ship it). */
#ifndef PVACC_EMBREE_COMPAT_H
#define PVACC_EMBREE_COMPAT_H

#if defined(PVACC_EMBREE4)
#include <embree4/rtcore.h>
/* Embree 4: the query context moved into an optional arguments struct. */
typedef struct RTCOccludedArguments pv_occluded_args;
static inline void pv_occluded_args_init(pv_occluded_args *args) { rtcInitOccludedArguments(args); }
#define PV_OCCLUDED1(scene, args, ray) rtcOccluded1((scene), (ray), (args))
#define PV_OCCLUDED8(valid, scene, args, ray) rtcOccluded8((valid), (scene), (ray), (args))
#else
#include <embree3/rtcore.h>
typedef struct RTCIntersectContext pv_occluded_args;
static inline void pv_occluded_args_init(pv_occluded_args *args) { rtcInitIntersectContext(args); }
#define PV_OCCLUDED1(scene, args, ray) rtcOccluded1((scene), (args), (ray))
#define PV_OCCLUDED8(valid, scene, args, ray) rtcOccluded8((valid), (scene), (args), (ray))
#endif

#endif
