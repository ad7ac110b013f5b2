// The world's Environment Texture, as Cycles evaluates it: the direction a
// ray leaves the scene in, through the Vector's affine map (Mapping nodes),
// projected onto the image (equirectangular or mirror ball) and read with
// the node's interpolation, Repeat extension and colour space; the
// texture's scale is the Background Strength.
//
// Light samples and world photons take their directions from a density that
// follows the radiance: piecewise constant over cells of equal latitude and
// longitude extent in world directions, uniform in solid angle within a
// cell (pbrt-v4's ImageInfiniteLight samples the image's own grid with the
// sine term; here the grid is over world directions, so that any Mapping
// rotation and the mirror ball are sampled the same way). A cell's weight is
// the largest mean luminance of it and its neighbours, at a few points each.
// One direction in a thousand is drawn uniformly over the sphere instead
// (defensive sampling): every direction keeps a density of at least 0.001 /
// 4 pi, however faint beside a sun (the float tables give a cell 10^-8 of a
// row no interval), so that estimates by these samples alone (photons) stay
// unbiased where the cells' points saw no light.
#pragma once
#include <cstddef>
#include <vector>

#include "sampler.h"
#include "texture.h"
#include "vec3.h"

namespace appm {

enum class EnvironmentProjection : int { Equirectangular = 0, MirrorBall = 1 };

class EnvironmentMap {
public:
    // `texture` must outlive the map (its image is the scene's).
    EnvironmentMap(const Texture& texture, EnvironmentProjection projection, const float vector_transform[3][4]);

    // The radiance arriving from `direction` (unit, world space, pointing away from the scene).
    Vec3 radiance(Vec3 direction) const;
    // A direction by the density, and its solid-angle pdf (> 0).
    Vec3 sample(Sample2 s, float& pdf) const;
    // The solid-angle density of sample() at `direction`.
    float pdf(Vec3 direction) const;
    // The radiance averaged over the sphere of directions (RGB), from the cells' points.
    Vec3 mean_radiance() const { return mean_radiance_; }
    int rows() const { return rows_; }
    int columns() const { return columns_; }
    size_t bytes() const {
        return (row_cdf_.capacity() + column_cdf_.capacity() + row_solid_angle_.capacity()) * sizeof(float);
    }

    // The image coordinates (u, v) a direction reads, after the vector transform (for tests).
    void image_coordinates(Vec3 direction, float& u, float& v) const;

private:
    float cell_pdf(int row, int column) const;  // the solid-angle density in a cell
    void cell_of(Vec3 direction, int& row, int& column) const;

    Texture texture_;
    EnvironmentProjection projection_;
    float transform_[3][4];
    int rows_ = 0, columns_ = 0;  // cells: rows over the polar angle from +Z, columns over the azimuth
    std::vector<float> row_cdf_;     // rows_ + 1
    std::vector<float> column_cdf_;  // per row, columns_ + 1
    std::vector<float> row_solid_angle_;  // of each cell of a row
    Vec3 mean_radiance_;
};

}  // namespace appm
