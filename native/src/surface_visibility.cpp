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
    const UV at = corner_uvs_ ? uv_at(corner_uvs_[triangle], u, v) : UV{};
    // A colour on a float socket is its luminance, as Blender converts it.
    return m.opacity * std::clamp(luminance(m.texture->sample(at.s, at.t)), 0.0f, 1.0f);
}

}  // namespace appm
