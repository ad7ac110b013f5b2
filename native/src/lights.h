// Light sources in Blender's terms, converted by the conventions of
// shared/BLENDER-CONVENTIONS.md into what photons need: total power and an
// emission sampler. Emissive triangles and the world background are emitters
// too, so that photons leave every source in proportion to its power.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "environment_map.h"
#include "sampler.h"
#include "scene_records.h"
#include "vec3.h"

namespace appm {

enum class LightKind : int { Point = 0, Spot = 1, Area = 2, Sun = 3 };
enum class AreaShape : int { Square = 0, Rectangle = 1, Disk = 2, Ellipse = 3 };

// A photon leaving an emitter: where, which way, and its power as if it were
// the only photon emitted (the renderer divides by the number emitted).
struct EmittedPhoton {
    Vec3 origin, direction, power;
    // Soft falloff (Blender's default for point and spot lights with a radius r):
    // the light acts as a disk of radius r facing each receiver, E = I cos / (d^2 + r^2).
    // Photons leave the centre and are weighted by d^2 / (d^2 + r^2) at their
    // first hit; 0 = no such weight.
    float soft_radius2 = 0;
};

struct SceneBounds {
    Vec3 center;
    float radius = 1;  // of a sphere holding every triangle
};

// An emitter in world terms, ready to sample.
struct Emitter {
    enum class Kind { Point, Sphere, Spot, AreaRectangle, AreaEllipse, Sun, Triangle, World } kind;
    Vec3 position;
    Vec3 axis_x, axis_y;  // area half extents; spot frame
    Vec3 axis_z;          // emitting direction (area, spot, sun travel direction)
    Vec3 radiance;        // sphere, area, triangle, world (with a map: its mean), sun with an angle
    // The world's Environment Texture, or none (a uniform world of `radiance`).
    std::shared_ptr<const EnvironmentMap> environment;
    Vec3 intensity;       // point and spot, W/sr
    Vec3 irradiance;      // sun, W/m^2
    float radius = 0;     // sphere and soft-falloff lights; disk of sun and world photons
    bool soft_falloff = false;
    // Blender's Cast Shadow. Off: its light reaches every surface along its
    // rays, as if nothing stood in the way (light samples trace no shadow
    // ray and are not combined with BSDF samples; a photon's first flight
    // passes through the first 64 surfaces it meets, photon_pass.cpp).
    bool casts_shadow = true;
    float cos_half_angle = -1, spot_blend = 0;  // spot cone; sun: cos(angle / 2), 1 without angle
    float area = 0;
    float sun_one_minus_cos = 0;  // sun: 1 - cos(angle / 2), kept apart (cos is 1 - 1e-5 at Blender's default)
    float start_distance = 0;  // sun: its photon disk lies this far behind position (1.01 R)
    Vec3 vertices[3];     // triangle
    Vec3 power;           // total emitted power, W
    // Photons aim at the scene: the sphere holding every triangle, and the
    // power an emitter sends into it (what photons carry; 0: it sees nothing).
    Vec3 aim_center;
    float aim_radius = 0;
    Vec3 aimed_power;
};

// Spot mask: smoothstep((cos t - cos(size/2)) / ((1 - cos(size/2)) * blend)).
float spot_mask(float cos_theta, float cos_half_angle, float blend);

// A point of an area light (rectangle or ellipse), uniform over its area: shared by the
// photons leaving it and the direct-light samples aimed at it.
Vec3 sample_area_light_point(const Emitter& area_light, Sample2 s);

Emitter make_light_emitter(const LightRecord& light, const SceneBounds& bounds);
Emitter make_triangle_emitter(Vec3 a, Vec3 b, Vec3 c, Vec3 radiance);
// A uniform world of `radiance`, or with `environment` that map (radiance is then its mean).
Emitter make_world_emitter(Vec3 radiance, const SceneBounds& bounds,
                           std::shared_ptr<const EnvironmentMap> environment = nullptr);

// Samples position and direction; uses two 2D samples from the stream. A
// light outside the scene's sphere emits only towards it (point, sphere, spot:
// the cone of directions that can meet it; area lights: that cone from each
// point of the light), with the power of each photon weighted to match, so
// that the flux into the sphere is unchanged; photons that could only miss
// the scene are not traced.
EmittedPhoton emit_photon(const Emitter& emitter, SampleStream& samples);

// The power an emitter sends into its aim sphere (emit_photon's mean photon
// power): in closed form where there is one, else the mean of a fixed set of photons.
Vec3 aimed_photon_power(const Emitter& emitter);

// Whether a camera path that samples a BSDF can hit the emitter (area lights
// and soft point lights by visible_light_radiance, emissive triangles as
// geometry, the world by a miss). The others (hard point lights, spots, suns)
// reach a sharp glossy lobe only through a light sample.
inline bool found_by_bsdf_sampling(const Emitter& e) {
    switch (e.kind) {
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse:
        case Emitter::Kind::Sphere:
        case Emitter::Kind::Triangle:
        case Emitter::Kind::World: return true;
        case Emitter::Kind::Point: return e.soft_falloff;
        default: return false;
    }
}

// Where a ray meets an area or sphere light (or a point light with a radius
// and soft falloff), as mirrors and glass show them: the distance, or -1.
// Lights are not geometry: they cast no shadow, hide nothing behind them
// (a ray goes on through them, as in Cycles) and are invisible to camera
// rays that did not bounce, as in Blender's defaults; point, spot and sun
// lights are infinitely small.
float visible_light_distance(const Emitter& e, Vec3 origin, Vec3 direction);

// Calls visit(index, distance) for every such light among emitters [0, count)
// that the ray meets before t_max.
template <typename Visit>
void for_each_visible_light(const std::vector<Emitter>& emitters, size_t count, Vec3 origin, Vec3 direction,
                            float t_max, Visit&& visit) {
    for (size_t index = 0; index < count; ++index) {
        float t = visible_light_distance(emitters[index], origin, direction);
        if (t > 0 && t < t_max) visit(static_cast<int>(index), t);
    }
}

// Chooses emitters in proportion to the luminance of their power into the scene
// (aimed_power), or of any other weights.
class EmitterDistribution {
public:
    explicit EmitterDistribution(const std::vector<Emitter>& emitters);
    explicit EmitterDistribution(const std::vector<double>& weights);
    bool empty() const { return total_ <= 0; }
    // Index of the chosen emitter and the probability of that choice.
    uint32_t sample(float u, float& probability) const;
    // The probability with which sample() picks emitter i.
    float probability(uint32_t i) const;
    double total_luminance() const { return total_; }

private:
    std::vector<double> cumulative_;
    double total_ = 0;
};

}  // namespace appm
