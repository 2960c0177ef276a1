/// vibro scene -> engine parameters: the one mapping from a validated scene's sections onto the
/// parameter structs of the engines (vibro run, the sweep driver and the libvibro API all use
/// it). Depends on the scene and the engines' public headers.
#ifndef VIBRO_SCENE_PARAMS_H
#define VIBRO_SCENE_PARAMS_H

#include "vibro/cg.h"
#include "vibro/dem.h"
#include "vibro/scene.h"
#include "vibro/theory.h"

#ifdef __cplusplus
extern "C" {
#endif

/// The cg engine's parameters of a scene (cg.* keys; the seed from vb_scene_seed).
vb_cg_params vb_scene_cg_params(const vb_scene *sc);
/// The DEM engine's parameters of a scene (dem.* keys, run.threads; the seed from vb_scene_seed).
vb_dem_params vb_scene_dem_params(const vb_scene *sc);
/// The kinetic theory's parameters of a scene's theory section (tolerances keep their defaults).
vb_theory_params vb_scene_theory_params(const vb_scene_theory *t);

#ifdef __cplusplus
}
#endif
#endif
