// adaptive_ppm_native._core.testing: entry points for the engine's tests
// only (kernels, sample sequences, BSDFs, light and photon sampling), built on
// the same code as renders; materials come from lobe records, built as a scene
// builds them.
#include <array>
#include <cmath>

#include "common.h"
#include "../bsdf.h"
#include "../kernels.h"
#include "../light_sampling.h"
#include "../photon_pass.h"
#include "../sampler.h"
#include "../scene.h"
#include "../settings.h"
#include "../surface_bsdf.h"

namespace appm::bindings {

using namespace nb::literals;

namespace {

// (count, N): the point `draw` takes from sample i = 0 .. count-1 of the sequence `seed`.
template <size_t N, typename Draw>
nb::ndarray<nb::numpy, double> first_points(uint64_t count, uint64_t seed, Draw&& draw) {
    std::vector<double> out(N * count);
    for (uint64_t i = 0; i < count; ++i) {
        SampleStream samples(seed, i);
        std::array<double, N> point = draw(samples);
        std::copy(point.begin(), point.end(), out.begin() + N * i);
    }
    return to_numpy(std::move(out), {count, N});
}

}  // namespace

void bind_testing(nb::module_& m) {
    m.doc() = "Test-only entry points of the native engine: not part of the rendering API.";
    // Light tree and sampling probes of a built scene.
    m.def(
            "choose_lights",
            [](const Scene& s, std::tuple<float, float, float> point, std::tuple<float, float, float> normal,
               uint64_t count, uint64_t seed) {
                Vec3 p = to_vec3(point), n = unit_normal(normal);
                std::vector<int64_t> emitter(count);
                std::vector<float> probability(count);
                for (uint64_t i = 0; i < count; ++i) {
                    SampleStream samples(seed, i);
                    LightChoice c = s.light_tree().choose(s.emitters(), p, n, samples.next3().w);
                    emitter[i] = c.emitter;
                    probability[i] = c.probability;
                }
                return nb::make_tuple(to_numpy(std::move(emitter), {count}), to_numpy(std::move(probability), {count}));
            },
            "scene"_a, "point"_a, "normal"_a, "count"_a, "seed"_a = 0,
            "The light tree's choices for a receiver: (emitter indices, -1 where none can light it; their probabilities).");
    m.def(
            "light_probabilities",
            [](const Scene& s, std::tuple<float, float, float> point, std::tuple<float, float, float> normal) {
                Vec3 p = to_vec3(point), n = unit_normal(normal);
                size_t count = s.emitters().size();
                std::vector<float> probability(count);
                for (size_t i = 0; i < count; ++i)
                    probability[i] = s.light_tree().probability(s.emitters(), static_cast<int>(i), p, n);
                return to_numpy(std::move(probability), {count});
            },
            "scene"_a, "point"_a, "normal"_a, "The probability of each emitter in the light tree's choice for a receiver.");
    m.def("light_tree_depth", [](const Scene& s) { return s.light_tree().depth(); }, "scene"_a);
    // The world and its Environment Texture's sampler.
    m.def(
            "world_radiance",
            [](const Scene& s, nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> directions) {
                const size_t n = directions.shape(0);
                std::vector<float> out(3 * n);
                for (size_t i = 0; i < n; ++i) {
                    const float* d = directions.data() + 3 * i;
                    const Vec3 value = s.world_radiance(normalize(Vec3{d[0], d[1], d[2]}));
                    for (int k = 0; k < 3; ++k) out[3 * i + k] = value[k];
                }
                return to_numpy(std::move(out), {n, 3});
            },
            "scene"_a, "directions"_a, "The background's radiance towards each direction (n, 3).");
    auto environment_of = [](const Scene& s) -> const EnvironmentMap& {
        if (!s.environment()) throw std::invalid_argument("the scene's world has no Environment Texture");
        return *s.environment();
    };
    m.def(
            "world_map_sample",
            [environment_of](const Scene& s, uint64_t count, uint64_t seed) {
                const EnvironmentMap& map = environment_of(s);
                std::vector<float> direction(3 * count), pdf(count);
                for (uint64_t i = 0; i < count; ++i) {
                    SampleStream samples(seed, i);
                    const Vec3 d = map.sample(samples.next2(), pdf[i]);
                    for (int k = 0; k < 3; ++k) direction[3 * i + k] = d[k];
                }
                nb::dict out;
                out["direction"] = to_numpy(std::move(direction), {count, 3});
                out["pdf"] = to_numpy(std::move(pdf), {count});
                return out;
            },
            "scene"_a, "count"_a, "seed"_a = 0,
            "Directions drawn by the world map's density, and the solid-angle pdf sample() gave each.");
    m.def(
            "world_map_pdf",
            [environment_of](const Scene& s, nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> directions) {
                const EnvironmentMap& map = environment_of(s);
                const size_t n = directions.shape(0);
                std::vector<float> out(n);
                for (size_t i = 0; i < n; ++i) {
                    const float* d = directions.data() + 3 * i;
                    out[i] = map.pdf(normalize(Vec3{d[0], d[1], d[2]}));
                }
                return to_numpy(std::move(out), {n});
            },
            "scene"_a, "directions"_a, "The world map's solid-angle density at each direction.");
    m.def(
            "world_map_cells",
            [environment_of](const Scene& s) {
                const EnvironmentMap& map = environment_of(s);
                return nb::make_tuple(map.rows(), map.columns());
            },
            "scene"_a, "(rows, columns) of the world map's cells: rows over the polar angle from +Z.");
    m.def(
            "sample_photons",
            [](const Scene& s, uint64_t count, uint64_t seed) {
                std::vector<float> origin(3 * count), direction(3 * count), power(3 * count);
                std::vector<int64_t> source(count, -1);
                const uint64_t stream_seed = mix64(seed * 2);
                for (uint64_t i = 0; i < count; ++i) {
                    SampleStream samples(stream_seed, i);
                    EmittedPhoton p;
                    uint32_t src = 0;
                    if (!emit_scene_photon(s, s.emitter_distribution(), samples, p, src)) break;
                    for (int k = 0; k < 3; ++k) {
                        origin[3 * i + k] = p.origin[k];
                        direction[3 * i + k] = p.direction[k];
                        power[3 * i + k] = p.power[k];
                    }
                    source[i] = src;
                }
                nb::dict d;
                d["origin"] = to_numpy(std::move(origin), {count, 3});
                d["direction"] = to_numpy(std::move(direction), {count, 3});
                d["power"] = to_numpy(std::move(power), {count, 3});
                d["source"] = to_numpy(std::move(source), {count});
                return d;
            },
            "scene"_a, "count"_a, "seed"_a = 0);
    m.def(
            "sample_light",
            [](const Scene& s, uint32_t emitter, std::tuple<float, float, float> point,
               std::tuple<float, float, float> normal, uint64_t count, uint64_t seed) {
                if (emitter >= s.emitters().size())
                    throw std::invalid_argument("emitter: index " + std::to_string(emitter) + ", but there are only " +
                                                std::to_string(s.emitters().size()));
                Vec3 p = to_vec3(point), n = unit_normal(normal);
                std::vector<float> direction(3 * count), distance(count), irradiance(3 * count), pdf(count);
                for (uint64_t i = 0; i < count; ++i) {
                    SampleStream samples(seed, i);
                    LightSample ls = sample_light(s.emitters()[emitter], p, n, samples.next2());
                    for (int k = 0; k < 3; ++k) {
                        direction[3 * i + k] = ls.direction[k];
                        irradiance[3 * i + k] = ls.irradiance[k];
                    }
                    distance[i] = ls.distance;
                    pdf[i] = ls.pdf;
                }
                nb::dict d;
                d["direction"] = to_numpy(std::move(direction), {count, 3});
                d["distance"] = to_numpy(std::move(distance), {count});
                d["irradiance"] = to_numpy(std::move(irradiance), {count, 3});
                d["pdf"] = to_numpy(std::move(pdf), {count});
                return d;
            },
            "scene"_a, "emitter"_a, "point"_a, "normal"_a, "count"_a, "seed"_a = 0);
    m.def(
        "estimate_gradient",
        [](nb::ndarray<const double, nb::c_contig, nb::device::cpu> offsets,
           nb::ndarray<const double, nb::c_contig, nb::device::cpu> weights, double radius, const std::string& kernel) {
            if (offsets.ndim() != 2 || offsets.shape(1) != 2) throw std::invalid_argument("offsets: expected shape (n, 2)");
            size_t n = offsets.shape(0);
            if (weights.ndim() != 1 || weights.shape(0) != n) throw std::invalid_argument("weights: expected shape (n,)");
            if (!(radius > 0) || !std::isfinite(radius)) throw std::invalid_argument("radius must be positive and finite");
            for (size_t i = 0; i < 2 * n; ++i)
                if (!std::isfinite(offsets.data()[i]))
                    throw std::invalid_argument("offsets: value at index " + std::to_string(i / 2) + " is not finite");
            for (size_t i = 0; i < n; ++i)
                if (!std::isfinite(weights.data()[i]))
                    throw std::invalid_argument("weights: value at index " + std::to_string(i) + " is not finite");
            KernelKind kind = parse_kernel(kernel);
            double density = 0, gx = 0, gy = 0, r2 = radius * radius;
            for (size_t i = 0; i < n; ++i) {
                double dx = offsets.data()[2 * i], dy = offsets.data()[2 * i + 1];
                KernelWeight k = evaluate_kernel(kind, dx * dx + dy * dy, r2);
                density += weights.data()[i] * k.value;
                gx += weights.data()[i] * k.gradient_factor * dx;
                gy += weights.data()[i] * k.gradient_factor * dy;
            }
            return nb::make_tuple(density, to_numpy(std::vector<double>{gx, gy}, {2}));
        },
        "offsets"_a, "weights"_a, "radius"_a, "kernel"_a = "EPANECHNIKOV");

    m.def(
        "sample_triples",
        [](uint64_t count, uint64_t seed) {
            return first_points<3>(count, seed, [](SampleStream& s) {
                Sample3 t = s.next3();
                return std::array<double, 3>{t.u, t.v, t.w};
            });
        },
        "count"_a, "seed"_a = 0,
        "The first stratified triples (u, v, w) of `count` consecutive samples of one sequence, as a light sample "
        "draws its choice (w) and its point (u, v).");

    m.def(
        "sample_camera_points",
        [](uint64_t count, uint64_t seed) {
            return first_points<5>(count, seed, [](SampleStream& s) {
                Sample5 p = s.next5();
                return std::array<double, 5>{p.jitter.u, p.jitter.v, p.light.u, p.light.v, p.light.w};
            });
        },
        "count"_a, "seed"_a = 0,
        "The first points of `count` consecutive samples of one sequence as a pixel's passes draw them: (jitter x, "
        "jitter y, light u, light v, light choice w).");

    m.def(
        "sample_cosine_hemisphere",
        [](uint64_t count, uint64_t seed) {
            std::vector<double> out(3 * count);
            for (uint64_t i = 0; i < count; ++i) {
                SampleStream samples(seed, i);
                Vec3 d = sample_cosine_hemisphere(samples.next2());
                out[3 * i] = d.x, out[3 * i + 1] = d.y, out[3 * i + 2] = d.z;
            }
            return to_numpy(std::move(out), {count, 3});
        },
        "count"_a, "seed"_a = 0);

    m.def(
        "sample_glass",
        [](float cos_theta, float ior, uint64_t count, uint64_t seed) {
            if (!(ior > 0)) throw std::invalid_argument("ior must be positive");
            float sin_theta = std::sqrt(std::max(0.0f, 1.0f - cos_theta * cos_theta));
            Vec3 incoming{sin_theta, 0.0f, -cos_theta};  // travelling towards the surface (normal +Z) from outside if cos > 0
            std::vector<uint8_t> reflected(count);
            for (uint64_t i = 0; i < count; ++i) {
                SampleStream samples(seed, i);
                reflected[i] = sample_glass(incoming, {0, 0, 1}, ior, samples.next1()).reflected ? 1 : 0;
            }
            return to_numpy(std::move(reflected), {count});
        },
        "cos_theta"_a, "ior"_a, "count"_a, "seed"_a = 0);

    m.def("fresnel_dielectric", &fresnel_dielectric, "cos_theta"_a, "ior"_a);

    // One material's BSDF about +Z (shading and geometric normal), for the
    // sampling, consistency and furnace tests: its lobe records, built as a scene builds them.
    auto material_of = [](const Array<uint8_t>& lobes) {
        std::vector<LobeRecord> rows = records_of<LobeRecord>(lobes);
        return material_of_lobes(rows.data(), rows.size());
    };
    // inside: the +Z side is the inside of a closed mesh (glass: leaving it).
    auto surface_about_z = [](const Material& m, bool inside) {
        SurfacePoint sp;
        sp.facing_normal = sp.shading_normal = {0, 0, 1};
        sp.geometric_normal = inside ? Vec3{0, 0, -1} : Vec3{0, 0, 1};
        sp.material = &m;
        sp.triangle = 0;
        return sp;
    };
    m.def(
        "bsdf_evaluate",
        [material_of, surface_about_z](Array<uint8_t> lobes, Array<float> wo, Array<float> wi, bool photon,
                                       bool inside) {
            Material mat = material_of(lobes);
            SurfacePoint sp = surface_about_z(mat, inside);
            size_t n = rows_of("wo", wo, {3});
            require_rows("wi", wi, n, {3});
            std::vector<float> f(3 * n), pdf(n);
            for (size_t i = 0; i < n; ++i) {
                const float* o = wo.data() + 3 * i;
                const float* w = wi.data() + 3 * i;
                // Radiance: sampled from wo, pdf of wi. Importance: from wi (where the photon came from), pdf of wo.
                Vec3 from = photon ? Vec3{w[0], w[1], w[2]} : Vec3{o[0], o[1], o[2]};
                Vec3 to = photon ? Vec3{o[0], o[1], o[2]} : Vec3{w[0], w[1], w[2]};
                SurfaceBsdf bsdf(mat, sp, from, photon ? Transport::Importance : Transport::Radiance);
                BsdfEvaluation e = bsdf.evaluate(to, mat.all_lobes());
                f[3 * i] = e.f.x, f[3 * i + 1] = e.f.y, f[3 * i + 2] = e.f.z;
                pdf[i] = e.pdf;
            }
            return nb::make_tuple(to_numpy(std::move(f), {n, 3}), to_numpy(std::move(pdf), {n}));
        },
        "lobes"_a, "wo"_a, "wi"_a, "photon"_a = false, "inside"_a = false);
    m.def(
        "bsdf_sample",
        [material_of, surface_about_z](Array<uint8_t> lobes, std::array<float, 3> from, uint64_t count,
                                       uint64_t seed, bool photon, bool inside) {
            Material mat = material_of(lobes);
            SurfacePoint sp = surface_about_z(mat, inside);
            Vec3 f = normalize(Vec3{from[0], from[1], from[2]});
            SurfaceBsdf bsdf(mat, sp, f, photon ? Transport::Importance : Transport::Radiance);
            std::vector<float> directions(3 * count), weights(3 * count), pdfs(count);
            for (uint64_t i = 0; i < count; ++i) {
                SampleStream samples(seed, i);
                float u = samples.next1();
                BsdfSample b = bsdf.sample(mat.all_lobes(), u, samples.next2());
                directions[3 * i] = b.direction.x, directions[3 * i + 1] = b.direction.y,
                directions[3 * i + 2] = b.direction.z;
                weights[3 * i] = b.weight.x, weights[3 * i + 1] = b.weight.y, weights[3 * i + 2] = b.weight.z;
                pdfs[i] = b.pdf;
            }
            return nb::make_tuple(to_numpy(std::move(directions), {count, 3}), to_numpy(std::move(weights), {count, 3}),
                                  to_numpy(std::move(pdfs), {count}));
        },
        "lobes"_a, "from_direction"_a, "count"_a, "seed"_a = 0, "photon"_a = false, "inside"_a = false);
    m.def(
        "encode_decode_direction",
        [](Array<float> d) {
            size_t n = rows_of("d", d, {3});
            std::vector<float> out(3 * n);
            for (size_t i = 0; i < n; ++i) {
                const float* v = d.data() + 3 * i;
                Vec3 r = decode_direction(encode_direction(normalize(Vec3{v[0], v[1], v[2]})));
                out[3 * i] = r.x, out[3 * i + 1] = r.y, out[3 * i + 2] = r.z;
            }
            return to_numpy(std::move(out), {n, 3});
        },
        "d"_a);
}

}  // namespace appm::bindings
