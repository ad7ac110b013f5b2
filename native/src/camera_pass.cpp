#include "camera_pass.h"

#include <cmath>

#include "direct_light.h"
#include "glossy_bsdf.h"

namespace appm {

void trace_camera_rows(const CameraPassInput& in, const std::vector<PixelStatistics>& pixels,
                       std::vector<VisiblePoint>& points, int row_begin, int row_end, uint64_t& rays) {
    const Scene& scene = in.scene;
    const int width = in.camera.width();
    const uint64_t stream_seed = mix64(in.settings.seed * 2 + 1);
    const bool transparent = in.settings.transparent_background;
    const float gather_alpha = gather_alpha_of(in.settings);
    for (int row = row_begin; row < row_end; ++row) {
        for (int column = 0; column < width; ++column) {
            const size_t index = static_cast<size_t>(row) * width + column;
            VisiblePoint vp;
            int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            // One sequence per pixel, indexed by pass: the jitter is stratified over passes.
            SampleStream samples(stream_seed ^ mix64((static_cast<uint64_t>(fy) << 32) | static_cast<uint32_t>(fx)),
                                 in.pass_index);
            Sample2 jitter = samples.next2();
            Sample2 lens = in.camera.has_depth_of_field() ? samples.next2() : Sample2{0.5f, 0.5f};
            CameraRay ray = in.camera.generate_ray(fx + jitter.u, fy + jitter.v, lens);
            Vec3 origin = ray.origin, direction = ray.direction;
            float t_near = ray.t_near, t_far = ray.t_far;
            Vec3 throughput{1, 1, 1};
            float path_length = 0;
            // After a glossy bounce: the lobe's density of this direction and
            // where it was sampled, to MIS-weight the emitters it meets
            // against the light sample taken there (glossy_pdf 0: no weighting).
            float glossy_pdf = 0;
            Vec3 glossy_from, glossy_normal;
            auto emitter_weight = [&](int emitter, float distance) {
                if (glossy_pdf <= 0 || emitter < 0) return 1.0f;
                return bsdf_hit_weight(scene, emitter, glossy_from, glossy_normal, direction, distance, glossy_pdf);
            };
            for (int bounce = 0; bounce <= in.settings.max_bounces; ++bounce) {
                RayHit hit = scene.intersect(origin + direction * t_near, direction, t_far - t_near);
                ++rays;
                if (bounce > 0) {  // lights show in mirrors and glass (Blender: visible to glossy and transmission)
                    VisibleLight light = nearest_visible_light(scene.emitters(), origin, direction,
                                                               hit.hit() ? hit.distance : INFINITY);
                    if (light.index >= 0)
                        vp.emission += throughput * scene.emitters()[light.index].radiance *
                                       emitter_weight(light.index, light.distance);
                }
                if (!hit.hit()) {
                    // The world is seen directly unless the film is transparent.
                    if (!(transparent && bounce == 0))
                        vp.emission += throughput * scene.world_radiance() * emitter_weight(scene.world_emitter(), INFINITY);
                    break;
                }
                if (bounce == 0) vp.covered = true;
                path_length += t_near + hit.distance;
                SurfacePoint sp = scene.surface_point(hit, direction);
                const Material& m = *sp.material;
                if (!is_black(sp.emission))
                    vp.emission += throughput * sp.emission * emitter_weight(scene.triangle_emitter(hit.triangle),
                                                                            t_near + hit.distance);
                glossy_pdf = 0;
                float offset = scene.ray_offset(sp.position);
                if (m.kind == MaterialKind::Diffuse || m.gathers_glossy(gather_alpha)) {
                    if (m.has_diffuse_base() || m.gathers_glossy(gather_alpha)) {
                        vp.valid = true;
                        vp.position = sp.position;
                        vp.normal = sp.facing_normal;
                        vp.shading_normal = sp.shading_normal;
                        vp.outgoing = -direction;
                        if (m.kind == MaterialKind::Glossy) {
                            vp.glossy = &m;
                            vp.weight = throughput;
                        } else {
                            vp.weight = throughput * sp.color * (1.0f / kPi);
                        }
                        double r = in.settings.initial_radius > 0
                                       ? in.settings.initial_radius
                                       : in.settings.initial_radius_pixels * in.camera.pixel_footprint(path_length);
                        const double current = pixels[index].radius2;
                        vp.radius2 = current > 0 ? current : r * r;
                    }
                    break;
                }
                if (m.kind == MaterialKind::Glossy) {
                    // A sharp lobe: continue by sampling it, with a light
                    // sample here, the two MIS-weighted (the light sample
                    // alone reaches hard point lights, spots and suns).
                    Vec3 wo = -direction;
                    if (scene.has_light()) {
                        ShadowedLightSample ls = sample_shadowed_light(scene, sp.position, sp.facing_normal,
                                                                       sp.shading_normal, samples, rays);
                        if (!is_black(ls.irradiance)) {
                            BsdfEvaluation e = evaluate_glossy(m, sp.shading_normal, wo, ls.direction);
                            vp.emission += throughput * e.f * ls.irradiance * light_sample_weight(ls, e.pdf);
                        }
                    }
                    BsdfSample bs = sample_glossy(m, sp.shading_normal, wo, samples.next2(), CompensationAt::Outgoing);
                    if (is_black(bs.weight) || dot(bs.direction, sp.facing_normal) <= 0) break;
                    direction = bs.direction;
                    origin = sp.position + sp.facing_normal * offset;
                    throughput *= bs.weight;
                    glossy_pdf = bs.pdf;
                    glossy_from = sp.position;
                    glossy_normal = sp.shading_normal;
                    t_near = 0;
                    t_far = INFINITY;
                    continue;
                }
                if (m.kind == MaterialKind::Mirror) {
                    direction = reflect(direction, sp.shading_normal);
                    if (dot(direction, sp.facing_normal) <= 0) break;  // shading normal sent it below the surface
                    origin = sp.position + sp.facing_normal * offset;
                    throughput *= sp.color;
                } else {  // glass
                    GlassSample g = sample_glass(direction, glass_normal(sp, direction), m.ior, samples.next1());
                    if (!glass_direction_valid(sp, g.direction, g.reflected)) break;
                    direction = g.direction;
                    origin = sp.position + sp.facing_normal * (g.reflected ? offset : -offset);
                    // Radiance is compressed by eta^2 entering a denser medium.
                    throughput *= sp.color * (1.0f / (g.eta_ratio * g.eta_ratio));
                }
                t_near = 0;
                t_far = INFINITY;
            }
            points[index] = vp;
        }
    }
}

}  // namespace appm
