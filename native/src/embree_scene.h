// The only part of the engine that talks to Embree: build a triangle BVH,
// trace closest-hit rays and shadow (occlusion) rays, letting rays through
// alpha cutouts. An Embree 4 port changes this file alone.
#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>

#include "vec3.h"

struct RTCDeviceTy;
struct RTCSceneTy;

namespace appm {

struct RayHit {
    float distance = std::numeric_limits<float>::infinity();
    uint32_t triangle = 0;  // index into the scene's (kept) triangles
    float u = 0, v = 0;     // barycentric coordinates of vertices 1 and 2
    bool hit() const { return distance < std::numeric_limits<float>::infinity(); }
};

// Surfaces a ray passes through at random (alpha cutouts: Blender's
// Principled Alpha, a Mix with a Transparent BSDF): a hit on `triangle` at
// barycentric coordinates (u, v) stops a ray with probability opacity().
class SurfaceOpacity {
public:
    virtual ~SurfaceOpacity() = default;
    virtual float opacity(uint32_t triangle, float u, float v) const = 0;
};

class EmbreeScene {
public:
    // positions: (vertex_count, 3); triangles: (triangle_count, 3). Copied.
    // `opacity` (kept, not copied; null: every surface opaque) makes every
    // query, camera ray, photon and shadow ray alike, pass a hit with
    // probability 1 - opacity. The choice is a hash of the ray and the
    // triangle: the same ray always passes the same hits (deterministic for
    // a seed, whatever the threads), and rays of other passes or pixels choose anew.
    EmbreeScene(const float* positions, size_t vertex_count, const uint32_t* triangles,
                size_t triangle_count, const SurfaceOpacity* opacity = nullptr);
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    // Closest hit along origin + t * direction for t in [t_near, t_far].
    RayHit intersect(Vec3 origin, Vec3 direction, float t_near, float t_far) const;
    // Whether any triangle lies along origin + t * direction for t in [t_near, t_far]
    // (any hit, not the closest: cheaper than intersect()).
    bool occluded(Vec3 origin, Vec3 direction, float t_near, float t_far) const;

private:
    RTCDeviceTy* device_ = nullptr;
    RTCSceneTy* scene_ = nullptr;
};

}  // namespace appm
