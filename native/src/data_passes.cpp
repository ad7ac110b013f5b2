#include "data_passes.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

#include "surface_bsdf.h"

namespace appm {

namespace {

// A path that has looked through this many transparent surfaces stops.
constexpr int kMaxTransparentSurfaces = 64;
// Cycles' Depth of a pixel that meets no surface.
constexpr float kNoSurfaceDepth = 1e10f;

// A pixel's Cryptomatte ids and their summed weights, one list per layer (few ids per pixel).
struct CryptomatteTally {
    std::vector<std::pair<float, float>> ids[kCryptomatteLayers];
    void clear() {  // keeps the storage: one tally serves a whole row block
        for (auto& layer : ids) layer.clear();
    }
    void add(int layer, float id, float weight) {
        for (auto& entry : ids[layer])
            if (std::memcmp(&entry.first, &id, sizeof id) == 0) {  // the same hash, bit for bit
                entry.second += weight;
                return;
            }
        ids[layer].emplace_back(id, weight);
    }
};

struct PathData {
    float depth = kNoSurfaceDepth;
    Vec3 position{0, 0, 0}, normal{0, 0, 0}, emission{0, 0, 0}, environment{0, 0, 0};
    float object_index = 0, material_index = 0;
    float mist_cover = 0;  // the sum of (1 - mist) over the surfaces, times the share of the path each takes
};

// The lobes of a material that are Transparent BSDFs: glass of IOR 1 that does not bend.
uint32_t transparent_lobes(const Material& m) {
    uint32_t mask = 0;
    for (int k = 0; k < m.lobe_count; ++k) {
        const Lobe& lobe = m.lobes[k];
        if (lobe.kind == LobeKind::Glass && lobe.ior == 1.0f && lobe.delta()) mask |= 1u << k;
    }
    return mask;
}

// What a surface lets through, per channel: a cutout's holes and its Transparent lobes.
Vec3 transparency_at(const Scene& scene, const RayHit& hit, const SurfacePoint& sp) {
    const float opacity = scene.opacity(hit);
    const Material& m = *sp.material;
    const uint32_t transparent = transparent_lobes(m);
    Vec3 through_lobes{0, 0, 0};
    for (int k = 0; k < m.lobe_count; ++k)
        if (transparent & (1u << k)) through_lobes += lobe_weight(m.lobes[k], sp) * lobe_color(m.lobes[k], sp);
    return Vec3{1 - opacity, 1 - opacity, 1 - opacity} + through_lobes * opacity;
}

// The probability that Cycles' camera ray scatters at a surface that lets
// `through` pass: Cycles picks a closure by its sample weight, the Transparent
// BSDF's its weight (a cutout's holes are one, of weight 1 - opacity), the
// others' their albedo, which the lobes' albedo estimates stand for. (Only a
// surface below the Alpha Threshold asks: the BSDF costs.)
float scatter_probability(const Scene& scene, const RayHit& hit, const SurfacePoint& sp, Vec3 direction,
                          Vec3 through) {
    const Material& m = *sp.material;
    if (m.lobe_count == 0) return 0.0f;
    const uint32_t others_mask = m.all_lobes() & ~transparent_lobes(m);
    const float others = scene.opacity(hit) *
                         average(SurfaceBsdf(m, sp, -direction, Transport::Radiance).albedo(others_mask));
    const float total = others + average(through);
    return total > 0 ? others / total : 1.0f;
}

float mist_of(const MistSettings& mist, float distance) {
    const float inverse_depth = mist.depth > 0 ? 1.0f / mist.depth : 0.0f;
    const float linear = std::clamp((distance - mist.start) * inverse_depth, 0.0f, 1.0f);
    return mist.falloff == 1.0f ? linear : std::pow(linear, mist.falloff);
}

PathData trace_data(const PassInput& in, const DataPassRequest& request, int fx, int fy, uint64_t sample,
                    CryptomatteTally& tally) {
    const Scene& scene = in.scene;
    PixelRay ray = pixel_ray(in, fx, fy, sample);
    SampleStream& samples = ray.samples;
    Vec3 origin = ray.origin;
    const Vec3 direction = ray.direction;
    float t_far = ray.t_far;
    // Transparency is read at each surface, so the ray sees cutouts solid.
    const RayKind kind = static_cast<RayKind>(kCameraRay | kSolidRay);
    Vec3 throughput{1, 1, 1};
    // Depth, Position, the indices and Normal follow the one path Cycles' camera ray takes: at a surface
    // less opaque than the threshold it goes on through when Cycles picks the Transparent closure, and
    // otherwise scatters there, which ends the camera ray: that surface keeps Depth and the indices, and
    // Normal gets nothing from this path. The first surface at least as opaque as the threshold writes
    // them all.
    bool data_done = false;
    PathData d;
    for (int met = 0; met < kMaxTransparentSurfaces; ++met) {
        const RayHit hit = scene.intersect(origin, direction, t_far, kind);
        if (!hit.hit()) {
            if (scene.world_camera_visible()) d.environment += throughput * scene.world_radiance(direction);
            if (!data_done) d.depth = kNoSurfaceDepth, d.position = {0, 0, 0}, d.object_index = d.material_index = 0;
            break;
        }
        // A holdout ends the camera ray before any pass is written, as in Cycles.
        if (scene.held_out(hit, kCameraRay)) break;
        const SurfacePoint sp = scene.surface_point(hit, direction, true);  // the camera's own ray, through cutouts
        const Vec3 through = transparency_at(scene, hit, sp);
        const Vec3 opaque = Vec3{1, 1, 1} - through;
        // (An emitter is never a cutout: the scene refuses it; its closure sum scales the emission.)
        if (scene.triangle_emitter(hit.triangle) >= 0) d.emission += throughput * sp.emission;
        const float share = average(throughput * opaque);  // of this path's weight, taken here
        d.mist_cover += (1 - mist_of(request.mist_settings, in.camera.mist_distance(sp.position))) * share;
        for (int layer = 0; layer < kCryptomatteLayers; ++layer)
            if (request.cryptomatte[layer] && share > 0)
                tally.add(layer, scene.cryptomatte_id(hit.triangle, static_cast<CryptomatteLayer>(layer)), share);
        if (!data_done) {
            d.depth = in.camera.view_depth(sp.position);
            d.position = sp.position;
            d.object_index = static_cast<float>(scene.object_pass_index(hit.triangle));
            d.material_index = static_cast<float>(scene.material_pass_index(hit.triangle));
            if (average(opaque) >= request.alpha_threshold) {
                d.normal = sp.shading_normal;
                data_done = true;
            } else if (samples.next1() < scatter_probability(scene, hit, sp, direction, through)) {
                data_done = true;  // scattered here
            }
        }
        throughput *= through;
        if (max_component(throughput) < 1e-4f) break;
        const float offset = scene.ray_offset(sp.position);
        origin = sp.position - sp.facing_normal * offset;  // on the far side, the same direction
        t_far = t_far - hit.distance;
    }
    return d;
}

void put(float* out, size_t pixel, int channels, Vec3 v) {
    if (!out) return;
    out[pixel * channels] = v.x;
    if (channels == 3) out[pixel * 3 + 1] = v.y, out[pixel * 3 + 2] = v.z;
}

}  // namespace

void trace_data_pass_rows(const PassInput& in, const DataPassRequest& request, int row_begin, int row_end) {
    const int width = in.camera.width(), height = in.camera.height();
    // Depth, Position and the indices are the first path's: alone, they need no other.
    const bool means = request.normal || request.mist || request.emission || request.environment ||
                       request.cryptomatte[0] || request.cryptomatte[1] || request.cryptomatte[2];
    const int samples = means ? request.samples : 1;
    const float scale = 1.0f / static_cast<float>(samples);
    CryptomatteTally tally;
    for (int row = row_begin; row < row_end; ++row) {
        for (int column = 0; column < width; ++column) {
            const int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            PathData first, sum;
            tally.clear();
            for (int s = 0; s < samples; ++s) {
                const PathData one = trace_data(in, request, fx, fy, static_cast<uint64_t>(s), tally);
                if (s == 0) first = one;
                sum.normal += one.normal;
                sum.emission += one.emission;
                sum.environment += one.environment;
                sum.mist_cover += one.mist_cover;
            }
            const size_t pixel = output_row(row, height, request.bottom_up) * width + column;
            put(request.depth, pixel, 1, {first.depth, 0, 0});
            put(request.position, pixel, 3, first.position);
            put(request.object_index, pixel, 1, {first.object_index, 0, 0});
            put(request.material_index, pixel, 1, {first.material_index, 0, 0});
            put(request.normal, pixel, 3, sum.normal * scale);
            put(request.mist, pixel, 1, {1 - sum.mist_cover * scale, 0, 0});
            put(request.emission, pixel, 3, sum.emission * scale);
            put(request.environment, pixel, 3, sum.environment * scale);
            for (int layer = 0; layer < kCryptomatteLayers; ++layer) {
                if (!request.cryptomatte[layer]) continue;
                auto& ids = tally.ids[layer];
                std::sort(ids.begin(), ids.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
                const int levels = request.cryptomatte_levels;
                float* out = request.cryptomatte[layer] + pixel * 2 * levels;
                for (int k = 0; k < levels; ++k) {
                    const bool kept = k < static_cast<int>(ids.size());
                    out[2 * k] = kept ? ids[k].first : 0.0f;
                    out[2 * k + 1] = kept ? ids[k].second * scale : 0.0f;
                }
            }
        }
    }
}

}  // namespace appm
