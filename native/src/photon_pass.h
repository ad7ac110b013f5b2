// Step 3 of a pass: photons from the emitters, traced with Russian roulette,
// deposited at every diffuse hit. With direct_light 'SAMPLED' a photon is not
// deposited at its first interaction when that is a diffuse hit straight from
// the emitter (the direct-light step counts that light); mirror and glass
// bounces are interactions, so caustics are deposited (pbrt's "depth > 0").
#pragma once
#include <atomic>
#include <cstdint>
#include <vector>

#include "photon_map.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct PhotonTraceCounters {
    uint64_t segments = 0;  // rays traced
};

// Emits one photon from an emitter chosen by `emitters` (photon_allocation.h);
// its power includes 1 / (choice probability). Returns false when the scene has no light.
bool emit_scene_photon(const Scene& scene, const EmitterDistribution& emitters, SampleStream& samples,
                       EmittedPhoton& photon, uint32_t& source);

// Traces photons with global indices [first, first + count) and appends their
// deposits to `out` in emission order, each marked with its photon's index
// within the batch (first_path + k for the k-th); sources[k] is set to the
// k-th photon's emitter. Stops early (returning false) when `cancel` is set.
bool trace_photons(const Scene& scene, const Settings& settings, const Methods& methods,
                   const EmitterDistribution& emitters, uint64_t first, uint64_t count, uint32_t first_path,
                   uint32_t* sources, std::vector<Photon>& out, PhotonTraceCounters& counters,
                   const std::atomic<bool>& cancel);

}  // namespace appm
