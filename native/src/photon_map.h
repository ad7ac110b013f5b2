// The photons of one batch in a hash grid, for gathering at visible points.
// Photons are sorted by cell with a stable counting sort, so the order in
// which a visible point meets them depends only on their emission order: the
// gather is deterministic for any number of threads.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "vec3.h"

namespace appm {

struct Photon {
    Vec3 position;
    Vec3 normal;  // geometric normal on the side the photon arrived from
    Vec3 power;   // W, as if it were the only photon emitted
    uint32_t incoming;  // direction it came from (away from the surface), encode_direction
    uint32_t path : 31;  // the emitted photon it belongs to, within its batch (PhotonAllocation)
    // Every bounce before this deposit went through a lobe that camera paths
    // continue through (glass, mirrors, sharp glossy): the visible point's own
    // gather takes these even with final gathering (final_gather.h; tracked
    // only then).
    uint32_t caustic : 1;
};

// A unit vector in 32 bits (octahedral map, 16 bits a coordinate: about
// 0.005 degrees): glossy visible points evaluate the BSDF with it.
inline uint32_t encode_direction(Vec3 d) {
    float l1 = std::fabs(d.x) + std::fabs(d.y) + std::fabs(d.z);
    float u = d.x / l1, v = d.y / l1;
    if (d.z < 0) {
        float fu = (1.0f - std::fabs(v)) * std::copysign(1.0f, u);
        float fv = (1.0f - std::fabs(u)) * std::copysign(1.0f, v);
        u = fu;
        v = fv;
    }
    auto quantize = [](float x) { return static_cast<uint32_t>(std::lround((std::clamp(x, -1.0f, 1.0f) * 0.5f + 0.5f) * 65535.0f)); };
    return quantize(u) | (quantize(v) << 16);
}

inline Vec3 decode_direction(uint32_t bits) {
    float u = (bits & 0xffffu) * (2.0f / 65535.0f) - 1.0f, v = (bits >> 16) * (2.0f / 65535.0f) - 1.0f;
    float z = 1.0f - std::fabs(u) - std::fabs(v);
    if (z < 0) {
        float fu = (1.0f - std::fabs(v)) * std::copysign(1.0f, u);
        float fv = (1.0f - std::fabs(u)) * std::copysign(1.0f, v);
        u = fu;
        v = fv;
    }
    return normalize(Vec3{u, v, z});
}

class PhotonGrid {
public:
    // Copies the photons into cell order; cell_size > 0.
    void build(const std::vector<Photon>& photons, float cell_size);

    // Calls visit(photon) for every photon within `radius` of p (by cells; the
    // caller tests the exact distance).
    template <typename Visit>
    void for_each_candidate(Vec3 p, float radius, Visit&& visit) const;

    size_t memory_bytes() const {
        return photons_.capacity() * sizeof(Photon) + cells_.capacity() * sizeof(CellKey) +
               bucket_start_.capacity() * sizeof(uint32_t);
    }

private:
    struct CellKey {
        int32_t x, y, z;
        bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
    };
    CellKey cell_of(Vec3 p) const;
    uint32_t bucket_of(const CellKey& c) const {
        uint32_t h = static_cast<uint32_t>(c.x) * 73856093u ^ static_cast<uint32_t>(c.y) * 19349663u ^
                     static_cast<uint32_t>(c.z) * 83492791u;
        return h & bucket_mask_;
    }

    std::vector<Photon> photons_;       // in bucket order
    std::vector<CellKey> cells_;        // cell of each sorted photon
    std::vector<uint32_t> bucket_start_;  // bucket b holds photons [start[b], start[b+1])
    uint32_t bucket_mask_ = 0;
    Vec3 origin_;
    float inverse_cell_ = 1;
    int32_t extent_[3] = {0, 0, 0};  // cells per axis
};

template <typename Visit>
void PhotonGrid::for_each_candidate(Vec3 p, float radius, Visit&& visit) const {
    if (photons_.empty()) return;
    CellKey low = cell_of(p - Vec3{radius, radius, radius});
    CellKey high = cell_of(p + Vec3{radius, radius, radius});
    for (int32_t z = low.z; z <= high.z; ++z)
        for (int32_t y = low.y; y <= high.y; ++y)
            for (int32_t x = low.x; x <= high.x; ++x) {
                CellKey key{x, y, z};
                uint32_t b = bucket_of(key);
                for (uint32_t i = bucket_start_[b]; i < bucket_start_[b + 1]; ++i)
                    if (cells_[i] == key) visit(photons_[i]);
            }
}

}  // namespace appm
