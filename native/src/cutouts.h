// Alpha cutouts: each material's opacity, the probability that a ray stops
// at its surface (Blender's Principled Alpha, or the factor of a Mix Shader
// beside a white Transparent BSDF), a constant or a texture read at the hit's
// UV. The Embree scene lets rays through by it (embree_scene.h), so camera
// rays, photons and shadow rays alike see leaves, not their rectangles.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "embree_scene.h"
#include "texture.h"

namespace appm {

struct CutoutMaterial {
    float opacity = 1;                // without a texture
    const Texture* texture = nullptr;  // its luminance, clamped to [0, 1], per point
    bool cuts() const { return texture != nullptr || opacity < 1; }
};

class Cutouts final : public SurfaceOpacity {
public:
    // Null when no material cuts (the Embree scene then runs no filter).
    // Reads the scene's per-triangle material and corner UVs (the buffers
    // are kept, not copied: they must outlive this; corner_uvs may be null).
    static std::unique_ptr<Cutouts> of(std::vector<CutoutMaterial> materials, const uint32_t* triangle_material,
                                       const std::array<float, 6>* corner_uvs);
    float opacity(uint32_t triangle, float u, float v) const override;

private:
    Cutouts(std::vector<CutoutMaterial> materials, const uint32_t* triangle_material,
            const std::array<float, 6>* corner_uvs)
        : materials_(std::move(materials)), triangle_material_(triangle_material), corner_uvs_(corner_uvs) {}
    std::vector<CutoutMaterial> materials_;
    const uint32_t* triangle_material_;
    const std::array<float, 6>* corner_uvs_;
};

}  // namespace appm
