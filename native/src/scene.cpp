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

Vec3 row3(const float* data, size_t row) { return {data[3 * row], data[3 * row + 1], data[3 * row + 2]}; }
Vec3 vec3(const float (&v)[3]) { return {v[0], v[1], v[2]}; }

void validate_images(const SceneInput& in) {
    require_finite("corner_uvs", in.corner_uvs, in.triangle_count, 6);
    size_t pixels = 0;
    for (size_t i = 0; i < in.image_count; ++i)
        pixels += static_cast<size_t>(in.images[i].width) * static_cast<size_t>(in.images[i].height);
    if (pixels != in.image_pixel_count)
        fail("image_pixels: the images' sizes add up to " + std::to_string(pixels) + " pixels, got " +
             std::to_string(in.image_pixel_count));
    require_finite("image_pixels", in.image_pixels, in.image_pixel_count, 3);
    if (in.image_pixels) require_non_negative("image_pixels", in.image_pixels, in.image_pixel_count, 3);
}

// Index rules read the row counts of the tables they refer to (RecordTable order).
std::array<size_t, kRecordTables> table_rows(const SceneInput& in) {
    return {0, in.material_count, in.lobe_count, in.light_count, in.texture_count, in.image_count, in.node_count};
}

void validate_materials(const SceneInput& in) {
    const std::array<size_t, kRecordTables> rows = table_rows(in);
    validate_records(in.materials, in.material_count, rows);
    validate_records(in.lobes, in.lobe_count, rows);
    for (size_t i = 0; i < in.material_count; ++i) {
        const MaterialRecord& m = in.materials[i];
        const bool emits = m.emission[0] > 0 || m.emission[1] > 0 || m.emission[2] > 0 || m.emission_texture >= 0;
        if (emits && (m.opacity < 1 || m.opacity_texture >= 0))
            fail("materials.opacity: index " + std::to_string(i) +
                 " emits, so it must be opaque (1, no opacity texture): light samples see an emitter whole");
    }
    for (size_t i = 0; i < in.material_count; ++i) {
        const int32_t opacity = in.materials[i].opacity_texture;
        // Cutouts are read where rays are traced (surface_visibility.h): from an image at the UV.
        if (opacity >= 0 && in.textures[opacity].image < 0)
            fail("materials.opacity_texture: index " + std::to_string(i) + " names texture " +
                 std::to_string(opacity) + ", a shader-node program: an opacity texture must be an image");
    }
    for (size_t i = 0; i < in.lobe_count; ++i) {
        const LobeRecord& lobe = in.lobes[i];
        const int32_t above = lobe.layer;
        if (above < 0) continue;
        if (static_cast<size_t>(above) >= in.lobe_count || in.lobes[above].material != lobe.material ||
            in.lobes[above].kind != static_cast<int>(LobeKind::Specular) ||
            lobe.kind != static_cast<int>(LobeKind::Diffuse))
            fail("lobes.layer: index " + std::to_string(i) +
                 " must name a Specular lobe of the same material above a Diffuse one, or be -1");
    }
    std::vector<int> per_material(in.material_count, 0);
    for (size_t i = 0; i < in.lobe_count; ++i)
        if (++per_material[in.lobes[i].material] > kMaxLobes)
            fail("lobes.material: material " + std::to_string(in.lobes[i].material) + " has more than " +
                 std::to_string(kMaxLobes) + " lobes");
}

void validate(const SceneInput& in) {
    require_finite("positions", in.positions, in.vertex_count, 3);
    require_index_below("triangles", in.triangles, in.triangle_count, 3, in.vertex_count, "vertex");
    require_index_below("triangle_material", in.triangle_material, in.triangle_count, 1, in.material_count,
                        "material");
    require_finite("corner_normals", in.corner_normals, in.triangle_count, 9);
    require_finite("corner_tangents", in.corner_tangents, in.triangle_count, 12);
    require_finite("corner_colors", in.corner_colors, in.triangle_count, 12);
    if (in.triangle_object)
        require_index_below("triangle_object", in.triangle_object, in.triangle_count, 1, in.object_count, "object");
    const std::array<size_t, kRecordTables> rows = table_rows(in);
    validate_records(in.objects, in.object_count, rows);
    validate_records(in.images, in.image_count, rows);
    validate_images(in);
    validate_records(in.textures, in.texture_count, rows);
    validate_records(in.nodes, in.node_count, rows);
    validate_programs(in.nodes, in.node_count, in.textures, in.texture_count, in.images, in.image_count);
    validate_materials(in);
    validate_records(in.lights, in.light_count, rows);
    validate_records(&in.world, 1, rows);
    if (in.world.texture >= 0 && in.textures[in.world.texture].image < 0)
        fail("world.texture: names texture " + std::to_string(in.world.texture) +
             ", a shader-node program: the world's Environment Texture must be an image");
}

// One lobe of the material's own kind (a scene without lobe records).
Lobe lobe_of_kind(const MaterialRecord& material) {
    Vec3 color = vec3(material.color);
    float roughness = material.roughness;
    Lobe l;
    switch (static_cast<MaterialKind>(material.kind)) {
        case MaterialKind::Diffuse: l.kind = LobeKind::Diffuse; break;
        case MaterialKind::Mirror: l.kind = LobeKind::Glossy; roughness = 0; break;
        case MaterialKind::Glass: l.kind = LobeKind::Glass; l.tint = color; break;
        case MaterialKind::Glossy: l.kind = LobeKind::Glossy; break;
        case MaterialKind::Metal: l.kind = LobeKind::Metal; l.tint = vec3(material.specular_tint); break;
    }
    l.color = color;
    l.alpha = alpha_of_roughness(roughness);
    l.ior = material.ior;
    return l;
}

std::vector<Material> build_materials(const SceneInput& in) {
    std::vector<Material> materials(in.material_count);
    for (size_t i = 0; i < in.material_count; ++i) materials[i].emission = vec3(in.materials[i].emission);
    if (!in.has_lobes) {
        for (size_t i = 0; i < in.material_count; ++i) {
            materials[i].lobes[0] = lobe_of_kind(in.materials[i]);
            materials[i].lobe_count = 1;
        }
    } else {
        std::vector<int> slot(in.lobe_count);  // each row's index within its material
        for (size_t r = 0; r < in.lobe_count; ++r) {
            const LobeRecord& row = in.lobes[r];
            Material& m = materials[row.material];
            slot[r] = m.lobe_count;
            Lobe& l = m.lobes[m.lobe_count++];
            l.kind = static_cast<LobeKind>(row.kind);
            l.weight = vec3(row.weight);
            l.color = vec3(row.color);
            l.tint = vec3(row.tint);
            l.alpha = alpha_of_roughness(row.roughness);
            if (l.kind == LobeKind::Diffuse) l.sigma = std::min(row.roughness, 1.0f);
            l.ior = row.ior;
            l.textured = static_cast<LobeTexture>(row.textured);
            l.mix = static_cast<MixPart>(row.mix);
            l.roughness_textured = row.roughness_textured != 0 && l.kind != LobeKind::Diffuse;
        }
        for (size_t r = 0; r < in.lobe_count; ++r)
            if (in.lobes[r].layer >= 0) materials[in.lobes[r].material].lobes[slot[r]].layer = slot[in.lobes[r].layer];
    }
    for (Material& m : materials)
        for (int k = 0; k < m.lobe_count; ++k) finish_lobe(m.lobes[k]);
    return materials;
}

}  // namespace

Material material_of_lobes(const LobeRecord* lobes, size_t count) {
    if (count == 0) fail("lobes: at least one lobe");
    const MaterialRecord material;
    SceneInput in;
    in.materials = &material;
    in.material_count = 1;
    in.has_lobes = true;
    in.lobes = lobes;
    in.lobe_count = count;
    validate_materials(in);
    return build_materials(in)[0];
}

Scene::Scene(const SceneInput& in) {
    validate(in);

    positions_.resize(in.vertex_count);
    for (size_t i = 0; i < in.vertex_count; ++i) positions_[i] = row3(in.positions, i);

    materials_ = build_materials(in);

    images_.resize(in.image_count);
    size_t pixel_offset = 0;
    for (size_t i = 0; i < in.image_count; ++i) {
        TextureImage& image = images_[i];
        image.width = in.images[i].width;
        image.height = in.images[i].height;
        image.srgb_encoded = in.images[i].srgb != 0;
        size_t floats = 3 * static_cast<size_t>(image.width) * image.height;
        image.rgb.assign(in.image_pixels + 3 * pixel_offset, in.image_pixels + 3 * pixel_offset + floats);
        pixel_offset += floats / 3;
    }
    textures_.resize(in.texture_count);
    for (size_t i = 0; i < in.texture_count; ++i) {
        const TextureRecord& row = in.textures[i];
        Texture& texture = textures_[i];
        texture.scale = vec3(row.scale);
        if (row.image < 0) continue;  // a program, built below (its Image nodes read the image textures)
        texture.image = &images_[row.image];
        texture.interpolation = static_cast<TextureInterpolation>(row.interpolation);
        texture.extension = static_cast<TextureExtension>(row.extension);
        std::copy(&row.uv_transform[0][0], &row.uv_transform[0][0] + 6, texture.uv_transform);
    }
    objects_.assign(in.objects, in.objects + in.object_count);
    for (const ObjectRecord& o : objects_) object_frames_.push_back(ObjectFrame::of(o));
    programs_.resize(in.texture_count);
    for (size_t i = 0; i < in.texture_count; ++i)
        if (in.textures[i].image < 0)
            programs_[i] = ShaderProgram(in.nodes, in.textures[i].first_node, in.textures[i].last_node, textures_,
                                         images_);
    if (in.texture_count > 0)
        for (size_t i = 0; i < in.material_count; ++i) {
            const MaterialRecord& m = in.materials[i];
            material_textures_.push_back(
                {m.color_texture, m.emission_texture, m.mix_texture, m.roughness_texture, m.normal_texture,
                 m.normal_first != 0});
        }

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
        if (in.triangle_object) triangle_object_.push_back(in.triangle_object[t]);
        geometric_normals_.push_back(n / doubled_area);
        if (in.corner_uvs) {
            std::array<float, 6> uv;
            std::copy(in.corner_uvs + 6 * t, in.corner_uvs + 6 * (t + 1), uv.begin());
            corner_uvs_.push_back(uv);
        }
        if (in.corner_tangents) {
            std::array<float, 12> tangent;
            std::copy(in.corner_tangents + 12 * t, in.corner_tangents + 12 * (t + 1), tangent.begin());
            corner_tangents_.push_back(tangent);
        }
        if (in.corner_colors) {
            std::array<float, 12> color;
            std::copy(in.corner_colors + 12 * t, in.corner_colors + 12 * (t + 1), color.begin());
            corner_colors_.push_back(color);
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
        emitters_.push_back(make_light_emitter(in.lights[i], bounds_));
        emitters_.back().aimed_power = aimed_photon_power(emitters_.back());
    }
    light_emitter_count_ = emitters_.size();
    for (size_t t = 0; t < triangles_.size(); ++t) {
        const Material& m = materials_[triangle_material_[t]];
        if (!m.emits()) continue;
        Vec3 radiance = m.emission;
        const int texture = material_textures_.empty() ? -1 : material_textures_[triangle_material_[t]].emission;
        if (texture >= 0) {
            const Vec3 mean = mean_over_triangle(t, texture);
            radiance = {std::max(mean.x, 0.0f), std::max(mean.y, 0.0f), std::max(mean.z, 0.0f)};
        }
        if (triangle_emitter_.empty()) triangle_emitter_.assign(triangles_.size(), -1);
        triangle_emitter_[t] = static_cast<int32_t>(emitters_.size());
        emitters_.push_back(make_triangle_emitter(positions_[triangles_[t][0]], positions_[triangles_[t][1]],
                                                      positions_[triangles_[t][2]], radiance));
    }
    world_radiance_ = vec3(in.world.color);
    world_camera_visible_ = in.world.camera_visible != 0;
    if (in.world.texture >= 0)
        environment_ = std::make_shared<const EnvironmentMap>(
            textures_[in.world.texture], static_cast<EnvironmentProjection>(in.world.projection),
            in.world.vector_transform);
    const Vec3 world_mean = environment_ ? environment_->mean_radiance() : world_radiance_;
    if (!is_black(world_mean) && !triangles_.empty()) {
        world_emitter_ = static_cast<int>(emitters_.size());
        emitters_.push_back(make_world_emitter(world_radiance_, bounds_, environment_));
    }
    distribution_ = std::make_unique<EmitterDistribution>(emitters_);
    light_tree_ = std::make_unique<LightTree>(emitters_);

    std::vector<MaterialVisibility> visibility(in.material_count);
    for (size_t i = 0; i < in.material_count; ++i) {
        const MaterialRecord& m = in.materials[i];
        material_pass_index_.push_back(m.pass_index);
        material_cryptomatte_.push_back(m.cryptomatte);
        visibility[i].kinds = static_cast<uint32_t>(m.visibility);
        visibility[i].opacity = m.opacity;
        if (m.opacity_texture >= 0) visibility[i].texture = &textures_[m.opacity_texture];
        if (!(m.visibility & kShadowRay)) has_shadowless_surfaces_ = true;
        if (m.holdout && holdout_.empty()) holdout_.assign(in.material_count, 0);
        if (m.holdout) holdout_[i] = 1;
    }
    visibility_ = SurfaceVisibility::of(std::move(visibility), triangle_material_.data(),
                                        corner_uvs_.empty() ? nullptr : corner_uvs_.data());

    std::vector<uint32_t> flat;
    flat.reserve(triangles_.size() * 3);
    for (const auto& tri : triangles_) flat.insert(flat.end(), tri.begin(), tri.end());
    embree_ = std::make_unique<EmbreeScene>(reinterpret_cast<const float*>(positions_.data()), positions_.size(),
                                            flat.data(), triangles_.size(), visibility_.get());
}

SurfacePoint Scene::surface_point(const RayHit& hit, Vec3 direction, bool camera_ray) const {
    SurfacePoint sp = surface_geometry(hit, direction);
    const uint32_t material = triangle_material_[hit.triangle];
    sp.emission = sp.material->emission;
    if (!material_textures_.empty()) {
        const MaterialTextures& reads = material_textures_[material];
        // The shading normal: a BSDF's own Normal last, since the other programs read the mesh's own normal as
        // Cycles' nodes read sd->N; a Displacement's bump first, since in Cycles it is sd->N (its Set Normal).
        auto map_normal = [&] {
            sp.smooth_normal = sp.shading_normal;
            sp.shading_normal =
                valid_shading_normal(texture_value(reads.normal, sp, direction, camera_ray), sp, direction);
            sp.mapped_normal = true;
        };
        if (reads.normal >= 0 && reads.normal_first) map_normal();
        if (reads.color >= 0) sp.color = texture_value(reads.color, sp, direction, camera_ray);
        // (A program may give a negative emission: the camera sees it, as in Cycles; the light it sends,
        // the triangle's mean, is kept non-negative where the emitters are built.)
        if (reads.emission >= 0) sp.emission = texture_value(reads.emission, sp, direction, camera_ray);
        // A colour on a float socket (the factor) is its luminance, as Blender converts it.
        if (reads.mix >= 0) sp.mix = std::clamp(luminance(texture_value(reads.mix, sp, direction, camera_ray)), 0.0f, 1.0f);
        if (reads.roughness >= 0)
            sp.roughness = std::clamp(luminance(texture_value(reads.roughness, sp, direction, camera_ray)), 0.0f, 1.0f);
        if (reads.normal >= 0 && !reads.normal_first) map_normal();
    }
    return sp;
}

Vec3 Scene::valid_shading_normal(Vec3 n, const SurfacePoint& sp, Vec3 direction) const {
    const float l = length(n);
    if (!(l > 0.0f) || !std::isfinite(l)) return sp.shading_normal;
    n = n / l;
    // Cycles' ensure_valid_specular_reflection, which it applies to glossy closures (the engine keeps
    // one normal a point: a material with any lobe but diffuse ones gets it): where the view's mirror
    // direction about n would go below the surface, n is raised towards the geometric normal until it
    // lies just above it.
    const Material& m = *sp.material;
    bool glossy = false;
    for (int i = 0; i < m.lobe_count; ++i) glossy = glossy || m.lobes[i].kind != LobeKind::Diffuse;
    if (!glossy) return n;
    const Vec3 ng = sp.facing_normal, wi = -direction;
    const Vec3 r = n * (2.0f * dot(n, wi)) - wi;
    const float iz = dot(wi, ng);
    const float threshold = std::min(0.9f * iz, 0.01f);
    if (dot(ng, r) >= threshold) return n;
    Vec3 x = n - ng * dot(n, ng);
    x = length(x) > 0.0f ? normalize(x) : n;
    const float ix = dot(wi, x);
    const float a = ix * ix + iz * iz, b = 2.0f * (a + iz * threshold), c = (threshold + iz) * (threshold + iz);
    const float root = std::sqrt(std::max(b * b - 4.0f * a * c, 0.0f));
    const float nz2 = ix < 0 ? 0.25f * (b + root) / a : 0.25f * (b - root) / a;
    return x * std::sqrt(std::max(1.0f - nz2, 0.0f)) + ng * std::sqrt(std::max(nz2, 0.0f));
}

SurfacePoint Scene::surface_geometry(const RayHit& hit, Vec3 direction) const {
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
    sp.barycentric[0] = hit.u;
    sp.barycentric[1] = hit.v;
    if (!corner_uvs_.empty()) {
        const UV at = uv_at(corner_uvs_[hit.triangle], hit.u, hit.v);
        sp.uv[0] = at.s;
        sp.uv[1] = at.t;
    }
    return sp;
}

Vec3 Scene::mean_over_triangle(uint32_t kept, int texture) const {
    constexpr int n = 8;
    Vec3 sum{0, 0, 0};
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            float a = (i + 0.5f) / n, b = (j + 0.5f) / n;
            if (a + b > 1) a = 1 - a, b = 1 - b;  // fold the square onto the triangle
            RayHit hit;
            hit.triangle = kept;
            hit.u = a;
            hit.v = b;
            // Seen head-on from the front (what a program's view-dependent nodes read).
            const Vec3 direction = -geometric_normals_[kept];
            sum += texture_value(texture, surface_geometry(hit, direction), direction);
        }
    }
    return sum / static_cast<float>(n * n);
}

Vec3 Scene::texture_value(int texture, const SurfacePoint& sp, Vec3 direction, bool camera_ray) const {
    const ShaderProgram& program = programs_[texture];
    if (program.size() == 0) return textures_[texture].sample(sp.uv[0], sp.uv[1]);
    ShadingContext at;
    at.uv[0] = sp.uv[0];
    at.uv[1] = sp.uv[1];
    at.position = sp.position;
    at.normal = sp.shading_normal;
    at.incoming = -direction;
    at.backfacing = dot(direction, sp.geometric_normal) > 0;
    at.camera_ray = camera_ray;
    if (program.reads_object() && !triangle_object_.empty()) at.object = &object_frames_[triangle_object_[sp.triangle]];
    if (program.reads_tangent()) {
        const uint32_t t = sp.triangle;
        at.base_normal = sp.geometric_normal;
        const uint32_t smooth = smooth_index_.empty() ? kFlat : smooth_index_[t];
        const float u = sp.barycentric[0], v = sp.barycentric[1], w = 1.0f - u - v;
        if (smooth != kFlat) {
            const auto& cn = corner_normals_[smooth];
            at.base_normal = cn[0] * w + cn[1] * u + cn[2] * v;
        }
        if (!corner_tangents_.empty()) {
            const auto& ct = corner_tangents_[t];
            at.tangent = Vec3{ct[0], ct[1], ct[2]} * w + Vec3{ct[4], ct[5], ct[6]} * u + Vec3{ct[8], ct[9], ct[10]} * v;
            at.tangent_sign = ct[3] * w + ct[7] * u + ct[11] * v;
            at.has_tangent = length(at.tangent) > 0.0f;  // a mesh without a UV map has none
        }
    }
    if (program.reads_bump()) bump_steps(at, sp);
    if (program.reads_triangle())
        for (int k = 0; k < 3; ++k) at.triangle[k] = &positions_[triangles_[sp.triangle][k]];
    if (program.reads_color_attribute() && !corner_colors_.empty()) {
        const auto& c = corner_colors_[sp.triangle];
        const float u = sp.barycentric[0], v = sp.barycentric[1], w = 1.0f - u - v;
        at.attribute_color = Vec3{c[0], c[1], c[2]} * w + Vec3{c[4], c[5], c[6]} * u + Vec3{c[8], c[9], c[10]} * v;
        at.attribute_alpha = c[3] * w + c[7] * u + c[11] * v;
    }
    // A program may divide by zero or overflow (Math's Exponent, a Tangent): such values read as 0,
    // so that no NaN or infinity reaches a colour, a photon or the image.
    Vec3 value = program.evaluate(at) * textures_[texture].scale;
    for (float* c : {&value.x, &value.y, &value.z})
        if (!std::isfinite(*c)) *c = 0.0f;
    return value;
}

void Scene::bump_steps(ShadingContext& at, const SurfacePoint& sp) const {
    // Steps short against the surface's features and long against float rounding at the point: 1e-4
    // (times the point's largest coordinate beyond 1), down to a hundredth of the triangle's longest edge
    // but not below a tenth of that. A Bump's differences are then its Height's gradient.
    const auto& corners = triangles_[sp.triangle];
    const Vec3 p0 = positions_[corners[0]], p1 = positions_[corners[1]], p2 = positions_[corners[2]];
    const float edge = std::fmax(length(p1 - p0), std::fmax(length(p2 - p1), length(p0 - p2)));
    const float reach = 1e-4f * std::fmax(1.0f, max_abs_component(sp.position));
    const float step = std::clamp(0.01f * edge, 0.1f * reach, reach);
    const Vec3 n = at.normal;
    const Vec3 helper = std::fabs(n.x) < 0.9f ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    const Vec3 first = normalize(cross(helper, n)), second = cross(n, first);
    at.bump_step[0] = first * step;
    at.bump_step[1] = second * step;
    at.bump_step_length = step;
    if (corner_uvs_.empty()) return;
    // The UV's gradient over the triangle's plane: g with g . e1 = du1 and g . e2 = du2 (likewise v).
    const auto& uv = corner_uvs_[sp.triangle];
    const Vec3 e1 = p1 - p0, e2 = p2 - p0;
    const float a = dot(e1, e1), b = dot(e1, e2), c = dot(e2, e2), det = a * c - b * b;
    if (!(std::fabs(det) > 0.0f)) return;
    for (int k = 0; k < 2; ++k) {
        const float d1 = uv[2 + k] - uv[k], d2 = uv[4 + k] - uv[k];
        const Vec3 gradient = e1 * ((c * d1 - b * d2) / det) + e2 * ((a * d2 - b * d1) / det);
        at.bump_uv_step[0][k] = dot(gradient, at.bump_step[0]);
        at.bump_uv_step[1][k] = dot(gradient, at.bump_step[1]);
    }
}

size_t Scene::texture_bytes() const {
    size_t bytes = 0;
    for (const TextureImage& image : images_) bytes += image.bytes();
    if (environment_) bytes += environment_->bytes();
    return bytes;
}

}  // namespace appm
