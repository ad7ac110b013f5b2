// The only part of the engine that talks to Embree: build a triangle BVH,
// trace closest-hit rays and shadow (occlusion) rays, letting rays through
// surfaces hidden from their kind and through alpha cutouts. An Embree 4 port
// changes this file alone.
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

// What a ray is for, as Blender's Object > Visibility names them; rays
// after a bounce take the kind of the lobe they left by.
enum RayKind : uint32_t {
    kCameraRay = 1,
    kDiffuseRay = 2,
    kGlossyRay = 4,
    kTransmissionRay = 8,
    kShadowRay = 16,  // light samples' shadow rays
    kAnyRay = 31,     // hits a surface any kind of ray sees (photons)
    kSolidRay = 32,   // a flag: cutouts stop it whole (their holes are surface too)
    kGeometryRay = kAnyRay | kSolidRay,  // a geometric probe: every surface any ray sees, holes included
};

// Which hits a ray passes (surface_visibility.h): a hit on `triangle` at
// barycentric coordinates (u, v) stops a ray of a kind among kinds(), and
// then with probability opacity() (alpha cutouts), unless the ray is solid.
class HitFilter {
public:
    virtual ~HitFilter() = default;
    virtual uint32_t kinds(uint32_t triangle) const = 0;
    virtual float opacity(uint32_t triangle, float u, float v) const = 0;
};

class EmbreeScene {
public:
    // positions: (vertex_count, 3); triangles: (triangle_count, 3). Copied.
    // `filter` (kept, not copied; null: every ray stops at every surface)
    // makes every query pass the hits its ray's kind does not see, and a hit
    // with probability 1 - opacity. That choice is a hash of the ray and the
    // triangle: the same ray always passes the same hits (deterministic for
    // a seed, whatever the threads), and rays of other passes or pixels choose anew.
    EmbreeScene(const float* positions, size_t vertex_count, const uint32_t* triangles,
                size_t triangle_count, const HitFilter* filter = nullptr);
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    // Closest hit along origin + t * direction for t in [t_near, t_far], for a ray of `kind`.
    RayHit intersect(Vec3 origin, Vec3 direction, float t_near, float t_far, RayKind kind) const;
    // Whether any triangle lies along origin + t * direction for t in [t_near, t_far]
    // for a ray of `kind` (any hit, not the closest: cheaper than intersect()).
    bool occluded(Vec3 origin, Vec3 direction, float t_near, float t_far, RayKind kind) const;

private:
    RTCDeviceTy* device_ = nullptr;
    RTCSceneTy* scene_ = nullptr;
};

}  // namespace appm
