#include "camera_pass.h"

#include <cmath>

#include "direct_light.h"
#include "surface_bsdf.h"

namespace appm {

float follow_to_gather_point(const PassInput& in, PathStart start, SampleStream& samples, VisiblePoint& vp,
                             uint64_t& rays) {
    const Scene& scene = in.scene;
    const bool transparent = in.settings.transparent_background;
    const float gather_alpha = gather_alpha_of(in.settings);
    const int max_bounces = in.settings.max_bounces;
    const bool direct_sampled = samples_direct_light(in.methods);
    const bool count_light = start.from_camera;
    Vec3 origin = start.origin, direction = start.direction, throughput = start.throughput;
    float t_far = start.t_far, path_length = start.path_length;
    RayKind kind = start.kind;
    // Alpha: with a transparent film the passes whose camera ray hit geometry, otherwise every pass;
    // never a holdout's.
    if (start.from_camera && !transparent) vp.covered = true;
    // After a smooth lobe was sampled, the emitters the ray meets were
    // already counted by that vertex's direct light (its light and
    // BSDF samples): the continuation carries only what they reflect.
    bool emission_counted = false;
    auto emitter_weight = [&](int, float) { return emission_counted ? 0.0f : 1.0f; };
    for (int bounce = 0; bounce <= max_bounces; ++bounce) {
        RayHit hit = scene.intersect(origin, direction, t_far, kind);
        ++rays;
        if (scene.held_out(hit, kind)) {
            vp.covered = false;  // black, alpha 0
            break;
        }
        // Lights show in mirrors and glass (Blender: visible to glossy
        // and transmission rays, not to camera rays); the world shows
        // unless the film is transparent or the world hidden from camera
        // rays (the camera's own ray only: mirrors and glass still show it).
        // Straight through a Transparent BSDF the ray is still the camera's,
        // as in Cycles, and where it ends makes the pixel's alpha.
        const bool camera_ray = kind == kCameraRay && start.from_camera;
        SurfacePoint sp;
        if (hit.hit()) sp = scene.surface_point(hit, direction, camera_ray);
        const bool world_seen = !camera_ray || (!transparent && scene.world_camera_visible());
        if (count_light)
            vp.emission += throughput * emission_along_ray(scene, origin, direction, hit, sp.emission, !camera_ray,
                                                           world_seen, emitter_weight);
        if (!hit.hit()) {
            if (camera_ray && transparent) vp.covered = false;
            break;
        }
        if (camera_ray) vp.covered = true;
        path_length += hit.distance;
        const Material& m = *sp.material;
        const Vec3 wo = -direction;
        if (m.is_plain_diffuse()) {
            // The most common surface: it gathers, with its constant BSDF folded in.
            Vec3 albedo = plain_diffuse_albedo(m, sp);
            if (!is_black(albedo)) {
                vp.valid = true;
                vp.position = sp.position;
                vp.normal = sp.facing_normal;
                vp.shading_normal = sp.shading_normal;
                vp.mapped_normal = sp.mapped_normal;
                vp.outgoing = wo;
                vp.weight = throughput * albedo * (1.0f / kPi);
            }
            break;
        }
        SurfaceBsdf bsdf(m, sp, wo, Transport::Radiance);
        // Split the BSDF: the lobes gathered here, taken with their
        // probability, and the ones continued through otherwise.
        const uint32_t gathered = bsdf.gather_lobes(gather_alpha);
        const uint32_t continued = m.all_lobes() & ~gathered;
        const float p_gather = bsdf.probability(gathered);
        const float p_continue = bsdf.probability(continued);
        const float u = samples.next1();
        // The direct light of both parts is taken here whichever
        // branch the path takes, so that the choice adds no noise to
        // it: the continued lobes' (a light and a BSDF sample, by MIS;
        // the light sample is the only way to hard point lights,
        // spots and suns) and, with sampled direct light, the gathered
        // lobes' when the material is split between the branches
        // (otherwise the direct-light step takes it at the visible point).
        // A final-gather path leaves the continued lobes' light to the
        // caustic photons (final_gather.h).
        const bool smooth = bsdf.has_smooth_lobe(continued);
        if (count_light && p_continue > 0 && smooth && scene.has_light())
            vp.emission += throughput * reflected_direct_light(scene, bsdf, continued, sp.position,
                                                               sp.facing_normal, sp.shading_normal, samples, rays);
        const bool split = p_gather > 0 && p_continue > 0;
        if (split && direct_sampled && scene.has_light())
            vp.emission += throughput * reflected_direct_light(scene, bsdf, gathered, sp.position, sp.facing_normal,
                                                               sp.shading_normal, samples, rays);
        if (u < p_gather) {
            vp.valid = true;
            vp.position = sp.position;
            vp.normal = sp.facing_normal;
            vp.shading_normal = sp.shading_normal;
            vp.mapped_normal = sp.mapped_normal;
            vp.outgoing = wo;
            vp.color = sp.color;
            vp.mix = sp.mix;
            vp.roughness = sp.roughness;
            vp.direct_done = split && direct_sampled;
            vp.weight = throughput * (1.0f / p_gather);
            if (bsdf.lambert_only(gathered)) {
                // A constant BSDF (layering depends on the view only): fold it in.
                vp.weight *= bsdf.evaluate(sp.shading_normal, gathered).f;
            } else {
                vp.material = &m;
                vp.lobes = gathered;
            }
            break;
        }
        if (!(p_continue > 0)) break;  // nothing reflects (a pure emitter, or black)
        BsdfSample bs = bsdf.sample(continued, (u - p_gather) / p_continue, samples.next2());
        if (is_black(bs.weight)) break;
        throughput *= bs.weight * (1.0f / p_continue);
        // A delta direction is found by no light sample: what it meets counts.
        emission_counted = !bs.delta && scene.has_light();
        direction = bs.direction;
        kind = ray_kind_after(bs, kind);
        float offset = scene.ray_offset(sp.position);
        origin = sp.position + sp.facing_normal * (bs.transmitted ? -offset : offset);
        t_far = INFINITY;
    }
    return path_length;
}

void trace_camera_rows(const PassInput& in, const std::vector<PixelStatistics>& pixels, VisiblePoint* points,
                       const RowBlock& block, uint64_t& rays) {
    for (int row = block.row_begin; row < block.row_end; ++row) {
        for (int column = 0; column < block.width; ++column) {
            const size_t index = block.pixel(row, column);
            VisiblePoint& vp = points[block.local(row, column)];
            vp = VisiblePoint{};
            if (pixels[index].stopped) continue;  // its tile is done (Settings::tile_stop_threshold): no point
            int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            // (The sequence's first point is also its light sample: estimate_direct_light_rows.)
            PixelRay ray = pixel_ray(in, fx, fy, in.pass_index);
            PathStart start{ray.origin, ray.direction, ray.t_far, Vec3{1, 1, 1}, ray.t_near, true, kCameraRay};
            const float path_length = follow_to_gather_point(in, start, ray.samples, vp, rays);
            if (vp.valid) {
                // The pixel's radius, or at its first visible point the automatic one from the footprint.
                const double current = pixels[index].radius2;
                const double r = in.settings.initial_radius > 0
                                     ? in.settings.initial_radius
                                     : in.settings.initial_radius_pixels * in.camera.pixel_footprint(path_length);
                // (Rounded to float as the pixel keeps it, so that every sweep of the pass gathers alike.)
                vp.radius2 = current > 0 ? current : static_cast<float>(r * r);
            }
        }
    }
}

}  // namespace appm
