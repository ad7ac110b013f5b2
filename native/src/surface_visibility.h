// What rays see a surface: the kinds of ray that hit it (Blender's Object >
// Visibility: Camera, Diffuse, Glossy, Transmission, Shadow) and its opacity,
// the probability that a ray stops at it (alpha cutouts: Blender's Principled
// Alpha, or the factor of a Mix Shader beside a white Transparent BSDF), a
// constant or times a texture read at the hit's UV. Both are a material
// row's (the export gives each object visibility its own row). The Embree
// scene lets rays through by them (embree_scene.h), so camera rays, photons
// and shadow rays alike see leaves, not their rectangles.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "embree_scene.h"
#include "texture.h"

namespace appm {

struct MaterialVisibility {
    uint32_t kinds = kAnyRay;        // RayKind bits of the rays that hit it
    float opacity = 1;                 // without a texture
    const Texture* texture = nullptr;  // times its luminance, clamped to [0, 1], per point
    bool cuts() const { return texture != nullptr || opacity < 1; }
    bool filters() const { return cuts() || kinds != kAnyRay; }
};

class SurfaceVisibility final : public HitFilter {
public:
    // Null when every material is hit by every ray (the Embree scene then
    // runs no filter). Reads the scene's per-triangle material and corner
    // UVs (the buffers are kept, not copied: they must outlive this;
    // corner_uvs may be null).
    static std::unique_ptr<SurfaceVisibility> of(std::vector<MaterialVisibility> materials,
                                                 const uint32_t* triangle_material,
                                                 const std::array<float, 6>* corner_uvs);
    uint32_t kinds(uint32_t triangle) const override { return materials_[triangle_material_[triangle]].kinds; }
    float opacity(uint32_t triangle, float u, float v) const override;

private:
    SurfaceVisibility(std::vector<MaterialVisibility> materials, const uint32_t* triangle_material,
                      const std::array<float, 6>* corner_uvs)
        : materials_(std::move(materials)), triangle_material_(triangle_material), corner_uvs_(corner_uvs) {}
    std::vector<MaterialVisibility> materials_;
    const uint32_t* triangle_material_;
    const std::array<float, 6>* corner_uvs_;
};

}  // namespace appm
