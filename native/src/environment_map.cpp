#include "environment_map.h"

#include "bsdf.h"  // sample_uniform_sphere

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace appm {

namespace {

// Cells over the azimuth: four per texel of the image's circumference, within these
// bounds. A cell's radiance varies inside it (a sun's rim, Linear interpolation),
// and that is the light samples' noise: a sun 1.5 degrees in radius in a 512-wide
// map gave 0.59 relative deviation per sample with a cell per texel, 0.41 with two,
// 0.37 with four (0.34 if nothing varied inside the cells). 2048 x 1024 cells hold
// 8.4 MB of tables.
constexpr int kCellsPerTexel = 4;
constexpr int kFewestColumns = 32, kMostColumns = 2048;
// Radiance points per cell side: one per two texels (a Linear read between 2 x 2
// texels is their mean), up to four.
constexpr int kMostPointsPerSide = 4;
// The share of directions drawn uniformly over the sphere (see the header).
constexpr float kUniformShare = 0.001f;

Vec3 direction_of(double cos_theta, double phi) {
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
    return {static_cast<float>(sin_theta * std::cos(phi)), static_cast<float>(sin_theta * std::sin(phi)),
            static_cast<float>(cos_theta)};
}

// The index of the interval of a cumulative table (first entry 0, last 1) holding u, and u's place in it.
int find_interval(const float* cdf, int count, float u, float& within) {
    const float* at = std::upper_bound(cdf, cdf + count + 1, u);
    int i = std::clamp(static_cast<int>(at - cdf) - 1, 0, count - 1);
    const float width = cdf[i + 1] - cdf[i];
    within = width > 0 ? std::clamp((u - cdf[i]) / width, 0.0f, 0.99999994f) : 0.5f;
    return i;
}

// Cumulative sums of weights, scaled to end at exactly 1 (doubles summed, floats kept).
void cumulative(const double* weights, int count, float* out) {
    double total = 0;
    for (int i = 0; i < count; ++i) total += weights[i];
    double sum = 0;
    out[0] = 0;
    for (int i = 0; i < count; ++i) {
        sum += weights[i];
        out[i + 1] = total > 0 ? static_cast<float>(sum / total) : static_cast<float>(i + 1) / count;
    }
    out[count] = 1.0f;
}

}  // namespace

EnvironmentMap::EnvironmentMap(const Texture& texture, EnvironmentProjection projection,
                               const float vector_transform[3][4])
    : texture_(texture), projection_(projection) {
    std::copy(&vector_transform[0][0], &vector_transform[0][0] + 12, &transform_[0][0]);
    const int width = texture.image ? texture.image->width : 1;
    const int height = texture.image ? texture.image->height : 1;
    // A mirror ball spreads the sphere's circumference over about twice its width.
    const int around = projection == EnvironmentProjection::MirrorBall ? 2 * std::max(width, height) : width;
    columns_ = std::clamp(kCellsPerTexel * around, kFewestColumns, kMostColumns);
    rows_ = columns_ / 2;
    const int side = std::clamp((around + 2 * columns_ - 1) / (2 * columns_), 1, kMostPointsPerSide);

    // The radiance at a point of the grid. Without a transform an equirectangular map's
    // cells line up with its image: (u, v) straight from the angles, no trigonometry
    // per point (a 4096-wide map's tables then build in a third of the time).
    bool identity = projection == EnvironmentProjection::Equirectangular;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) identity = identity && transform_[r][c] == (r == c ? 1.0f : 0.0f);
    auto radiance_at = [&](double cos_theta, double phi) {
        if (identity)
            return texture_.sample(static_cast<float>(0.5 - phi / (2.0 * kPiD)),
                                   static_cast<float>(1.0 - std::acos(std::clamp(cos_theta, -1.0, 1.0)) / kPiD));
        return radiance(direction_of(cos_theta, phi));
    };

    // Mean luminance and RGB of each cell, at side x side points uniform in solid angle.
    const size_t cells = static_cast<size_t>(rows_) * columns_;
    std::vector<double> cell_luminance(cells);
    std::vector<Vec3d> cell_rgb(cells);
    tbb::parallel_for(tbb::blocked_range<int>(0, rows_), [&](const tbb::blocked_range<int>& r) {
        for (int i = r.begin(); i != r.end(); ++i) {
            const double cos_top = std::cos(kPiD * i / rows_), cos_bottom = std::cos(kPiD * (i + 1) / rows_);
            for (int j = 0; j < columns_; ++j) {
                Vec3d sum{0, 0, 0};
                for (int a = 0; a < side; ++a)
                    for (int b = 0; b < side; ++b) {
                        const double cos_theta = cos_top + (cos_bottom - cos_top) * (a + 0.5) / side;
                        const double phi = 2.0 * kPiD * (j + (b + 0.5) / side) / columns_;
                        const Vec3 value = radiance_at(cos_theta, phi);
                        sum.x += value.x, sum.y += value.y, sum.z += value.z;
                    }
                const double points = static_cast<double>(side) * side;
                const size_t c = static_cast<size_t>(i) * columns_ + j;
                cell_rgb[c] = {sum.x / points, sum.y / points, sum.z / points};
                cell_luminance[c] = luminance(cell_rgb[c].x, cell_rgb[c].y, cell_rgb[c].z);
            }
        }
    });
    // The sphere's mean, each cell by its solid angle (2 pi (cos_top - cos_bottom) / columns).
    Vec3d mean{0, 0, 0};
    std::vector<double> solid_angle(rows_);
    for (int i = 0; i < rows_; ++i) {
        solid_angle[i] = 2.0 * kPiD * (std::cos(kPiD * i / rows_) - std::cos(kPiD * (i + 1) / rows_)) / columns_;
        for (int j = 0; j < columns_; ++j) {
            const Vec3d& c = cell_rgb[static_cast<size_t>(i) * columns_ + j];
            mean.x += c.x * solid_angle[i], mean.y += c.y * solid_angle[i], mean.z += c.z * solid_angle[i];
        }
    }
    const double inv_sphere = 1.0 / (4.0 * kPiD);
    mean_radiance_ = {static_cast<float>(mean.x * inv_sphere), static_cast<float>(mean.y * inv_sphere),
                      static_cast<float>(mean.z * inv_sphere)};

    // Probability of a cell: its luminance times its solid angle; where a cell spans more than
    // half a texel, the largest luminance of it and its 8 neighbours (the azimuth wraps). A Linear
    // read reaches half a texel beyond a texel, so such a cell beside a sun is lit at its edge while
    // its own points see the sky: weighted by those points alone, maps whose cells are no finer than
    // their texels (from 2048 wide) gave light samples and photons thousands of times their mean.
    // Finer cells keep their own (their neighbours' maximum raised a 512-wide map's deviation per
    // sample from 0.37 to 0.47). measure.world_map_noise prints both per width.
    const int reach = columns_ < 2 * around ? 1 : 0;
    std::vector<double> weights(cells), row_weights(rows_);
    for (int i = 0; i < rows_; ++i) {
        double row = 0;
        for (int j = 0; j < columns_; ++j) {
            double largest = 0;
            for (int di = std::max(i - reach, 0); di <= std::min(i + reach, rows_ - 1); ++di)
                for (int dj = -reach; dj <= reach; ++dj)
                    largest = std::max(largest,
                                       cell_luminance[static_cast<size_t>(di) * columns_ + (j + dj + columns_) % columns_]);
            const size_t c = static_cast<size_t>(i) * columns_ + j;
            weights[c] = largest * solid_angle[i];
            row += weights[c];
        }
        row_weights[i] = row;
    }
    row_cdf_.resize(rows_ + 1);
    cumulative(row_weights.data(), rows_, row_cdf_.data());
    column_cdf_.resize(static_cast<size_t>(rows_) * (columns_ + 1));
    for (int i = 0; i < rows_; ++i)
        cumulative(&weights[static_cast<size_t>(i) * columns_], columns_, &column_cdf_[static_cast<size_t>(i) * (columns_ + 1)]);
    row_solid_angle_.assign(solid_angle.begin(), solid_angle.end());
}

float EnvironmentMap::cell_pdf(int i, int j) const {
    // The map's part from the float tables its sampling searches, so that the two agree
    // exactly (a cell too faint for a float interval is never drawn, and has no map density),
    // plus the uniform part.
    const float* column = &column_cdf_[static_cast<size_t>(i) * (columns_ + 1)];
    const float map = (row_cdf_[i + 1] - row_cdf_[i]) * (column[j + 1] - column[j]) / row_solid_angle_[i];
    return kUniformShare * (1.0f / (4.0f * kPi)) + (1.0f - kUniformShare) * map;
}

void EnvironmentMap::cell_of(Vec3 direction, int& i, int& j) const {
    const float z = std::clamp(direction.z, -1.0f, 1.0f);
    i = std::clamp(static_cast<int>(std::acos(z) * (1.0f / kPi) * rows_), 0, rows_ - 1);
    float phi = std::atan2(direction.y, direction.x);
    if (phi < 0) phi += 2.0f * kPi;
    j = std::clamp(static_cast<int>(phi * (0.5f / kPi) * columns_), 0, columns_ - 1);
}

void EnvironmentMap::image_coordinates(Vec3 direction, float& u, float& v) const {
    const float* m[3] = {transform_[0], transform_[1], transform_[2]};
    Vec3 d{m[0][0] * direction.x + m[0][1] * direction.y + m[0][2] * direction.z + m[0][3],
           m[1][0] * direction.x + m[1][1] * direction.y + m[1][2] * direction.z + m[1][3],
           m[2][0] * direction.x + m[2][1] * direction.y + m[2][2] * direction.z + m[2][3]};
    const float length2 = dot(d, d);
    if (!(length2 > 0) || !std::isfinite(length2)) {
        u = v = 0;  // Cycles: a zero vector reads (0, 0)
        return;
    }
    d = d * (1.0f / std::sqrt(length2));
    if (projection_ == EnvironmentProjection::Equirectangular) {
        // Cycles' direction_to_equirectangular: u from the azimuth (+X at the middle, turning
        // towards +Y to the left), v from the polar angle (+Z at the top).
        u = 0.5f - std::atan2(d.y, d.x) * (0.5f / kPi);
        v = 1.0f - std::acos(std::clamp(d.z, -1.0f, 1.0f)) * (1.0f / kPi);
    } else {
        // Cycles' direction_to_mirrorball: the ball seen from -Y, reflecting the direction.
        d.y -= 1.0f;
        const float div = 2.0f * std::sqrt(std::max(-0.5f * d.y, 0.0f));
        if (div > 0) d = d * (1.0f / div);
        u = 0.5f * (d.x + 1.0f);
        v = 0.5f * (d.z + 1.0f);
    }
}

Vec3 EnvironmentMap::radiance(Vec3 direction) const {
    float u, v;
    image_coordinates(direction, u, v);
    return texture_.sample(u, v);
}

Vec3 EnvironmentMap::sample(Sample2 s, float& pdf) const {
    if (s.u < kUniformShare) {
        const Vec3 d = sample_uniform_sphere({s.u * (1.0f / kUniformShare), s.v});
        pdf = this->pdf(d);
        return d;
    }
    const float u = std::min((s.u - kUniformShare) * (1.0f / (1.0f - kUniformShare)), 0.99999994f);
    float within_row, within_column;
    const int i = find_interval(row_cdf_.data(), rows_, u, within_row);
    const int j = find_interval(&column_cdf_[static_cast<size_t>(i) * (columns_ + 1)], columns_, s.v, within_column);
    pdf = cell_pdf(i, j);
    const double cos_top = std::cos(kPiD * i / rows_), cos_bottom = std::cos(kPiD * (i + 1) / rows_);
    return direction_of(cos_top + (cos_bottom - cos_top) * within_row,
                        2.0 * kPiD * (j + within_column) / columns_);
}

float EnvironmentMap::pdf(Vec3 direction) const {
    int i, j;
    cell_of(direction, i, j);
    return cell_pdf(i, j);
}

}  // namespace appm
