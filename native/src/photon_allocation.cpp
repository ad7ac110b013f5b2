#include "photon_allocation.h"

#include <algorithm>
#include <cmath>

namespace appm {

namespace {
// Part of every pass shared by power alone, whatever was measured: an emitter
// whose photons were never used yet keeps some (defensive mixture), so
// nothing it lights can be missed for good.
constexpr double kByPower = 0.1;
}  // namespace

PhotonAllocation::PhotonAllocation(const std::vector<Emitter>& emitters)
    : emitted_(emitters.size(), 0), used_(emitters.size(), 0) {
    aimed_.reserve(emitters.size());
    for (const Emitter& e : emitters) aimed_.push_back(std::max(0.0f, luminance(e.aimed_power)));
    distribution_ = std::make_unique<EmitterDistribution>(aimed_);
}

void PhotonAllocation::begin_batch(size_t count) {
    if (count > batch_capacity_) {
        batch_used_ = std::make_unique<std::atomic<uint8_t>[]>(count);
        batch_capacity_ = count;
    }
    batch_source_.assign(count, 0);
    for (size_t j = 0; j < count; ++j) batch_used_[j].store(0, std::memory_order_relaxed);
    batch_count_ = count;
}

void PhotonAllocation::end_batch() {
    for (size_t j = 0; j < batch_count_; ++j) {
        uint32_t e = batch_source_[j];
        ++emitted_[e];
        uint8_t used = batch_used_[j].load(std::memory_order_relaxed);
        used_[e] += used;
        total_used_ += used;
    }
    total_emitted_ += batch_count_;
    batch_count_ = 0;
}

uint64_t PhotonAllocation::photons_for_pass(uint64_t photons_per_pass, bool probe) {
    if (!probe) return photons_per_pass;
    // A pass that traces nothing would never find a photon to gather; at least one.
    return std::max<uint64_t>(1, photons_per_pass / kProbeDivisor);
}

void PhotonAllocation::update() {
    // Each emitter by its power into the scene times the square root of the
    // fraction of its photons used (the estimate (used + 1) / (emitted + 2)):
    // photons move away from emitters whose light the camera does not see, but
    // not all the way, since an emitter that is seen less still needs photons
    // for its share of the image.
    double total_aimed = 0, total_adaptive = 0;
    std::vector<double> adaptive(aimed_.size());
    for (size_t i = 0; i < aimed_.size(); ++i) {
        double used_fraction = (static_cast<double>(used_[i]) + 1.0) / (static_cast<double>(emitted_[i]) + 2.0);
        adaptive[i] = aimed_[i] * std::sqrt(used_fraction);
        total_aimed += aimed_[i];
        total_adaptive += adaptive[i];
    }
    if (!(total_aimed > 0) || !(total_adaptive > 0)) return;
    std::vector<double> weights(aimed_.size());
    for (size_t i = 0; i < aimed_.size(); ++i)
        weights[i] = (1.0 - kByPower) * adaptive[i] / total_adaptive + kByPower * aimed_[i] / total_aimed;
    distribution_ = std::make_unique<EmitterDistribution>(weights);
}

}  // namespace appm
