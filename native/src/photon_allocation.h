// How the photons of a pass are shared among emitters: at first by the power
// each sends into the scene, then by what their photons are measured to
// bring to the visible points. After Hachisuka and Jensen's "Robust Adaptive
// Photon Tracing" (2011), which spends photons where visible points see
// them; here the measure is per emitter (a photon is used when any of its
// deposits is gathered) and the sharing changes between passes only, from
// counts that do not depend on the thread count: deterministic for a seed.
// It also sets how many photons a pass traces: all it asks for, unless the
// render's first passes had none of their photons gathered (a convex object
// alone with sampled direct light has no indirect light: Blender's default
// cube); then a probe of a 64th, until one is gathered. Once one has been,
// every pass traces them all: a scene whose photons are gathered rarely (a
// small crop of a large scene) keeps them, where a probe would starve it.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "lights.h"

namespace appm {

class PhotonAllocation {
public:
    explicit PhotonAllocation(const std::vector<Emitter>& emitters);

    // The distribution of this pass's photons over the emitters.
    const EmitterDistribution& distribution() const { return *distribution_; }

    // One photon batch: begin_batch(count) before it is traced; the tracing
    // writes each photon's emitter into batch_sources(); mark_used(j) from the
    // gather (thread-safe); end_batch() counts them.
    void begin_batch(size_t count);
    uint32_t* batch_sources() { return batch_source_.data(); }  // photon j's emitter at [j]
    void mark_used(uint32_t photon) {
        // Read first: most photons are gathered many times, and a store would
        // bounce the cache line between threads every time.
        if (!batch_used_[photon].load(std::memory_order_relaxed)) batch_used_[photon].store(1, std::memory_order_relaxed);
    }
    void end_batch();
    // Between passes: shares the next pass's photons by the counts so far.
    void update();
    // Whether the pass after `passes_done` passes only probes: kIdlePasses
    // passes or more, and no photon of the render gathered yet.
    bool probing(uint64_t passes_done) const { return passes_done >= kIdlePasses && total_used_ == 0; }
    // How many of `photons_per_pass` a pass traces: all of them, or (probe) the probe.
    static uint64_t photons_for_pass(uint64_t photons_per_pass, bool probe);
    static constexpr int kIdlePasses = 2;
    static constexpr uint64_t kProbeDivisor = 64;

    uint64_t photons_counted() const { return total_emitted_; }
    uint64_t photons_used() const { return total_used_; }
    const std::vector<uint64_t>& emitted_per_emitter() const { return emitted_; }
    const std::vector<uint64_t>& used_per_emitter() const { return used_; }

private:
    std::vector<double> aimed_;  // luminance of each emitter's power into the scene
    std::vector<uint64_t> emitted_, used_;
    uint64_t total_emitted_ = 0, total_used_ = 0;
    std::vector<uint32_t> batch_source_;
    std::unique_ptr<std::atomic<uint8_t>[]> batch_used_;
    size_t batch_capacity_ = 0, batch_count_ = 0;
    std::unique_ptr<EmitterDistribution> distribution_;
};

}  // namespace appm
