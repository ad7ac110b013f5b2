// Sampling a point of an emitter as seen from a receiver, for direct light at
// the visible points: the incident direction, the distance for the shadow
// ray, and an unbiased estimate of the irradiance that emitter brings.
// Conventions of shared/BLENDER-CONVENTIONS.md, as in lights.cpp.
#pragma once
#include "lights.h"
#include "sampler.h"
#include "vec3.h"

namespace appm {

struct LightSample {
    Vec3 direction;        // unit, from the receiver towards the light
    float distance = 0;    // to the sampled point; infinite for sun and world
    Vec3 irradiance;       // Li * cos_receiver / pdf(direction): its mean is the emitter's irradiance
    float pdf = 0;         // solid-angle density of direction; 0 for a point or a sun without angle
    bool valid() const { return !is_black(irradiance); }
};

// `point` is the receiver, `normal` its unit shading normal on the side the
// light must arrive from. Uses one 2D sample. Shapes sampled: a disk facing the
// receiver (point and spot lights with soft falloff), the cone of a sphere, the
// area light's rectangle or ellipse and the triangle by area, the sun's cone of
// directions (its angle), the uniform world by the cosine about the normal, a
// world with an Environment Texture by its map (environment_map.h).
LightSample sample_light(const Emitter& emitter, Vec3 point, Vec3 normal, Sample2 s);

// The solid-angle density with which sample_light(emitter, point, normal, .)
// picks `direction`, for a ray that meets the emitter at `distance` (infinite
// for the world). 0 where sample_light cannot produce it, and for the lights
// that no ray can hit (found_by_bsdf_sampling is false): delta lights, spots
// and suns are sampled by lights alone.
float light_pdf(const Emitter& emitter, Vec3 point, Vec3 normal, Vec3 direction, float distance);

// Direction uniform in the cone of half angle t about axis, given 1 - cos t
// (not cos t: for the small cones of suns and distant spheres, cos t rounds
// to within a few ulp of 1). pdf = 1 / (2 pi (1 - cos t)).
Vec3 sample_uniform_cone(Vec3 axis, float one_minus_cos_max, Sample2 s);

}  // namespace appm
