// The camera, the settings and the renderer: what a render needs besides the scene.
#include <algorithm>

#include "common.h"
#include "../camera.h"
#include "../renderer.h"
#include "../settings.h"

namespace appm::bindings {

using namespace nb::literals;

namespace {

void require_output(const char* what, const OutArray<float>& out, size_t height, size_t width, size_t channels) {
    bool ok = channels == 0 ? (out.ndim() == 2 && out.shape(0) == height && out.shape(1) == width)
                            : (out.ndim() == 3 && out.shape(0) == height && out.shape(1) == width &&
                               out.shape(2) == channels);
    if (!ok)
        throw std::invalid_argument(std::string(what) + ": out must be a C-contiguous float32 array of shape (" +
                                    std::to_string(height) + ", " + std::to_string(width) +
                                    (channels ? ", " + std::to_string(channels) : std::string()) + ")");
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

}  // namespace

void bind_renderer(nb::module_& m) {
    // The camera record's codes by name.
    nb::dict projections, sensor_fits;
    projections["PERSPECTIVE"] = static_cast<int>(Projection::Perspective);
    projections["ORTHOGRAPHIC"] = static_cast<int>(Projection::Orthographic);
    sensor_fits["AUTO"] = static_cast<int>(SensorFit::Auto);
    sensor_fits["HORIZONTAL"] = static_cast<int>(SensorFit::Horizontal);
    sensor_fits["VERTICAL"] = static_cast<int>(SensorFit::Vertical);
    m.attr("CAMERA_PROJECTIONS") = projections;
    m.attr("CAMERA_SENSOR_FITS") = sensor_fits;

    nb::class_<Camera>(m, "Camera")
        .def(
            "__init__",
            [](Camera* self, Array<uint8_t> record) {
                std::vector<CameraRecord> rows = records_of<CameraRecord>(record);
                if (rows.size() != 1)
                    throw std::invalid_argument("camera: expected one record, got " + std::to_string(rows.size()));
                new (self) Camera(rows[0]);
            },
            "record"_a)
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
        .def_rw("tile_stop_threshold", &Settings::tile_stop_threshold)
        .def_rw("error_estimate", &Settings::error_estimate)
        .def_rw("prompt_cancel", &Settings::prompt_cancel)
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
        .def_prop_ro("settings", [](const Renderer& r) { return r.settings(); })  // a copy: the renderer's own stay as made
        .def(
            "image",
            [](const Renderer& r, OutArray<float> out, bool bottom_up) {
                require_output("image", out, r.height(), r.width(), 4);
                nb::gil_scoped_release release;
                r.write_image(out.data(), bottom_up);
            },
            "out"_a, "bottom_up"_a = false)
        .def(
            "denoising_features",
            [](const Renderer& r, OutArray<float> albedo, OutArray<float> normal, int samples, bool bottom_up,
               int varying_samples) {
                require_output("albedo", albedo, r.height(), r.width(), 3);
                require_output("normal", normal, r.height(), r.width(), 3);
                nb::gil_scoped_release release;
                r.write_denoising_features(samples, varying_samples, albedo.data(), normal.data(), bottom_up);
            },
            "albedo"_a, "normal"_a, "samples"_a = 16, "bottom_up"_a = false, "varying_samples"_a = 0)
        .def(
            "data_passes",
            [](const Renderer& r, int samples, bool bottom_up, float alpha_threshold, float mist_start, float mist_depth,
               float mist_falloff, std::optional<OutArray<float>> depth, std::optional<OutArray<float>> position,
               std::optional<OutArray<float>> normal, std::optional<OutArray<float>> object_index,
               std::optional<OutArray<float>> material_index, std::optional<OutArray<float>> mist,
               std::optional<OutArray<float>> emission, std::optional<OutArray<float>> environment,
               int cryptomatte_levels, std::optional<OutArray<float>> cryptomatte_object,
               std::optional<OutArray<float>> cryptomatte_material, std::optional<OutArray<float>> cryptomatte_asset) {
                DataPassRequest q;
                q.samples = samples;
                q.bottom_up = bottom_up;
                q.alpha_threshold = alpha_threshold;
                q.mist_settings = {mist_start, mist_depth, mist_falloff};
                auto out = [&](const char* name, std::optional<OutArray<float>>& a, size_t channels) -> float* {
                    if (!a) return nullptr;
                    require_output(name, *a, r.height(), r.width(), channels);  // 0 channels: (height, width)
                    return a->data();
                };
                q.depth = out("depth", depth, 0);
                q.position = out("position", position, 3);
                q.normal = out("normal", normal, 3);
                q.object_index = out("object_index", object_index, 0);
                q.material_index = out("material_index", material_index, 0);
                q.mist = out("mist", mist, 0);
                q.emission = out("emission", emission, 3);
                q.environment = out("environment", environment, 3);
                if (cryptomatte_levels < 1) throw std::invalid_argument("data_passes: cryptomatte_levels must be at least 1");
                q.cryptomatte_levels = cryptomatte_levels;
                const size_t pairs = 2 * static_cast<size_t>(cryptomatte_levels);
                q.cryptomatte[kCryptomatteObject] = out("cryptomatte_object", cryptomatte_object, pairs);
                q.cryptomatte[kCryptomatteMaterial] = out("cryptomatte_material", cryptomatte_material, pairs);
                q.cryptomatte[kCryptomatteAsset] = out("cryptomatte_asset", cryptomatte_asset, pairs);
                nb::gil_scoped_release release;
                r.write_data_passes(q);
            },
            "samples"_a = 16, "bottom_up"_a = false, "alpha_threshold"_a = 0.5f, "mist_start"_a = 5.0f,
            "mist_depth"_a = 25.0f, "mist_falloff"_a = 2.0f, "depth"_a = nb::none(), "position"_a = nb::none(),
            "normal"_a = nb::none(), "object_index"_a = nb::none(), "material_index"_a = nb::none(),
            "mist"_a = nb::none(), "emission"_a = nb::none(), "environment"_a = nb::none(),
            "cryptomatte_levels"_a = 6, "cryptomatte_object"_a = nb::none(), "cryptomatte_material"_a = nb::none(),
            "cryptomatte_asset"_a = nb::none(),
            "Blender's data passes (Depth, Position, Normal, Object Index, Material Index, Mist), Emission and "
            "Environment into the arrays given, (height, width) or (height, width, 3) float32, and Cryptomatte's "
            "layers, (height, width, 2 * cryptomatte_levels): (id, coverage) pairs, most covering first; from "
            "`samples` camera paths per pixel.")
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
            d["photons_last_pass"] = s.photons_last_pass;
            d["probing"] = s.probing;
            d["tiles"] = s.tiles;
            d["tiles_lit"] = s.tiles_lit;
            d["tiles_stopped"] = s.tiles_stopped;
            d["tiles_planned_passes"] = s.tiles_planned_passes;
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
                pixels ? Renderer::state_bytes_per_pixel(r.settings()) : 0;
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

    m.def("state_bytes_per_pixel", [](const Settings& s) { return Renderer::state_bytes_per_pixel(s); },
          "settings"_a = Settings{},
          "Bytes a Renderer of these settings holds per pixel of its crop window (its "
          "stats()['state_bytes_per_pixel']): more with error_estimate, and with passes of more than PHOTON_BATCH "
          "photons or prompt_cancel.");
    m.attr("PHOTON_BATCH") = Renderer::kPhotonBatch;
    m.attr("MAX_PASSES") = kMaxPasses;
    m.def("tile_buffer_bytes",
          [](int width, int height, const Settings& s) { return Renderer::tile_buffer_bytes(width, height, s); },
          "width"_a, "height"_a, "settings"_a = Settings{},
          "Bytes of one thread's tile buffer (a pass's visible points, and their sums unless the pass keeps them per "
          "pixel, a few rows at a time) for an image of this size and these settings.");
}

}  // namespace appm::bindings
