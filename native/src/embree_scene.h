// The only part of the engine that talks to Embree: build a triangle BVH,
// trace closest-hit rays and shadow (occlusion) rays. An Embree 4 port changes this file alone.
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

class EmbreeScene {
public:
    // positions: (vertex_count, 3); triangles: (triangle_count, 3). Copied.
    EmbreeScene(const float* positions, size_t vertex_count, const uint32_t* triangles,
                size_t triangle_count);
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
