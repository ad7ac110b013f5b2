#include "cutouts.h"

#include <algorithm>

namespace appm {

std::unique_ptr<Cutouts> Cutouts::of(std::vector<CutoutMaterial> materials, const uint32_t* triangle_material,
                                     const std::array<float, 6>* corner_uvs) {
    if (std::none_of(materials.begin(), materials.end(), [](const CutoutMaterial& m) { return m.cuts(); }))
        return nullptr;
    return std::unique_ptr<Cutouts>(new Cutouts(std::move(materials), triangle_material, corner_uvs));
}

float Cutouts::opacity(uint32_t triangle, float u, float v) const {
    const CutoutMaterial& m = materials_[triangle_material_[triangle]];
    if (!m.texture) return m.opacity;
    float s = 0, t = 0;
    if (corner_uvs_) {
        const std::array<float, 6>& uv = corner_uvs_[triangle];
        const float w = 1.0f - u - v;
        s = uv[0] * w + uv[2] * u + uv[4] * v;
        t = uv[1] * w + uv[3] * u + uv[5] * v;
    }
    // A colour on a float socket is its luminance, as Blender converts it.
    return std::clamp(luminance(m.texture->sample(s, t)), 0.0f, 1.0f);
}

}  // namespace appm
