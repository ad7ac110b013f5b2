#include "embree_scene.h"

#include <embree3/rtcore.h>

#include <cstring>
#include <stdexcept>
#include <string>

namespace appm {

namespace {

uint64_t mix64(uint64_t z) {  // splitmix64's finaliser
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// A number in [0, 1) that depends on the ray (its origin and direction bits)
// and the triangle alone: the same for every call with that ray and triangle.
float hit_random(RTCRayN* ray, RTCHitN* hit, unsigned N, unsigned i) {
    const float values[6] = {RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i), RTCRayN_org_z(ray, N, i),
                             RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i), RTCRayN_dir_z(ray, N, i)};
    uint64_t h = mix64(RTCHitN_primID(hit, N, i) + 0x9e3779b97f4a7c15ull);
    for (float v : values) {
        uint32_t bits;
        std::memcpy(&bits, &v, 4);
        h = mix64(h ^ bits);
    }
    return static_cast<float>(h >> 40) * 0x1.0p-24f;
}

// Embree's filter for both query kinds: a hit that the ray passes is rejected
// (valid 0), and traversal goes on to the hits behind it. The ray's kind
// travels in its mask.
void filter_hits(const RTCFilterFunctionNArguments* args) {
    const auto* filter = static_cast<const HitFilter*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] == 0) continue;
        const uint32_t triangle = RTCHitN_primID(args->hit, args->N, i);
        if ((filter->kinds(triangle) & RTCRayN_mask(args->ray, args->N, i)) == 0) {
            args->valid[i] = 0;
            continue;
        }
        if (RTCRayN_mask(args->ray, args->N, i) & kSolidRay) continue;
        const float stops = filter->opacity(triangle, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i));
        if (stops >= 1.0f) continue;
        if (hit_random(args->ray, args->hit, args->N, i) >= stops) args->valid[i] = 0;
    }
}

}  // namespace

EmbreeScene::EmbreeScene(const float* positions, size_t vertex_count, const uint32_t* triangles,
                         size_t triangle_count, const HitFilter* filter) {
    device_ = rtcNewDevice(nullptr);
    if (!device_) throw std::runtime_error("Embree: could not create a device");
    if (filter && !rtcGetDeviceProperty(device_, RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED)) {
        rtcReleaseDevice(device_);
        throw std::runtime_error("Embree was built without filter functions: alpha cutouts and object "
                                 "visibility cannot render");
    }
    scene_ = rtcNewScene(device_);
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
    if (triangle_count > 0) {
        RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
        auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
            geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertex_count));
        std::memcpy(vertices, positions, vertex_count * 3 * sizeof(float));
        auto* indices = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
            geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), triangle_count));
        std::memcpy(indices, triangles, triangle_count * 3 * sizeof(uint32_t));
        // Every ray kind may hit it (Embree 4's default geometry mask would be 1: a port must keep this).
        rtcSetGeometryMask(geometry, 0xffffffffu);
        if (filter) {
            rtcSetGeometryUserData(geometry, const_cast<HitFilter*>(filter));
            rtcSetGeometryIntersectFilterFunction(geometry, filter_hits);
            rtcSetGeometryOccludedFilterFunction(geometry, filter_hits);
        }
        rtcCommitGeometry(geometry);
        rtcAttachGeometry(scene_, geometry);
        rtcReleaseGeometry(geometry);
    }
    rtcCommitScene(scene_);
    // Errors here mean bad buffers or no memory: nothing can render after them.
    RTCError error = rtcGetDeviceError(device_);
    if (error != RTC_ERROR_NONE)
        throw std::runtime_error("Embree could not build the scene (error " +
                                 std::to_string(static_cast<int>(error)) + ")");
}

EmbreeScene::~EmbreeScene() {
    if (scene_) rtcReleaseScene(scene_);
    if (device_) rtcReleaseDevice(device_);
}

RayHit EmbreeScene::intersect(Vec3 origin, Vec3 direction, float t_near, float t_far, RayKind kind) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit query;
    query.ray.org_x = origin.x;
    query.ray.org_y = origin.y;
    query.ray.org_z = origin.z;
    query.ray.dir_x = direction.x;
    query.ray.dir_y = direction.y;
    query.ray.dir_z = direction.z;
    query.ray.tnear = t_near;
    query.ray.tfar = t_far;
    query.ray.time = 0.0f;
    query.ray.mask = kind;
    query.ray.id = 0;
    query.ray.flags = 0;
    query.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    query.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene_, &context, &query);
    RayHit result;
    if (query.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
        result.distance = query.ray.tfar;
        result.triangle = query.hit.primID;
        result.u = query.hit.u;
        result.v = query.hit.v;
    }
    return result;
}

bool EmbreeScene::occluded(Vec3 origin, Vec3 direction, float t_near, float t_far, RayKind kind) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray;
    ray.org_x = origin.x;
    ray.org_y = origin.y;
    ray.org_z = origin.z;
    ray.dir_x = direction.x;
    ray.dir_y = direction.y;
    ray.dir_z = direction.z;
    ray.tnear = t_near;
    ray.tfar = t_far;
    ray.time = 0.0f;
    ray.mask = kind;
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(scene_, &context, &ray);
    return ray.tfar < 0.0f;  // Embree sets tfar to -inf on a hit
}

}  // namespace appm
