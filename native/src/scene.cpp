#include "scene.h"


#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace appm {

namespace {

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }

// Every value of a (rows, width) float array must be finite.
void require_finite(const char* name, const float* data, size_t rows, size_t width) {
    if (!data) return;
    for (size_t i = 0; i < rows * width; ++i)
        if (!std::isfinite(data[i]))
            fail(std::string(name) + ": value at index " + std::to_string(i / width) + " is not finite (" +
                 std::to_string(data[i]) + ")");
}

void require_non_negative(const char* name, const float* data, size_t rows, size_t width) {
    for (size_t i = 0; i < rows * width; ++i)
        if (data[i] < 0)
            fail(std::string(name) + ": value at index " + std::to_string(i / width) + " is negative (" +
                 std::to_string(data[i]) + ")");
}

void require_index_below(const char* name, const uint32_t* data, size_t rows, size_t width, size_t limit,
                         const char* what) {
    for (size_t i = 0; i < rows * width; ++i)
        if (data[i] >= limit)
            fail(std::string(name) + ": index " + std::to_string(i / width) + " refers to " + what + " " +
                 std::to_string(data[i]) + ", but there are only " + std::to_string(limit));
}

template <typename T>
void require_in_range(const char* name, const T* data, size_t rows, int lowest, int highest) {
    for (size_t i = 0; i < rows; ++i)
        if (static_cast<int>(data[i]) < lowest || static_cast<int>(data[i]) > highest)
            fail(std::string(name) + ": value at index " + std::to_string(i) + " is " +
                 std::to_string(static_cast<int>(data[i])) + ", expected " + std::to_string(lowest) + " to " +
                 std::to_string(highest));
}

Vec3 row3(const float* data, size_t row) { return {data[3 * row], data[3 * row + 1], data[3 * row + 2]}; }

void validate_textures(const SceneInput& in) {
    require_finite("corner_uvs", in.corner_uvs, in.triangle_count, 6);
    size_t pixels = 0;
    for (size_t i = 0; i < in.image_count; ++i) {
        const int32_t* info = in.image_info + 3 * i;
        if (info[0] < 1 || info[1] < 1)
            fail("image_info: image " + std::to_string(i) + " has size " + std::to_string(info[0]) + " x " +
                 std::to_string(info[1]) + ", expected at least 1 x 1");
        if (info[2] != 0 && info[2] != 1)
            fail("image_info: image " + std::to_string(i) + " has sRGB flag " + std::to_string(info[2]) +
                 ", expected 0 or 1");
        pixels += static_cast<size_t>(info[0]) * static_cast<size_t>(info[1]);
    }
    if (pixels != in.image_pixel_count)
        fail("image_pixels: the images' sizes add up to " + std::to_string(pixels) + " pixels, got " +
             std::to_string(in.image_pixel_count));
    require_finite("image_pixels", in.image_pixels, in.image_pixel_count, 3);
    if (in.image_pixels) require_non_negative("image_pixels", in.image_pixels, in.image_pixel_count, 3);
    if (in.texture_count > 0) {
        if (in.image_count == 0) fail("texture_image: there are textures but no images");
        require_in_range("texture_image", in.texture_image, in.texture_count, 0, static_cast<int>(in.image_count) - 1);
        require_in_range("texture_interpolation", in.texture_interpolation, in.texture_count, 0, 2);
        require_in_range("texture_extension", in.texture_extension, in.texture_count, 0, 2);
        require_finite("texture_uv_transform", in.texture_uv_transform, in.texture_count, 6);
        require_finite("texture_scale", in.texture_scale, in.texture_count, 3);
        require_non_negative("texture_scale", in.texture_scale, in.texture_count, 3);
    }
    const int last_texture = static_cast<int>(in.texture_count) - 1;
    if (in.material_color_texture)
        require_in_range("material_color_texture", in.material_color_texture, in.material_count, -1, last_texture);
    if (in.material_emission_texture)
        require_in_range("material_emission_texture", in.material_emission_texture, in.material_count, -1,
                         last_texture);
    if (in.material_mix_texture)
        require_in_range("material_mix_texture", in.material_mix_texture, in.material_count, -1, last_texture);
    if (in.material_roughness_texture)
        require_in_range("material_roughness_texture", in.material_roughness_texture, in.material_count, -1,
                         last_texture);
}

// Mean of a texture over a triangle with corner UVs: 8 x 8 stratified points.
// What an emissive textured triangle sends as photons and light samples; the
// camera sees its texture point by point.
Vec3 mean_over_triangle(const Texture& texture, const std::array<float, 6>& uv) {
    constexpr int n = 8;
    Vec3 sum{0, 0, 0};
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            float a = (i + 0.5f) / n, b = (j + 0.5f) / n;
            if (a + b > 1) a = 1 - a, b = 1 - b;  // fold the square onto the triangle
            float w = 1 - a - b;
            sum += texture.sample(uv[0] * w + uv[2] * a + uv[4] * b, uv[1] * w + uv[3] * a + uv[5] * b);
        }
    }
    return sum / static_cast<float>(n * n);
}

void validate(const SceneInput& in) {
    require_finite("positions", in.positions, in.vertex_count, 3);
    require_index_below("triangles", in.triangles, in.triangle_count, 3, in.vertex_count, "vertex");
    require_index_below("triangle_material", in.triangle_material, in.triangle_count, 1, in.material_count,
                        "material");
    require_finite("corner_normals", in.corner_normals, in.triangle_count, 9);
    require_in_range("material_kind", in.material_kind, in.material_count, 0, 4);
    require_finite("material_color", in.material_color, in.material_count, 3);
    require_non_negative("material_color", in.material_color, in.material_count, 3);
    require_finite("material_ior", in.material_ior, in.material_count, 1);
    for (size_t i = 0; i < in.material_count; ++i)
        if (!(in.material_ior[i] > 0))
            fail("material_ior: value at index " + std::to_string(i) + " must be positive");
    require_finite("material_emission", in.material_emission, in.material_count, 3);
    require_non_negative("material_emission", in.material_emission, in.material_count, 3);
    if (in.material_specular_tint) {
        require_finite("material_specular_tint", in.material_specular_tint, in.material_count, 3);
        require_non_negative("material_specular_tint", in.material_specular_tint, in.material_count, 3);
    }
    if (in.material_roughness) {
        require_finite("material_roughness", in.material_roughness, in.material_count, 1);
        require_non_negative("material_roughness", in.material_roughness, in.material_count, 1);
    }
    if (in.lobe_count) {
        require_in_range("lobe_material", in.lobe_material, in.lobe_count, 0, static_cast<int>(in.material_count) - 1);
        require_in_range("lobe_kind", in.lobe_kind, in.lobe_count, 0, kLobeKindCount - 1);
        for (const auto& [name, data] : {std::pair{"lobe_weight", in.lobe_weight}, {"lobe_color", in.lobe_color},
                                         {"lobe_tint", in.lobe_tint}}) {
            require_finite(name, data, in.lobe_count, 3);
            require_non_negative(name, data, in.lobe_count, 3);
        }
        require_finite("lobe_roughness", in.lobe_roughness, in.lobe_count, 1);
        require_non_negative("lobe_roughness", in.lobe_roughness, in.lobe_count, 1);
        require_finite("lobe_ior", in.lobe_ior, in.lobe_count, 1);
        if (in.lobe_textured) require_in_range("lobe_textured", in.lobe_textured, in.lobe_count, 0, 3);
        if (in.lobe_mix) require_in_range("lobe_mix", in.lobe_mix, in.lobe_count, 0, 2);
        if (in.lobe_roughness_textured)
            require_in_range("lobe_roughness_textured", in.lobe_roughness_textured, in.lobe_count, 0, 1);
        for (size_t i = 0; i < in.lobe_count; ++i) {
            if (!(in.lobe_ior[i] > 0)) fail("lobe_ior: value at index " + std::to_string(i) + " must be positive");
            int32_t above = in.lobe_layer[i];
            if (above < 0) continue;
            if (static_cast<size_t>(above) >= in.lobe_count || in.lobe_material[above] != in.lobe_material[i] ||
                in.lobe_kind[above] != static_cast<int>(LobeKind::Specular) ||
                in.lobe_kind[i] != static_cast<int>(LobeKind::Diffuse))
                fail("lobe_layer: index " + std::to_string(i) +
                     " must name a Specular lobe of the same material above a Diffuse one, or be -1");
        }
        std::vector<int> per_material(in.material_count, 0);
        for (size_t i = 0; i < in.lobe_count; ++i)
            if (++per_material[in.lobe_material[i]] > kMaxLobes)
                fail("lobe_material: material " + std::to_string(in.lobe_material[i]) + " has more than " +
                     std::to_string(kMaxLobes) + " lobes");
    }
    validate_textures(in);
    require_in_range("light_kind", in.light_kind, in.light_count, 0, 3);
    require_finite("light_matrix", in.light_matrix, in.light_count, 16);
    require_finite("light_strength", in.light_strength, in.light_count, 3);
    require_non_negative("light_strength", in.light_strength, in.light_count, 3);
    require_finite("light_radius", in.light_radius, in.light_count, 1);
    require_non_negative("light_radius", in.light_radius, in.light_count, 1);
    require_finite("light_spot_size", in.light_spot_size, in.light_count, 1);
    require_non_negative("light_spot_size", in.light_spot_size, in.light_count, 1);
    require_finite("light_spot_blend", in.light_spot_blend, in.light_count, 1);
    require_non_negative("light_spot_blend", in.light_spot_blend, in.light_count, 1);
    require_in_range("light_area_shape", in.light_area_shape, in.light_count, 0, 3);
    require_finite("light_area_size", in.light_area_size, in.light_count, 2);
    require_non_negative("light_area_size", in.light_area_size, in.light_count, 2);
    require_finite("light_sun_angle", in.light_sun_angle, in.light_count, 1);
    if (in.light_sun_angle) require_non_negative("light_sun_angle", in.light_sun_angle, in.light_count, 1);
    require_finite("world_color", in.world_color, 3, 1);  // a single colour: name the channel
    require_non_negative("world_color", in.world_color, 3, 1);
}

// One lobe per material from the material_kind array.
Lobe lobe_of_kind(const SceneInput& in, size_t i) {
    Vec3 color = row3(in.material_color, i);
    float roughness = in.material_roughness ? in.material_roughness[i] : 0.0f;
    Lobe l;
    switch (static_cast<MaterialKind>(in.material_kind[i])) {
        case MaterialKind::Diffuse: l.kind = LobeKind::Diffuse; break;
        case MaterialKind::Mirror: l.kind = LobeKind::Glossy; roughness = 0; break;
        case MaterialKind::Glass: l.kind = LobeKind::Glass; l.tint = color; break;
        case MaterialKind::Glossy: l.kind = LobeKind::Glossy; break;
        case MaterialKind::Metal:
            l.kind = LobeKind::Metal;
            l.tint = in.material_specular_tint ? row3(in.material_specular_tint, i) : Vec3{1, 1, 1};
            break;
    }
    l.color = color;
    l.alpha = std::clamp(roughness, 0.0f, 1.0f) * std::clamp(roughness, 0.0f, 1.0f);
    l.ior = in.material_ior[i];
    return l;
}

std::vector<Material> build_materials(const SceneInput& in) {
    std::vector<Material> materials(in.material_count);
    for (size_t i = 0; i < in.material_count; ++i) materials[i].emission = row3(in.material_emission, i);
    if (!in.lobe_count) {
        for (size_t i = 0; i < in.material_count; ++i) {
            materials[i].lobes[0] = lobe_of_kind(in, i);
            materials[i].lobe_count = 1;
        }
    } else {
        std::vector<int> slot(in.lobe_count);  // each row's index within its material
        for (size_t r = 0; r < in.lobe_count; ++r) {
            Material& m = materials[in.lobe_material[r]];
            slot[r] = m.lobe_count;
            Lobe& l = m.lobes[m.lobe_count++];
            l.kind = static_cast<LobeKind>(in.lobe_kind[r]);
            l.weight = row3(in.lobe_weight, r);
            l.color = row3(in.lobe_color, r);
            l.tint = row3(in.lobe_tint, r);
            float roughness = std::min(in.lobe_roughness[r], 1.0f);
            l.alpha = roughness * roughness;
            if (l.kind == LobeKind::Diffuse) l.sigma = roughness;
            l.ior = in.lobe_ior[r];
            l.textured = in.lobe_textured ? static_cast<LobeTexture>(in.lobe_textured[r]) : LobeTexture::None;
            l.mix = in.lobe_mix ? static_cast<MixPart>(in.lobe_mix[r]) : MixPart::None;
            l.roughness_textured = in.lobe_roughness_textured && in.lobe_roughness_textured[r] != 0 &&
                                   l.kind != LobeKind::Diffuse;
        }
        for (size_t r = 0; r < in.lobe_count; ++r)
            if (in.lobe_layer[r] >= 0) materials[in.lobe_material[r]].lobes[slot[r]].layer = slot[in.lobe_layer[r]];
    }
    for (Material& m : materials)
        for (int k = 0; k < m.lobe_count; ++k) finish_lobe(m.lobes[k]);
    return materials;
}

}  // namespace

Scene::Scene(const SceneInput& in) {
    validate(in);

    positions_.resize(in.vertex_count);
    for (size_t i = 0; i < in.vertex_count; ++i) positions_[i] = row3(in.positions, i);

    materials_ = build_materials(in);

    images_.resize(in.image_count);
    size_t pixel_offset = 0;
    for (size_t i = 0; i < in.image_count; ++i) {
        TextureImage& image = images_[i];
        image.width = in.image_info[3 * i];
        image.height = in.image_info[3 * i + 1];
        image.srgb_encoded = in.image_info[3 * i + 2] != 0;
        size_t floats = 3 * static_cast<size_t>(image.width) * image.height;
        image.rgb.assign(in.image_pixels + 3 * pixel_offset, in.image_pixels + 3 * pixel_offset + floats);
        pixel_offset += floats / 3;
    }
    textures_.resize(in.texture_count);
    for (size_t i = 0; i < in.texture_count; ++i) {
        Texture& texture = textures_[i];
        texture.image = &images_[in.texture_image[i]];
        texture.interpolation = static_cast<TextureInterpolation>(in.texture_interpolation[i]);
        texture.extension = static_cast<TextureExtension>(in.texture_extension[i]);
        std::copy(in.texture_uv_transform + 6 * i, in.texture_uv_transform + 6 * (i + 1), texture.uv_transform);
        texture.scale = row3(in.texture_scale, i);
    }
    if (in.material_color_texture)
        material_color_texture_.assign(in.material_color_texture, in.material_color_texture + in.material_count);
    if (in.material_emission_texture)
        material_emission_texture_.assign(in.material_emission_texture,
                                          in.material_emission_texture + in.material_count);
    if (in.material_mix_texture)
        material_mix_texture_.assign(in.material_mix_texture, in.material_mix_texture + in.material_count);
    if (in.material_roughness_texture)
        material_roughness_texture_.assign(in.material_roughness_texture,
                                           in.material_roughness_texture + in.material_count);

    // Keep triangles with a non-zero area; their normals follow the winding.
    Vec3 lower{INFINITY, INFINITY, INFINITY}, upper{-INFINITY, -INFINITY, -INFINITY};
    for (size_t t = 0; t < in.triangle_count; ++t) {
        std::array<uint32_t, 3> v{in.triangles[3 * t], in.triangles[3 * t + 1], in.triangles[3 * t + 2]};
        Vec3 a = positions_[v[0]], b = positions_[v[1]], c = positions_[v[2]];
        Vec3 n = cross(b - a, c - a);
        float doubled_area = length(n);
        if (!(doubled_area > 0) || !std::isfinite(doubled_area)) {
            ++dropped_;
            continue;
        }
        triangles_.push_back(v);
        original_index_.push_back(static_cast<uint32_t>(t));
        triangle_material_.push_back(in.triangle_material[t]);
        geometric_normals_.push_back(n / doubled_area);
        if (in.corner_uvs) {
            std::array<float, 6> uv;
            std::copy(in.corner_uvs + 6 * t, in.corner_uvs + 6 * (t + 1), uv.begin());
            corner_uvs_.push_back(uv);
        }
        if (in.corner_normals) {
            Vec3 face = n / doubled_area;
            std::array<Vec3, 3> corners;
            bool flat = true;
            for (int k = 0; k < 3; ++k) {
                Vec3 cn = normalize(row3(in.corner_normals, 3 * t + k));
                corners[k] = length(cn) > 0 ? cn : face;
                flat = flat && dot(corners[k], face) > 1.0f - 1e-6f;
            }
            smooth_index_.push_back(flat ? kFlat : static_cast<uint32_t>(corner_normals_.size()));
            if (!flat) corner_normals_.push_back(corners);
        }
        for (Vec3 p : {a, b, c}) {
            lower = {std::min(lower.x, p.x), std::min(lower.y, p.y), std::min(lower.z, p.z)};
            upper = {std::max(upper.x, p.x), std::max(upper.y, p.y), std::max(upper.z, p.z)};
        }
    }

    if (!triangles_.empty()) {
        bounds_.center = (lower + upper) * 0.5f;
        bounds_.radius = std::max(0.5f * length(upper - lower), 1e-30f);
        offset_floor_ = 1e-3f * bounds_.radius;
    } else {
        bounds_.center = {0, 0, 0};
        bounds_.radius = 1.0f;
    }
    // Sun and world photons start on a disk covering the geometry's bounding
    // sphere: a photon matters only where it can hit geometry.

    for (size_t i = 0; i < in.light_count; ++i) {
        LightInput light;
        light.kind = static_cast<LightKind>(in.light_kind[i]);
        std::copy(in.light_matrix + 16 * i, in.light_matrix + 16 * (i + 1), light.matrix);
        light.strength = row3(in.light_strength, i);
        light.normalize = in.light_normalize[i];
        light.radius = in.light_radius[i];
        light.soft_falloff = in.light_soft_falloff[i];
        light.spot_size = in.light_spot_size[i];
        light.spot_blend = in.light_spot_blend[i];
        light.area_shape = static_cast<AreaShape>(in.light_area_shape[i]);
        light.area_size_x = in.light_area_size[2 * i];
        light.area_size_y = in.light_area_size[2 * i + 1];
        light.sun_angle = in.light_sun_angle ? in.light_sun_angle[i] : 0.0f;
        emitters_.push_back(make_light_emitter(light, bounds_));
        emitters_.back().aimed_power = aimed_photon_power(emitters_.back());
    }
    light_emitter_count_ = emitters_.size();
    for (size_t t = 0; t < triangles_.size(); ++t) {
        const Material& m = materials_[triangle_material_[t]];
        if (!m.emits()) continue;
        Vec3 radiance = m.emission;
        const int texture = material_emission_texture_.empty() ? -1 : material_emission_texture_[triangle_material_[t]];
        if (texture >= 0)
            radiance = mean_over_triangle(textures_[texture], corner_uvs_.empty() ? std::array<float, 6>{} : corner_uvs_[t]);
        if (triangle_emitter_.empty()) triangle_emitter_.assign(triangles_.size(), -1);
        triangle_emitter_[t] = static_cast<int32_t>(emitters_.size());
        emitters_.push_back(make_triangle_emitter(positions_[triangles_[t][0]], positions_[triangles_[t][1]],
                                                      positions_[triangles_[t][2]], radiance));
    }
    world_radiance_ = {in.world_color[0], in.world_color[1], in.world_color[2]};
    if (!is_black(world_radiance_) && !triangles_.empty()) {
        world_emitter_ = static_cast<int>(emitters_.size());
        emitters_.push_back(make_world_emitter(world_radiance_, bounds_));
    }
    distribution_ = std::make_unique<EmitterDistribution>(emitters_);
    light_tree_ = std::make_unique<LightTree>(emitters_);

    std::vector<uint32_t> flat;
    flat.reserve(triangles_.size() * 3);
    for (const auto& tri : triangles_) flat.insert(flat.end(), tri.begin(), tri.end());
    embree_ = std::make_unique<EmbreeScene>(reinterpret_cast<const float*>(positions_.data()), positions_.size(),
                                            flat.data(), triangles_.size());
}

SurfacePoint Scene::surface_point(const RayHit& hit, Vec3 direction) const {
    const auto& tri = triangles_[hit.triangle];
    float w = 1.0f - hit.u - hit.v;
    SurfacePoint sp;
    // Interpolating the vertices is more precise than origin + t * direction.
    sp.position = positions_[tri[0]] * w + positions_[tri[1]] * hit.u + positions_[tri[2]] * hit.v;
    Vec3 ng = geometric_normals_[hit.triangle];
    sp.geometric_normal = ng;
    sp.facing_normal = dot(ng, direction) < 0 ? ng : -ng;
    const uint32_t smooth = smooth_index_.empty() ? kFlat : smooth_index_[hit.triangle];
    if (smooth != kFlat) {
        const auto& cn = corner_normals_[smooth];
        Vec3 ns = normalize(cn[0] * w + cn[1] * hit.u + cn[2] * hit.v);
        sp.shading_normal = dot(ns, sp.facing_normal) < 0 ? -ns : ns;
    } else {
        sp.shading_normal = sp.facing_normal;
    }
    const uint32_t material = triangle_material_[hit.triangle];
    sp.material = &materials_[material];
    sp.triangle = hit.triangle;
    if (!corner_uvs_.empty()) {
        const auto& uv = corner_uvs_[hit.triangle];
        sp.uv[0] = uv[0] * w + uv[2] * hit.u + uv[4] * hit.v;
        sp.uv[1] = uv[1] * w + uv[3] * hit.u + uv[5] * hit.v;
    }
    sp.emission = sp.material->emission;
    if (!textures_.empty()) {
        const int color_texture = material_color_texture_.empty() ? -1 : material_color_texture_[material];
        const int emission_texture = material_emission_texture_.empty() ? -1 : material_emission_texture_[material];
        if (color_texture >= 0) sp.color = textures_[color_texture].sample(sp.uv[0], sp.uv[1]);
        if (emission_texture >= 0) sp.emission = textures_[emission_texture].sample(sp.uv[0], sp.uv[1]);
        const int mix_texture = material_mix_texture_.empty() ? -1 : material_mix_texture_[material];
        // A colour on a float socket (the factor) is its luminance, as Blender converts it.
        if (mix_texture >= 0)
            sp.mix = std::clamp(luminance(textures_[mix_texture].sample(sp.uv[0], sp.uv[1])), 0.0f, 1.0f);
        const int roughness_texture = material_roughness_texture_.empty() ? -1 : material_roughness_texture_[material];
        if (roughness_texture >= 0)
            sp.roughness =
                std::clamp(luminance(textures_[roughness_texture].sample(sp.uv[0], sp.uv[1])), 0.0f, 1.0f);
    }
    return sp;
}

size_t Scene::texture_bytes() const {
    size_t bytes = 0;
    for (const TextureImage& image : images_) bytes += image.bytes();
    return bytes;
}

}  // namespace appm
