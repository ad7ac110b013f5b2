#include "surface_visibility.h"

#include <algorithm>

namespace appm {

std::unique_ptr<SurfaceVisibility> SurfaceVisibility::of(std::vector<MaterialVisibility> materials,
                                                         const uint32_t* triangle_material,
                                                         const std::array<float, 6>* corner_uvs) {
    if (std::none_of(materials.begin(), materials.end(), [](const MaterialVisibility& m) { return m.filters(); }))
        return nullptr;
    return std::unique_ptr<SurfaceVisibility>(
        new SurfaceVisibility(std::move(materials), triangle_material, corner_uvs));
}

float SurfaceVisibility::opacity(uint32_t triangle, float u, float v) const {
    const MaterialVisibility& m = materials_[triangle_material_[triangle]];
    if (!m.texture) return m.opacity;
    float s = 0, t = 0;
    if (corner_uvs_) {
        const std::array<float, 6>& uv = corner_uvs_[triangle];
        const float w = 1.0f - u - v;
        s = uv[0] * w + uv[2] * u + uv[4] * v;
        t = uv[1] * w + uv[3] * u + uv[5] * v;
    }
    // A colour on a float socket is its luminance, as Blender converts it.
    return m.opacity * std::clamp(luminance(m.texture->sample(s, t)), 0.0f, 1.0f);
}

}  // namespace appm
