#include "photon_map.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace appm {

PhotonGrid::CellKey PhotonGrid::cell_of(Vec3 p) const {
    auto axis = [&](float v, float o, int32_t extent) {
        float c = std::floor((v - o) * inverse_cell_);
        return static_cast<int32_t>(std::clamp(c, 0.0f, static_cast<float>(extent - 1)));
    };
    return {axis(p.x, origin_.x, extent_[0]), axis(p.y, origin_.y, extent_[1]), axis(p.z, origin_.z, extent_[2])};
}

void PhotonGrid::build(const std::vector<Photon>& photons, float cell_size) {
    photons_.clear();
    cells_.clear();
    if (photons.empty()) return;
    Vec3 lower = photons[0].position, upper = photons[0].position;
    for (const Photon& ph : photons) {
        lower = {std::min(lower.x, ph.position.x), std::min(lower.y, ph.position.y), std::min(lower.z, ph.position.z)};
        upper = {std::max(upper.x, ph.position.x), std::max(upper.y, ph.position.y), std::max(upper.z, ph.position.z)};
    }
    // Keep the cell count per axis within int32 even for a tiny radius in a
    // huge scene: coarser cells cost speed, never correctness.
    float extent = max_component(upper - lower);
    cell_size = std::max(cell_size, extent / 1.0e6f);
    if (!(cell_size > 0)) cell_size = 1.0f;
    inverse_cell_ = 1.0f / cell_size;
    origin_ = lower;
    for (int k = 0; k < 3; ++k)
        extent_[k] = static_cast<int32_t>(std::floor((upper[k] - lower[k]) * inverse_cell_)) + 1;

    uint32_t buckets = 1;
    while (buckets < 2 * photons.size()) buckets <<= 1;
    bucket_mask_ = buckets - 1;
    bucket_start_.assign(buckets + 1, 0);

    std::vector<CellKey> cell(photons.size());
    std::vector<uint32_t> bucket(photons.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, photons.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            cell[i] = cell_of(photons[i].position);
            bucket[i] = bucket_of(cell[i]);
        }
    });
    for (size_t i = 0; i < photons.size(); ++i) ++bucket_start_[bucket[i] + 1];
    for (uint32_t b = 0; b < buckets; ++b) bucket_start_[b + 1] += bucket_start_[b];
    std::vector<uint32_t> cursor(bucket_start_.begin(), bucket_start_.end() - 1);
    photons_.resize(photons.size());
    cells_.resize(photons.size());
    for (size_t i = 0; i < photons.size(); ++i) {  // stable: emission order within a bucket
        uint32_t slot = cursor[bucket[i]]++;
        photons_[slot] = photons[i];
        cells_[slot] = cell[i];
    }
}

}  // namespace appm
