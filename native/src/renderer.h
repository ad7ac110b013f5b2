// The render loop of stochastic progressive photon mapping, one pass at a time:
// the photons in batches (each in a hash grid), then tile by tile the camera
// paths, sampled direct light, final gathering and the gather from the batch,
// into the pass's sums, and the update of the tile's pixels (progressive_statistics.h).
// A pass of one batch keeps those sums per tile only; one of several keeps them
// per pixel until its last batch, and traces its tiles' camera paths again for
// each (the same paths: a pixel's samples depend only on the pass), so that no
// visible point outlives its tile.
#pragma once
#include <algorithm>
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <tbb/task_arena.h>

#include "camera.h"
#include "data_passes.h"
#include "error_estimate.h"
#include "kernels.h"
#include "pass_input.h"
#include "photon_allocation.h"
#include "photon_map.h"
#include "progressive_statistics.h"
#include "scene.h"
#include "settings.h"


namespace appm {

// Seconds spent in each stage of a pass.
struct StageTimes {
    double camera = 0, direct = 0, final_gather = 0, coverage = 0, photons = 0, grid = 0, gather = 0, update = 0;
    double total() const { return camera + direct + final_gather + coverage + photons + grid + gather + update; }
    StageTimes& operator+=(const StageTimes& o) {
        camera += o.camera, direct += o.direct, final_gather += o.final_gather, coverage += o.coverage,
            photons += o.photons, grid += o.grid, gather += o.gather, update += o.update;
        return *this;
    }
};

struct RenderStats {
    uint64_t passes = 0;
    uint64_t photons_emitted = 0;
    uint64_t photons_last_pass = 0;  // traced in the last pass (PhotonAllocation::photons_for_pass)
    bool probing = false;            // the last pass only probed for photons (PhotonAllocation::probing)
    double mu = 0, mean_alpha = 0;
    uint32_t pixels_updated = 0;  // in the last pass
    uint64_t camera_rays = 0, shadow_rays = 0, photon_segments = 0;  // all passes
    uint64_t coverage_rays = 0;  // all passes: the probes of the gather disks' coverage (disk_coverage.h)
    uint64_t final_gather_rays = 0;  // all passes: final-gather paths and their light samples (final_gather.h)
    double final_gather_radius = 0;  // the radius of the last pass's final gather (0: none)
    uint64_t photons_deposited = 0;                 // in the last pass
    uint64_t caustic_photons_deposited = 0;         // in the last pass, with final gathering (Photon::caustic)
    uint64_t photons_used = 0;  // all passes: emitted photons with a deposit some visible point gathered
    StageTimes seconds, last_pass_seconds;
    size_t state_bytes = 0;
    size_t texture_bytes = 0;  // the scene's images, each once
    bool has_light = false;
    // Noise Threshold's tiles (error_estimate.h, Settings::tile_stop_threshold):
    // of the crop window, those with pixels that receive light (as of the last
    // pass), and those that have stopped (unlit ones once every lit one has).
    uint64_t tiles = 0, tiles_lit = 0, tiles_stopped = 0;
    double tiles_planned_passes = 0;  // the pass the last plan ends the render at (finished_tiles; 0: none)
};

// Error: the pixel's estimated RMSE (luminance); Bias: its estimated kernel
// bias, signed; ErrorVariance: the variance part of its squared error;
// BiasVariance: the variance of the bias estimate (V, B and W of
// error_estimate.h).
enum class PixelMap { Alpha, Radius, RelativeGradient, PhotonCount, Error, Bias, ErrorVariance, BiasVariance };

class Renderer {
public:
    // Photons are traced and gathered in batches of at most this many. A pass of one batch
    // updates each tile's pixels as soon as the tile has gathered it; one of several keeps the
    // pass's sums per pixel (pass_) until its last batch, so that it can still be cancelled.
    static constexpr uint64_t kPhotonBatch = 1u << 18;
    // (And with Settings::prompt_cancel, which the viewport sets: then cancel() stops a pass at
    // once wherever it is, for 60 bytes a pixel more.)
    static bool keeps_pass_sums(const Settings& s) {
        return s.photons_per_pass > static_cast<int64_t>(kPhotonBatch) || s.prompt_cancel;
    }
    // Bytes the renderer holds per pixel of the crop window, whatever the pass (the memory check
    // of the add-on reads it): pixels_, with the error estimate error_sums_, with passes of
    // several batches pass_. A pass's visible points and sums live per tile (TileBuffers: a few
    // thousand pixels per thread), and its percentiles take no per-pixel scratch (quantile_of).
    static size_t state_bytes_per_pixel(const Settings& s) {
        return sizeof(PixelStatistics) + (s.error_estimate ? sizeof(ErrorSums) : 0) +
               (keeps_pass_sums(s) ? sizeof(PassSums) : 0);
    }
    // A tile: whole rows of about this many pixels (one row at least), its points in one
    // thread's buffer; the bytes of that buffer for an image of width x height.
    static constexpr size_t kTilePixels = 2048;
    static int tile_rows(int width) { return std::max(1, static_cast<int>(kTilePixels / static_cast<size_t>(std::max(width, 1)))); }
    static size_t tile_buffer_bytes(int width, int height, const Settings& s) {
        const size_t per_pixel = sizeof(VisiblePoint) * (gathers_finally(parse_methods(s)) ? 2 : 1) +
                                 (keeps_pass_sums(s) ? 0 : sizeof(PassSums));
        return static_cast<size_t>(std::clamp(height, 0, tile_rows(width))) * static_cast<size_t>(std::max(width, 0)) *
               per_pixel;
    }

    // Keeps a reference to `scene`: it must outlive the renderer.
    Renderer(const Scene& scene, const Camera& camera, const Settings& settings);
    ~Renderer();

    // Runs one pass; false if cancel() stopped it (the pass is then discarded). A pass of one
    // photon batch without Settings::prompt_cancel can be cancelled until its photons are traced:
    // its sweep over the tiles, which updates the pixels in place, then runs to its end, and the
    // pass is kept (the next one stops at once). std::length_error past kMaxPasses.
    bool run_pass();
    // Thread-safe and sticky: the running pass and every later one stop, until
    // resume(): at once while photons are traced, and after its sweep if a pass of
    // one batch has begun it (run_pass).
    void cancel() { cancelled_.store(true); }
    void resume() { cancelled_.store(false); }
    // Thread-safe: the running pass (or, if none runs, the next one) ends at
    // its next photon-batch boundary, after at least one batch, and is kept;
    // photons_emitted counts only the photons it traced, so the image stays
    // unbiased. The request is cleared when that pass ends.
    void finish_pass() { finish_requested_.store(true); }

    int width() const { return camera_.width(); }
    int height() const { return camera_.height(); }
    // Safe to read while run_pass() runs in another thread.
    uint64_t passes() const { return completed_passes_.load(); }
    const Settings& settings() const { return settings_; }
    const Methods& methods() const { return methods_; }
    // The photons each emitter sent and had gathered, over all passes so far.
    const PhotonAllocation& photon_allocation() const { return allocation_; }
    RenderStats stats() const;
    std::vector<std::string> warnings() const;

    // RGBA (height, width, 4), premultiplied, scene-linear; row 0 at the top
    // unless bottom_up.
    void write_image(float* out, bool bottom_up) const;
    void write_map(PixelMap map, float* out, bool bottom_up) const;
    // The image's estimated relative error over the pixels that receive light (error_estimate.h);
    // std::invalid_argument without Settings::error_estimate (as the error maps).
    ImageError error_estimate() const;
    // The denoiser's guides (denoising_features.h), (height, width, 3) each,
    // from `samples` paths per pixel of their own, `varying_samples` where those
    // disagree (threaded; no pass state read).
    void write_denoising_features(int samples, int varying_samples, float* albedo, float* normal,
                                  bool bottom_up) const;
    // Blender's data passes, Emission and Environment (data_passes.h): the request's non-null outputs.
    void write_data_passes(const DataPassRequest& request) const;

private:
    // Runs rows_of(input of pass 0, first row, end row) over blocks of the crop window's rows, in the
    // render's threads: the traces that follow the first passes' camera rays (guides, data passes).
    void for_each_row_block(const std::function<void(const PassInput&, int, int)>& rows_of) const;
    // The work of a pass on the crop window's tiles (sweep_tiles).
    struct Sweep {
        bool first;           // the pass's first: camera part, direct light, final gathering's paths, coverage
        bool probe_coverage;  // (first only) update the disk coverage of the points (update_coverage)
        bool final_gather;    // trace final-gather points (with their direct light in the first sweep)
        const PhotonGrid* grid;          // the photons the visible points gather (null: none)
        const PhotonGrid* all_photons;   // the photons the final-gather points gather (null: none)
        // (first only, a pass of one batch) how the tile's pixels are updated once it has gathered
        // (null: the pass's sums are kept in pass_ until its last batch). Such a sweep is not cancelled.
        const PassScale* update_in_tile;
    };
    // A tile's visible points and final-gather points, and (a pass of one batch) its pixels'
    // sums of the pass: one buffer per thread of the arena.
    struct TileBuffers {
        std::vector<VisiblePoint> points, final_gather_points;
        std::vector<PassSums> sums;
    };
    // What one thread's tiles of a sweep spent and traced.
    struct TileCounters {
        StageTimes seconds;
        uint64_t camera_rays = 0, shadow_rays = 0, final_gather_rays = 0, coverage_rays = 0;
    };
    // The tiles of a sweep, in order, and tile t's rows.
    size_t tile_count() const {
        return static_cast<size_t>((height() + tile_rows(width()) - 1) / tile_rows(width()));
    }
    RowBlock tile_block(size_t t) const {
        const int rows = tile_rows(width()), first = static_cast<int>(t) * rows;
        return RowBlock{first, std::min(height(), first + rows), width()};
    }
    // How this pass's sums are read, with the photons it emitted.
    PassScale pass_scale(uint64_t photons) const {
        return PassScale{stats_.passes, photons, samples_direct_light(methods_)};
    }
    // One sweep over the tiles, in parallel; false if cancelled (a sweep that updates in the tile
    // never is).
    bool sweep_tiles(const PassInput& in, const Sweep& sweep, StageTimes& times);
    void sweep_tile(const PassInput& in, const Sweep& sweep, const RowBlock& block, TileBuffers& buffers,
                    TileCounters& counted);
    // Before the first visible point of any pixel: a sweep of camera paths that
    // sets the radii (the grid's cell size is read from them); false if cancelled.
    bool set_first_radii(const PassInput& in, StageTimes& times);
    // The photon grid's cell size from the pixels' radii, and with final
    // gathering the schedule's first radius; 0: no pixel has a radius.
    float photon_cell_size();
    bool trace_photon_batches(const PassInput& in, StageTimes& times, bool probe, bool probe_coverage,
                              uint64_t& photons_traced);
    void build_grids(float cell_size, float all_cell_size, bool final_gather);
    // Sampled direct light only: probes the gather disks of the tile's points
    // whose coverage is stale (returns the rays traced); the update divides
    // their photons by it. ('PHOTONS', the paper's estimator, stays as it was.)
    uint64_t update_coverage(const VisiblePoint* points, const RowBlock& block);
    // The photons of `grid` at the tile's visible points, into their sums (`sums`: the tile's, by
    // the point's index in it).
    void gather_at_points(const PhotonGrid& grid, const VisiblePoint* points, const RowBlock& block, PassSums* sums);
    // Final gathering: the photons around the tile's final-gather points (within
    // final_gather_radius2_), times their weight, into their sums' final_gather.
    void gather_at_final_gather_points(const PhotonGrid& grid, const VisiblePoint* points, const RowBlock& block,
                                       PassSums* sums);
    // The pass into the tile's pixels (update_pixel, with the mu of the pass before), its tally
    // into tile_tallies_.
    void update_tile(const RowBlock& block, const PassSums* sums, const PassScale& scale);
    // After the last tile: this pass's mu, and with it the first pass's waiting updates; the
    // pass's summary into stats_.
    void finish_update();
    void shrink_final_gather_radius();
    // Pixel i's value in the image (RGB): its photons, emission and direct light so far.
    Vec3d radiance(size_t i) const;
    // The passes pixel i's sums are over (a stopped pixel's: until it stopped).
    uint64_t passes_of_pixel(size_t i) const;
    std::vector<double> luminances() const;  // of radiance, pixel by pixel
    void require_error_estimate(const char* what) const;
    // Marks the pixels of the tiles that finished_tiles finds as stopped after this pass.
    void stop_finished_tiles();
    size_t output_row(size_t row, bool bottom_up) const {
        return bottom_up ? static_cast<size_t>(height() - 1) - row : row;
    }

    const Scene& scene_;
    Camera camera_;
    Settings settings_;
    Methods methods_;  // settings_ parsed
    AlphaRule alpha_rule_;
    std::unique_ptr<tbb::task_arena> arena_;
    std::atomic<bool> cancelled_{false};
    std::atomic<bool> finish_requested_{false};
    std::atomic<uint64_t> completed_passes_{0};  // stats_.passes, readable from any thread

    std::vector<PixelStatistics> pixels_;   // persistent, per pixel of the crop window
    std::vector<ErrorSums> error_sums_;     // persistent, per pixel, with Settings::error_estimate (else empty)
    std::vector<PassSums> pass_;            // this pass, per pixel, if it has several batches (keeps_pass_sums)
    std::vector<UpdateTally> tile_tallies_;  // this pass's updates, per tile of the sweep
    PassMu mu_;                             // the mu this pass's alpha uses (the previous pass's)
    double mu_applied_ = 0;                 // the mu the last pass's alpha used (the alpha map)
    bool first_radii_this_pass_ = false;    // set_first_radii set every radius this pass (taken back if cancelled)
    std::vector<TileError> tile_errors_;    // Noise Threshold per tile (Settings::tile_stop_threshold)
    double final_gather_radius2_ = 0;       // this pass's final-gather radius, squared (0: not set)
    uint64_t final_gather_passes_ = 0;      // passes gathered at that radius schedule so far
    std::vector<TileBuffers> tile_buffers_;  // one per thread of the arena
    std::vector<std::vector<Photon>> chunk_photons_;  // per photon chunk, reused every pass
    std::vector<Photon> batch_photons_;
    PhotonGrid grid_;
    // With final gathering: the batch's caustic photons, which the visible
    // points gather (grid_ holds every photon, for the final-gather points).
    std::vector<Photon> caustic_photons_;
    PhotonGrid caustic_grid_;
    PhotonAllocation allocation_;
    RenderStats stats_;
};

}  // namespace appm
