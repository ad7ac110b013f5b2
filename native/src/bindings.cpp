// Python bindings (nanobind): adaptive_ppm_native._core. Shapes and dtypes are
// normalised by the Python package (__init__.py) before they reach here; the
// checks below guard the C++ side against a direct caller.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "bsdf.h"
#include "surface_bsdf.h"
#include "photon_map.h"
#include "camera.h"
#include "kernels.h"
#include "light_sampling.h"
#include "photon_pass.h"
#include "renderer.h"
#include "scene.h"
#include "settings.h"
#include "texture.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace appm;

namespace {

template <typename T>
using Array = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <typename T>
using OutArray = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

// Checks rows x width of an array and returns its rows.
template <typename T>
size_t rows_of(const char* name, const Array<T>& a, std::initializer_list<size_t> trailing) {
    if (a.ndim() != 1 + trailing.size())
        throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(1 + trailing.size()) +
                                    " dimensions, got " + std::to_string(a.ndim()));
    size_t axis = 1;
    for (size_t t : trailing) {
        if (a.shape(axis) != t)
            throw std::invalid_argument(std::string(name) + ": axis " + std::to_string(axis) + " must have size " +
                                        std::to_string(t) + ", got " + std::to_string(a.shape(axis)));
        ++axis;
    }
    return a.shape(0);
}

template <typename T>
void require_rows(const char* name, const Array<T>& a, size_t rows, std::initializer_list<size_t> trailing) {
    size_t got = rows_of(name, a, trailing);
    if (got != rows)
        throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(rows) + " rows, got " +
                                    std::to_string(got));
}

template <typename T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& values, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(values));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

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

void require_output(const char* what, const OutArray<float>& out, size_t height, size_t width, size_t channels) {
    bool ok = channels == 0 ? (out.ndim() == 2 && out.shape(0) == height && out.shape(1) == width)
                            : (out.ndim() == 3 && out.shape(0) == height && out.shape(1) == width &&
                               out.shape(2) == channels);
    if (!ok)
        throw std::invalid_argument(std::string(what) + ": out must be a C-contiguous float32 array of shape (" +
                                    std::to_string(height) + ", " + std::to_string(width) +
                                    (channels ? ", " + std::to_string(channels) : std::string()) + ")");
}

KernelKind parse_kernel(const std::string& name) {
    if (name == "EPANECHNIKOV") return KernelKind::Epanechnikov;
    if (name == "BIWEIGHT") return KernelKind::Biweight;
    throw std::invalid_argument("kernel must be 'EPANECHNIKOV' or 'BIWEIGHT', got '" + name + "'");
}

Vec3 to_vec3(std::tuple<float, float, float> v) { return {std::get<0>(v), std::get<1>(v), std::get<2>(v)}; }

Vec3 unit_normal(std::tuple<float, float, float> normal) {
    Vec3 n = to_vec3(normal);
    if (!(length(n) > 0) || !std::isfinite(length(n))) throw std::invalid_argument("normal must be a finite non-zero vector");
    return normalize(n);
}

nb::dict stage_dict(const StageTimes& t) {
    nb::dict d;
    d["camera"] = t.camera;
    d["direct"] = t.direct;
    d["final_gather"] = t.final_gather;
    d["coverage"] = t.coverage;
    d["photons"] = t.photons;
    d["grid"] = t.grid;
    d["gather"] = t.gather;
    d["update"] = t.update;
    d["total"] = t.total();
    return d;
}

// The data of an optional array of `rows` rows, checked as require_rows; null when absent.
template <typename T>
const T* optional_rows(const char* name, const std::optional<Array<T>>& a, size_t rows,
                       std::initializer_list<size_t> trailing) {
    if (!a) return nullptr;
    require_rows(name, *a, rows, trailing);
    return a->data();
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "Adaptive progressive photon mapping on Embree (native engine).";
    m.attr("DIFFUSE") = static_cast<int>(MaterialKind::Diffuse);
    m.attr("MIRROR") = static_cast<int>(MaterialKind::Mirror);
    m.attr("GLASS") = static_cast<int>(MaterialKind::Glass);
    m.attr("GLOSSY") = static_cast<int>(MaterialKind::Glossy);
    m.attr("METAL") = static_cast<int>(MaterialKind::Metal);
    m.attr("LOBE_DIFFUSE") = static_cast<int>(LobeKind::Diffuse);
    m.attr("LOBE_GLOSSY") = static_cast<int>(LobeKind::Glossy);
    m.attr("LOBE_METAL") = static_cast<int>(LobeKind::Metal);
    m.attr("LOBE_SPECULAR") = static_cast<int>(LobeKind::Specular);
    m.attr("LOBE_GLASS") = static_cast<int>(LobeKind::Glass);
    m.attr("POINT") = static_cast<int>(LightKind::Point);
    m.attr("SPOT") = static_cast<int>(LightKind::Spot);
    m.attr("AREA") = static_cast<int>(LightKind::Area);
    m.attr("SUN") = static_cast<int>(LightKind::Sun);
    m.attr("SQUARE") = static_cast<int>(AreaShape::Square);
    m.attr("RECTANGLE") = static_cast<int>(AreaShape::Rectangle);
    m.attr("DISK") = static_cast<int>(AreaShape::Disk);
    m.attr("ELLIPSE") = static_cast<int>(AreaShape::Ellipse);
    m.attr("CLOSEST") = static_cast<int>(TextureInterpolation::Closest);
    m.attr("LINEAR") = static_cast<int>(TextureInterpolation::Linear);
    m.attr("CUBIC") = static_cast<int>(TextureInterpolation::Cubic);
    m.attr("REPEAT") = static_cast<int>(TextureExtension::Repeat);
    m.attr("EXTEND") = static_cast<int>(TextureExtension::Extend);
    m.attr("CLIP") = static_cast<int>(TextureExtension::Clip);

    nb::class_<Scene>(m, "Scene")
        .def(
            "__init__",
            [](Scene* self, Array<float> positions, Array<uint32_t> triangles, Array<uint32_t> triangle_material,
               std::optional<Array<float>> corner_normals, Array<int32_t> material_kind, Array<float> material_color,
               Array<float> material_ior, Array<float> material_emission, Array<int32_t> light_kind,
               Array<float> light_matrix, Array<float> light_strength, Array<bool> light_normalize,
               Array<float> light_radius, Array<bool> light_soft_falloff, Array<float> light_spot_size,
               Array<float> light_spot_blend,
               Array<int32_t> light_area_shape, Array<float> light_area_size, std::optional<Array<float>> light_sun_angle,
               Array<float> world_color, std::optional<Array<float>> material_roughness,
               std::optional<Array<float>> material_specular_tint, std::optional<Array<int32_t>> lobe_material,
               std::optional<Array<int32_t>> lobe_kind, std::optional<Array<float>> lobe_weight,
               std::optional<Array<float>> lobe_color, std::optional<Array<float>> lobe_tint,
               std::optional<Array<float>> lobe_roughness, std::optional<Array<float>> lobe_ior,
               std::optional<Array<int32_t>> lobe_layer, std::optional<Array<int32_t>> lobe_textured,
               std::optional<Array<int32_t>> lobe_mix, std::optional<Array<int32_t>> material_mix_texture,
               std::optional<Array<int32_t>> lobe_roughness_textured,
               std::optional<Array<int32_t>> material_roughness_texture,
               std::optional<Array<float>> corner_uvs,
               std::optional<Array<int32_t>> material_color_texture,
               std::optional<Array<int32_t>> material_emission_texture, std::optional<Array<float>> image_pixels,
               std::optional<Array<int32_t>> image_info, std::optional<Array<int32_t>> texture_image,
               std::optional<Array<int32_t>> texture_interpolation, std::optional<Array<int32_t>> texture_extension,
               std::optional<Array<float>> texture_uv_transform, std::optional<Array<float>> texture_scale) {
                SceneInput in;
                if (lobe_material) {
                    if (!(lobe_kind && lobe_weight && lobe_color && lobe_tint && lobe_roughness && lobe_ior && lobe_layer))
                        throw std::invalid_argument("lobe_material: the lobe arrays come together (kind, weight, color, "
                                                    "tint, roughness, ior, layer)");
                    in.lobe_count = rows_of("lobe_material", *lobe_material, {});
                    in.lobe_material = lobe_material->data();
                    in.lobe_kind = optional_rows("lobe_kind", lobe_kind, in.lobe_count, {});
                    in.lobe_weight = optional_rows("lobe_weight", lobe_weight, in.lobe_count, {3});
                    in.lobe_color = optional_rows("lobe_color", lobe_color, in.lobe_count, {3});
                    in.lobe_tint = optional_rows("lobe_tint", lobe_tint, in.lobe_count, {3});
                    in.lobe_roughness = optional_rows("lobe_roughness", lobe_roughness, in.lobe_count, {});
                    in.lobe_ior = optional_rows("lobe_ior", lobe_ior, in.lobe_count, {});
                    in.lobe_layer = optional_rows("lobe_layer", lobe_layer, in.lobe_count, {});
                    in.lobe_textured = optional_rows("lobe_textured", lobe_textured, in.lobe_count, {});
                    in.lobe_mix = optional_rows("lobe_mix", lobe_mix, in.lobe_count, {});
                    in.lobe_roughness_textured = optional_rows("lobe_roughness_textured", lobe_roughness_textured,
                                                               in.lobe_count, {});
                }
                in.vertex_count = rows_of("positions", positions, {3});
                in.positions = positions.data();
                in.triangle_count = rows_of("triangles", triangles, {3});
                in.triangles = triangles.data();
                require_rows("triangle_material", triangle_material, in.triangle_count, {});
                in.triangle_material = triangle_material.data();
                in.corner_normals = optional_rows("corner_normals", corner_normals, in.triangle_count, {3, 3});
                in.material_count = rows_of("material_kind", material_kind, {});
                in.material_kind = material_kind.data();
                require_rows("material_color", material_color, in.material_count, {3});
                in.material_color = material_color.data();
                require_rows("material_ior", material_ior, in.material_count, {});
                in.material_ior = material_ior.data();
                require_rows("material_emission", material_emission, in.material_count, {3});
                in.material_emission = material_emission.data();
                in.material_roughness = optional_rows("material_roughness", material_roughness, in.material_count, {});
                in.material_specular_tint = optional_rows("material_specular_tint", material_specular_tint,
                                                          in.material_count, {3});
                in.corner_uvs = optional_rows("corner_uvs", corner_uvs, in.triangle_count, {3, 2});
                in.material_roughness_texture = optional_rows("material_roughness_texture", material_roughness_texture,
                                                              in.material_count, {});
                in.material_mix_texture = optional_rows("material_mix_texture", material_mix_texture,
                                                        in.material_count, {});
                in.material_color_texture = optional_rows("material_color_texture", material_color_texture,
                                                          in.material_count, {});
                in.material_emission_texture = optional_rows("material_emission_texture", material_emission_texture,
                                                             in.material_count, {});
                if (image_pixels.has_value() != image_info.has_value())
                    throw std::invalid_argument("image_pixels and image_info come together");
                if (image_info) {
                    in.image_count = rows_of("image_info", *image_info, {3});
                    in.image_info = image_info->data();
                    in.image_pixel_count = rows_of("image_pixels", *image_pixels, {3});
                    in.image_pixels = image_pixels->data();
                }
                if (texture_image) {
                    if (!texture_interpolation || !texture_extension || !texture_uv_transform || !texture_scale)
                        throw std::invalid_argument(
                            "texture_image needs texture_interpolation, texture_extension, texture_uv_transform "
                            "and texture_scale");
                    in.texture_count = rows_of("texture_image", *texture_image, {});
                    in.texture_image = texture_image->data();
                    in.texture_interpolation = optional_rows("texture_interpolation", texture_interpolation,
                                                             in.texture_count, {});
                    in.texture_extension = optional_rows("texture_extension", texture_extension, in.texture_count, {});
                    in.texture_uv_transform = optional_rows("texture_uv_transform", texture_uv_transform,
                                                            in.texture_count, {2, 3});
                    in.texture_scale = optional_rows("texture_scale", texture_scale, in.texture_count, {3});
                }
                in.light_count = rows_of("light_kind", light_kind, {});
                in.light_kind = light_kind.data();
                require_rows("light_matrix", light_matrix, in.light_count, {4, 4});
                in.light_matrix = light_matrix.data();
                require_rows("light_strength", light_strength, in.light_count, {3});
                in.light_strength = light_strength.data();
                require_rows("light_normalize", light_normalize, in.light_count, {});
                in.light_normalize = light_normalize.data();
                require_rows("light_radius", light_radius, in.light_count, {});
                in.light_radius = light_radius.data();
                require_rows("light_soft_falloff", light_soft_falloff, in.light_count, {});
                in.light_soft_falloff = light_soft_falloff.data();
                require_rows("light_spot_size", light_spot_size, in.light_count, {});
                in.light_spot_size = light_spot_size.data();
                require_rows("light_spot_blend", light_spot_blend, in.light_count, {});
                in.light_spot_blend = light_spot_blend.data();
                require_rows("light_area_shape", light_area_shape, in.light_count, {});
                in.light_area_shape = light_area_shape.data();
                require_rows("light_area_size", light_area_size, in.light_count, {2});
                in.light_area_size = light_area_size.data();
                in.light_sun_angle = optional_rows("light_sun_angle", light_sun_angle, in.light_count, {});
                if (world_color.ndim() != 1 || world_color.shape(0) != 3)
                    throw std::invalid_argument("world_color: expected shape (3,)");
                for (int k = 0; k < 3; ++k) in.world_color[k] = world_color.data()[k];
                nb::gil_scoped_release release;
                new (self) Scene(in);
            },
            nb::kw_only(), "positions"_a, "triangles"_a, "triangle_material"_a, "corner_normals"_a.none(),
            "material_kind"_a, "material_color"_a, "material_ior"_a, "material_emission"_a, "light_kind"_a,
            "light_matrix"_a, "light_strength"_a, "light_normalize"_a, "light_radius"_a, "light_soft_falloff"_a, "light_spot_size"_a,
            "light_spot_blend"_a, "light_area_shape"_a, "light_area_size"_a, "light_sun_angle"_a.none() = nb::none(),
            "world_color"_a, "material_roughness"_a.none() = nb::none(),
            "material_specular_tint"_a.none() = nb::none(), "lobe_material"_a.none() = nb::none(),
            "lobe_kind"_a.none() = nb::none(), "lobe_weight"_a.none() = nb::none(), "lobe_color"_a.none() = nb::none(),
            "lobe_tint"_a.none() = nb::none(), "lobe_roughness"_a.none() = nb::none(),
            "lobe_ior"_a.none() = nb::none(), "lobe_layer"_a.none() = nb::none(), "lobe_textured"_a.none() = nb::none(),
            "lobe_mix"_a.none() = nb::none(), "material_mix_texture"_a.none() = nb::none(),
            "lobe_roughness_textured"_a.none() = nb::none(), "material_roughness_texture"_a.none() = nb::none(),
            "corner_uvs"_a.none() = nb::none(),
            "material_color_texture"_a.none() = nb::none(), "material_emission_texture"_a.none() = nb::none(),
            "image_pixels"_a.none() = nb::none(), "image_info"_a.none() = nb::none(),
            "texture_image"_a.none() = nb::none(), "texture_interpolation"_a.none() = nb::none(),
            "texture_extension"_a.none() = nb::none(), "texture_uv_transform"_a.none() = nb::none(),
            "texture_scale"_a.none() = nb::none())
        .def_prop_ro("texture_bytes", &Scene::texture_bytes)
        .def_prop_ro("triangle_count", &Scene::triangle_count)
        .def_prop_ro("dropped_triangles", &Scene::dropped_triangles)
        .def_prop_ro("light_count", [](const Scene& s) { return s.emitters().size(); })
        .def_prop_ro("has_light", &Scene::has_light)
        .def_prop_ro("total_power", [](const Scene& s) { return s.emitter_distribution().total_luminance(); })
        .def(
            "intersect",
            [](const Scene& s, Array<float> origins, Array<float> directions) {
                size_t n = rows_of("origins", origins, {3});
                require_rows("directions", directions, n, {3});
                std::vector<float> distances(n);
                std::vector<int64_t> triangles(n);
                {
                    nb::gil_scoped_release release;
                    for (size_t i = 0; i < n; ++i) {
                        const float* o = origins.data() + 3 * i;
                        const float* d = directions.data() + 3 * i;
                        RayHit hit = s.intersect({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, INFINITY);
                        distances[i] = hit.distance;
                        triangles[i] = hit.hit() ? static_cast<int64_t>(s.original_triangle(hit.triangle)) : -1;
                    }
                }
                return nb::make_tuple(to_numpy(std::move(distances), {n}), to_numpy(std::move(triangles), {n}));
            },
            "origins"_a, "directions"_a)
        .def(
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
            "point"_a, "normal"_a, "count"_a, "seed"_a = 0,
            "The light tree's choices for a receiver: (emitter indices, -1 where none can light it; their probabilities).")
        .def(
            "light_probabilities",
            [](const Scene& s, std::tuple<float, float, float> point, std::tuple<float, float, float> normal) {
                Vec3 p = to_vec3(point), n = unit_normal(normal);
                size_t count = s.emitters().size();
                std::vector<float> probability(count);
                for (size_t i = 0; i < count; ++i)
                    probability[i] = s.light_tree().probability(s.emitters(), static_cast<int>(i), p, n);
                return to_numpy(std::move(probability), {count});
            },
            "point"_a, "normal"_a, "The probability of each emitter in the light tree's choice for a receiver.")
        .def_prop_ro("light_tree_depth", [](const Scene& s) { return s.light_tree().depth(); })
        .def(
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
            "count"_a, "seed"_a = 0)
        .def(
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
            "emitter"_a, "point"_a, "normal"_a, "count"_a, "seed"_a = 0);

    nb::class_<Camera>(m, "Camera")
        .def(
            "__init__",
            [](Camera* self, Array<float> matrix_world, std::tuple<int, int> resolution, const std::string& projection,
               float lens, float sensor_width, float sensor_height, const std::string& sensor_fit, float ortho_scale,
               float shift_x, float shift_y, float clip_start, float clip_end, std::tuple<float, float> pixel_aspect,
               std::optional<std::tuple<int, int, int, int>> crop, float aperture_radius, float focus_distance) {
                CameraInput in;
                if (matrix_world.ndim() != 2 || matrix_world.shape(0) != 4 || matrix_world.shape(1) != 4)
                    throw std::invalid_argument("camera matrix_world: expected shape (4, 4)");
                std::copy(matrix_world.data(), matrix_world.data() + 16, in.matrix_world);
                in.width = std::get<0>(resolution);
                in.height = std::get<1>(resolution);
                if (projection != "PERSPECTIVE" && projection != "ORTHOGRAPHIC")
                    throw std::invalid_argument("camera projection: expected PERSPECTIVE or ORTHOGRAPHIC, got " +
                                                projection);
                in.orthographic = projection == "ORTHOGRAPHIC";
                in.lens = lens;
                in.sensor_width = sensor_width;
                in.sensor_height = sensor_height;
                in.sensor_fit = sensor_fit;
                in.ortho_scale = ortho_scale;
                in.shift_x = shift_x;
                in.shift_y = shift_y;
                in.clip_start = clip_start;
                in.clip_end = clip_end;
                in.pixel_aspect_x = std::get<0>(pixel_aspect);
                in.pixel_aspect_y = std::get<1>(pixel_aspect);
                if (crop) std::tie(in.crop_x_min, in.crop_y_min, in.crop_x_max, in.crop_y_max) = *crop;
                in.aperture_radius = aperture_radius;
                in.focus_distance = focus_distance;
                new (self) Camera(in);
            },
            nb::kw_only(), "matrix_world"_a, "resolution"_a, "projection"_a = "PERSPECTIVE", "lens"_a = 50.0f,
            "sensor_width"_a = 36.0f, "sensor_height"_a = 24.0f, "sensor_fit"_a = "AUTO", "ortho_scale"_a = 6.0f,
            "shift_x"_a = 0.0f, "shift_y"_a = 0.0f, "clip_start"_a = 0.1f, "clip_end"_a = 1000.0f,
            "pixel_aspect"_a = std::make_tuple(1.0f, 1.0f), "crop"_a = nb::none(), "aperture_radius"_a = 0.0f,
            "focus_distance"_a = 10.0f)
        .def_prop_ro("width", &Camera::width)
        .def_prop_ro("height", &Camera::height)
        .def(
            "generate_rays",
            [](const Camera& c, Array<float> u, Array<float> v) {
                size_t n = rows_of("u", u, {});
                require_rows("v", v, n, {});
                std::vector<float> origins(3 * n), directions(3 * n);
                for (size_t i = 0; i < n; ++i) {
                    CameraRay r = c.generate_ray(u.data()[i], v.data()[i], {0.5f, 0.5f});
                    for (int k = 0; k < 3; ++k) {
                        origins[3 * i + k] = r.origin[k];
                        directions[3 * i + k] = r.direction[k];
                    }
                }
                return nb::make_tuple(to_numpy(std::move(origins), {n, 3}), to_numpy(std::move(directions), {n, 3}));
            },
            "u"_a, "v"_a);

    nb::class_<Settings>(m, "Settings")
        .def(
            "__init__",
            [](nb::handle self_handle, nb::kwargs kwargs) {
                Settings* self = nb::inst_ptr<Settings>(self_handle);
                new (self) Settings();
                nb::inst_mark_ready(self_handle);
                for (auto [key, value] : kwargs) {
                    if (!nb::hasattr(self_handle, key))
                        throw nb::attribute_error(("Settings has no setting '" + nb::cast<std::string>(key) + "'").c_str());
                    nb::setattr(self_handle, key, value);
                }
            })
        .def_rw("photons_per_pass", &Settings::photons_per_pass)
        .def_rw("alpha_mode", &Settings::alpha_mode)
        .def_rw("beta", &Settings::beta)
        .def_rw("alpha", &Settings::alpha)
        .def_rw("alpha_min", &Settings::alpha_min)
        .def_rw("alpha_max", &Settings::alpha_max)
        .def_rw("gradient_scale", &Settings::gradient_scale)
        .def_rw("gradient_sigmas", &Settings::gradient_sigmas)
        .def_rw("kernel", &Settings::kernel)
        .def_rw("direct_light", &Settings::direct_light)
        .def_rw("indirect_light", &Settings::indirect_light)
        .def_rw("initial_radius", &Settings::initial_radius)
        .def_rw("initial_radius_pixels", &Settings::initial_radius_pixels)
        .def_rw("max_bounces", &Settings::max_bounces)
        .def_rw("glossy_gather_roughness", &Settings::glossy_gather_roughness)
        .def_rw("seed", &Settings::seed)
        .def_rw("threads", &Settings::threads)
        .def_rw("transparent_background", &Settings::transparent_background)
        .def("validate", &Settings::validate)
        .def("__repr__", [](const Settings& s) {
            return "Settings(photons_per_pass=" + std::to_string(s.photons_per_pass) + ", alpha_mode='" +
                   s.alpha_mode + "', beta=" + std::to_string(s.beta) + ", alpha=" + std::to_string(s.alpha) +
                   ", gradient_scale='" + s.gradient_scale + "', kernel='" + s.kernel + "', direct_light='" + s.direct_light +
                   "', indirect_light='" + s.indirect_light + "')";
        });

    nb::class_<Renderer> renderer(m, "Renderer");
    renderer
        .def(nb::init<const Scene&, const Camera&, const Settings&>(), "scene"_a, "camera"_a, "settings"_a,
             nb::keep_alive<1, 2>())
        .def("run_pass", &Renderer::run_pass, nb::call_guard<nb::gil_scoped_release>())
        .def("cancel", &Renderer::cancel)
        .def("resume", &Renderer::resume)
        .def("finish_pass", &Renderer::finish_pass)
        .def_prop_ro("width", &Renderer::width)
        .def_prop_ro("height", &Renderer::height)
        .def_prop_ro("passes", &Renderer::passes)
        .def(
            "image",
            [](const Renderer& r, OutArray<float> out, bool bottom_up) {
                require_output("image", out, r.height(), r.width(), 4);
                r.write_image(out.data(), bottom_up);
            },
            "out"_a, "bottom_up"_a = false)
        .def(
            "denoising_features",
            [](const Renderer& r, OutArray<float> albedo, OutArray<float> normal, int samples, bool bottom_up) {
                require_output("albedo", albedo, r.height(), r.width(), 3);
                require_output("normal", normal, r.height(), r.width(), 3);
                nb::gil_scoped_release release;
                r.write_denoising_features(samples, albedo.data(), normal.data(), bottom_up);
            },
            "albedo"_a, "normal"_a, "samples"_a = 16, "bottom_up"_a = false)
        .def("error_estimate", [](const Renderer& r) {
            const ImageError e = r.error_estimate();
            nb::dict d;
            d["relative"] = e.relative;
            d["rmse"] = e.rmse;
            d["mean_luminance"] = e.mean_luminance;
            d["variance_share"] = e.variance_share;
            d["pixels"] = e.pixels;
            d["estimated"] = e.estimated;
            return d;
        })
        .def("stats", [](const Renderer& r) {
            RenderStats s = r.stats();
            nb::dict d;
            d["passes"] = s.passes;
            d["photons_per_pass"] = r.settings().photons_per_pass;
            d["photons_emitted"] = s.photons_emitted;
            d["mu"] = s.mu;
            d["mean_alpha"] = s.mean_alpha;
            d["pixels_updated"] = s.pixels_updated;
            d["camera_rays"] = s.camera_rays;
            d["shadow_rays"] = s.shadow_rays;
            d["photon_segments"] = s.photon_segments;
            d["coverage_rays"] = s.coverage_rays;
            d["final_gather_rays"] = s.final_gather_rays;
            d["final_gather_radius"] = s.final_gather_radius;
            d["photons_deposited"] = s.photons_deposited;
            d["photons_used"] = s.photons_used;
            // Of the photons emitted, the fraction with a deposit that a visible point gathered.
            d["photon_use"] = s.photons_emitted > 0 ? static_cast<double>(s.photons_used) / s.photons_emitted : 0.0;
            const PhotonAllocation& allocation = r.photon_allocation();
            d["photons_per_emitter"] = to_numpy(std::vector<uint64_t>(allocation.emitted_per_emitter()),
                                                {allocation.emitted_per_emitter().size()});
            d["photons_used_per_emitter"] = to_numpy(std::vector<uint64_t>(allocation.used_per_emitter()),
                                                     {allocation.used_per_emitter().size()});
            d["seconds"] = stage_dict(s.seconds);
            d["last_pass_seconds"] = stage_dict(s.last_pass_seconds);
            d["state_bytes"] = s.state_bytes;
            d["texture_bytes"] = s.texture_bytes;
            size_t pixels = static_cast<size_t>(r.width()) * r.height();
            d["state_bytes_per_pixel"] =
                pixels ? Renderer::state_bytes_per_pixel(gathers_finally(r.settings())) : 0;
            d["has_light"] = s.has_light;
            d["warnings"] = r.warnings();
            return d;
        });

    // The per-pixel maps, (height, width) float32 each.
    const std::pair<const char*, PixelMap> maps[] = {{"alpha", PixelMap::Alpha},
                                                      {"radius", PixelMap::Radius},
                                                      {"s", PixelMap::RelativeGradient},
                                                      {"photon_count", PixelMap::PhotonCount},
                                                      {"error", PixelMap::Error},
                                                      {"bias", PixelMap::Bias},
                                                      {"error_variance", PixelMap::ErrorVariance},
                                                      {"bias_variance", PixelMap::BiasVariance}};
    for (const auto& [name, map] : maps) {
        renderer.def(
            name,
            [name = name, map = map](const Renderer& r, OutArray<float> out, bool bottom_up) {
                require_output(name, out, r.height(), r.width(), 0);
                r.write_map(map, out.data(), bottom_up);
            },
            "out"_a, "bottom_up"_a = false);
    }

    m.def("state_bytes_per_pixel", [](bool final_gather) { return Renderer::state_bytes_per_pixel(final_gather); },
          "final_gather"_a = false,
          "Bytes a Renderer holds per pixel of its crop window (stats()['state_bytes_per_pixel']).");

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
    // sampling, consistency and furnace tests: lobes as rows of
    // (kind, weight, color, tint, roughness, ior, layer), layer a row index or -1.
    auto material_of = [](Array<int32_t> kind, Array<float> weight, Array<float> color, Array<float> tint,
                          Array<float> roughness, Array<float> ior, Array<int32_t> layer) {
        size_t n = rows_of("kind", kind, {});
        if (n == 0 || n > static_cast<size_t>(kMaxLobes))
            throw std::invalid_argument("kind: 1 to " + std::to_string(kMaxLobes) + " lobes");
        require_rows("weight", weight, n, {3});
        require_rows("color", color, n, {3});
        require_rows("tint", tint, n, {3});
        require_rows("roughness", roughness, n, {});
        require_rows("ior", ior, n, {});
        require_rows("layer", layer, n, {});
        Material m;
        m.lobe_count = static_cast<int>(n);
        for (size_t i = 0; i < n; ++i) {
            if (kind.data()[i] < 0 || kind.data()[i] >= kLobeKindCount) throw std::invalid_argument("kind: out of range");
            Lobe& l = m.lobes[i];
            l.kind = static_cast<LobeKind>(kind.data()[i]);
            auto row = [&](const Array<float>& a) { return Vec3{a.data()[3 * i], a.data()[3 * i + 1], a.data()[3 * i + 2]}; };
            l.weight = row(weight);
            l.color = row(color);
            l.tint = row(tint);
            float r = std::clamp(roughness.data()[i], 0.0f, 1.0f);
            l.alpha = r * r;
            if (l.kind == LobeKind::Diffuse) l.sigma = r;
            l.ior = ior.data()[i];
            if (!(l.ior > 0)) throw std::invalid_argument("ior: must be positive");
            int32_t above = layer.data()[i];
            if (above >= 0 && (static_cast<size_t>(above) >= n || kind.data()[above] != static_cast<int>(LobeKind::Specular)))
                throw std::invalid_argument("layer: must name a Specular lobe or be -1");
            l.layer = above;
        }
        for (int i = 0; i < m.lobe_count; ++i) finish_lobe(m.lobes[i]);
        return m;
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
        [material_of, surface_about_z](Array<int32_t> kind, Array<float> weight, Array<float> color, Array<float> tint,
                                       Array<float> roughness, Array<float> ior, Array<int32_t> layer, Array<float> wo,
                                       Array<float> wi, bool photon, bool inside) {
            Material mat = material_of(kind, weight, color, tint, roughness, ior, layer);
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
        "kind"_a, "weight"_a, "color"_a, "tint"_a, "roughness"_a, "ior"_a, "layer"_a, "wo"_a, "wi"_a,
        "photon"_a = false, "inside"_a = false);
    m.def(
        "bsdf_sample",
        [material_of, surface_about_z](Array<int32_t> kind, Array<float> weight, Array<float> color, Array<float> tint,
                                       Array<float> roughness, Array<float> ior, Array<int32_t> layer,
                                       std::array<float, 3> from, uint64_t count, uint64_t seed, bool photon,
                                       bool inside) {
            Material mat = material_of(kind, weight, color, tint, roughness, ior, layer);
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
        "kind"_a, "weight"_a, "color"_a, "tint"_a, "roughness"_a, "ior"_a, "layer"_a, "from_direction"_a, "count"_a,
        "seed"_a = 0, "photon"_a = false, "inside"_a = false);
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
