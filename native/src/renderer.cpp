#include "renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "camera_pass.h"
#include "denoising_features.h"
#include "disk_coverage.h"
#include "direct_light.h"
#include "final_gather.h"
#include "surface_bsdf.h"
#include "photon_pass.h"

namespace appm {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
}

// Photons are traced in fixed chunks (deterministic order whatever the thread
// count) and gathered in batches (bounded memory for any photons_per_pass).
constexpr uint64_t kPhotonChunk = 2048;
constexpr uint64_t kPhotonBatch = Renderer::kPhotonBatch;

// Photons count at a visible point only from its side and from a surface
// facing the same way (about 45 degrees): light from behind a thin wall or
// from the other wall of a corner must not shrink the radius.
constexpr float kNormalAgreement = 0.7f;

// Calls add(photon, offset, distance2, power) for each photon of `grid`
// within sqrt(radius2) of the point, on its side: power is the photon's
// times the point's BSDF between its view and the photon's direction (pbrt's
// SPPM); a Lambert point's constant BSDF is in its weight instead.
template <typename Add>
void gather_photons(const PhotonGrid& grid, const VisiblePoint& point, double radius2, Add&& add) {
    const float radius = static_cast<float>(std::sqrt(radius2));
    auto near = [&](const Photon& ph, Vec3& d, double& distance2) {
        d = ph.position - point.position;
        distance2 = dot(d, d);
        return distance2 < radius2 && dot(ph.normal, point.normal) >= kNormalAgreement;
    };
    // A photon's flux is per area of the geometry: where a normal map tilts the shading normal, the
    // light it brings counts by the shading cosine over the geometric one (what a path tracer's f cos_s
    // integrates), none from below the shading normal. Other points keep the photon's power as it is.
    auto tilt = [&](const Photon& ph) {
        const Vec3 wi = decode_direction(ph.incoming);
        const float cos_shading = dot(wi, point.shading_normal), cos_geometric = std::fabs(dot(wi, point.normal));
        return cos_shading > 0 && cos_geometric > 0 ? cos_shading / cos_geometric : 0.0f;
    };
    auto tilt_and_shadowing = [&](const Photon& ph) {  // a Lambert point: its diffuse bump shadowing too
        return tilt(ph) * bump_shadowing_term(point.normal, point.shading_normal, decode_direction(ph.incoming), true);
    };
    // Each loop is written once and instantiated twice, so that points without a normal map do not
    // test for one per photon.
    auto each_photon = [&](auto&& power_of) {
        grid.for_each_candidate(point.position, radius, [&](const Photon& ph) {
            Vec3 d;
            double distance2;
            if (near(ph, d, distance2)) add(ph, d, distance2, power_of(ph));
        });
    };
    if (!point.material) {
        if (point.mapped_normal)
            each_photon([&](const Photon& ph) { return ph.power * tilt_and_shadowing(ph); });
        else
            each_photon([](const Photon& ph) { return ph.power; });
        return;
    }
    SurfaceBsdf bsdf(*point.material, visible_surface_point(point), point.outgoing, Transport::Radiance);
    auto reflected = [&](const Photon& ph) {
        return bsdf.evaluate(decode_direction(ph.incoming), point.lobes).f * ph.power;
    };
    if (point.mapped_normal)
        each_photon([&](const Photon& ph) { return reflected(ph) * tilt(ph); });
    else
        each_photon(reflected);
}

}  // namespace

Renderer::Renderer(const Scene& scene, const Camera& camera, const Settings& settings)
    : scene_(scene), camera_(camera), settings_(settings), allocation_(scene.emitters()) {
    methods_ = parse_methods(settings_);
    alpha_rule_ = AlphaRule{methods_.alpha_mode == AlphaMode::Adaptive, settings_.beta, settings_.alpha,
                            settings_.alpha_min, settings_.alpha_max, methods_.gradient_scale,
                            settings_.gradient_sigmas};
    arena_ = settings_.threads > 0 ? std::make_unique<tbb::task_arena>(settings_.threads)
                                   : std::make_unique<tbb::task_arena>();
    const size_t pixel_count = static_cast<size_t>(width()) * height();
    pixels_.resize(pixel_count);
    if (keeps_pass_sums(settings_)) pass_.resize(pixel_count);
    if (settings_.error_estimate) error_sums_.resize(pixel_count);
    tile_buffers_.resize(static_cast<size_t>(std::max(1, arena_->max_concurrency())));
    stats_.has_light = scene_.has_light();
    stats_.tiles = error_tile_count(width(), height());
}

Renderer::~Renderer() = default;

bool Renderer::run_pass() {
    if (cancelled_.load()) return false;
    if (stats_.passes >= kMaxPasses)
        throw std::length_error("a render holds at most " + std::to_string(kMaxPasses) +
                                " passes (float32 counts no further)");
    StageTimes times;
    bool completed = true;
    uint64_t photons_traced = 0;
    arena_->execute([&] {
        // With final gathering (and bounces, else there is no indirect light to gather).
        const bool final_gather = gathers_finally(methods_) && settings_.max_bounces > 0;
        // Whether this pass only probes for photons (photon_allocation.h), as it starts.
        const bool probe = allocation_.probing(stats_.passes);
        const bool sampled = samples_direct_light(methods_);
        // How much of each gather disk photons can reach (edges and corners), with sampled direct
        // light: the photon estimate is divided by it in the update. (No photons are traced without
        // bounces; with final gathering the visible points gather caustic photons only, and a scene
        // whose last pass had none needs no coverage. Nor does a pass that only probes for photons
        // (photon_allocation.h): none has been gathered yet, and without them the radii stand
        // still, so the coverage kept fits them once photons are found.)
        const bool no_caustics = final_gather && stats_.passes > 0 && stats_.caustic_photons_deposited == 0;
        const bool probe_coverage = sampled && settings_.max_bounces > 0 && !no_caustics && !probe;
        const PassInput input{scene_, camera_, settings_, methods_, stats_.passes};
        std::fill(pass_.begin(), pass_.end(), PassSums{});
        tile_tallies_.assign(tile_count(), UpdateTally{});
        first_radii_this_pass_ = false;
        // Sampled direct light without bounces leaves photons nothing to carry: none are traced.
        if (sampled && settings_.max_bounces == 0) {
            photons_traced = 0;
            const PassScale scale = pass_scale(0);
            completed = sweep_tiles(input, Sweep{true, false, false, nullptr, nullptr, pass_.empty() ? &scale : nullptr},
                                    times);
        } else {
            completed = trace_photon_batches(input, times, probe, probe_coverage, photons_traced);
        }
        if (!completed) {
            // The radii this pass set go too, so that the pass, run again, finds the pixels as they were.
            if (first_radii_this_pass_)
                for (PixelStatistics& p : pixels_) p.radius2 = 0;
            for (size_t i = 0; i < pass_.size(); ++i)
                if (pass_[i].radius_set) pixels_[i].radius2 = 0;
            return;
        }
        auto start = Clock::now();
        // A pass of several batches: its sums into the pixels now, tile by tile as a pass of one does.
        if (!pass_.empty()) {
            const PassScale scale = pass_scale(photons_traced);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, tile_count(), 1), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t t = r.begin(); t != r.end(); ++t) {
                    const RowBlock block = tile_block(t);
                    update_tile(block, &pass_[block.pixel(block.row_begin, 0)], scale);
                }
            });
        }
        finish_update();
        if (final_gather) shrink_final_gather_radius();
        stats_.passes += 1;
        completed_passes_.store(stats_.passes);
        stats_.photons_emitted += photons_traced;
        stats_.photons_last_pass = photons_traced;
        stats_.probing = probe && photons_traced > 0;
        stats_.photons_used = allocation_.photons_used();
        allocation_.update();  // the next pass's photons by what this one's brought
        if (settings_.tile_stop_threshold > 0) stop_finished_tiles();
        times.update += seconds_since(start);
    });
    finish_requested_.store(false);
    if (!completed) return false;
    stats_.seconds += times;
    stats_.last_pass_seconds = times;
    return true;
}

void Renderer::update_tile(const RowBlock& block, const PassSums* sums, const PassScale& scale) {
    UpdateTally& tally = tile_tallies_[static_cast<size_t>(block.row_begin / tile_rows(block.width))];  // (tile_block)
    for (size_t i = 0; i < block.size(); ++i) {
        const size_t pixel = static_cast<size_t>(block.row_begin) * block.width + i;
        update_pixel(pixels_[pixel], error_sums_.empty() ? nullptr : &error_sums_[pixel], sums[i], alpha_rule_, scale,
                     mu_, tally);
    }
}

void Renderer::finish_update() {
    bool any = false;
    const double mu = pass_mu(pixels_, any);
    if (!mu_.known) {  // the first pass's pixels wait for its mu
        tbb::parallel_for(tbb::blocked_range<size_t>(0, tile_count(), 1), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t t = r.begin(); t != r.end(); ++t) {
                const RowBlock block = tile_block(t);
                const size_t first = block.pixel(block.row_begin, 0);
                for (size_t i = first; i < first + block.size(); ++i)
                    finish_waiting_update(pixels_[i], alpha_rule_, mu, tile_tallies_[t]);
            }
        });
    }
    mu_applied_ = mu_.known ? mu_.value : mu;
    if (any) mu_ = PassMu{true, mu};  // the next pass's
    UpdateTally total;  // in tile order: the same for any thread count
    for (const UpdateTally& t : tile_tallies_) total.alpha_sum += t.alpha_sum, total.updated += t.updated;
    stats_.mu = mu;
    stats_.mean_alpha = total.updated ? total.alpha_sum / total.updated : 0.0;
    stats_.pixels_updated = total.updated;
}

bool Renderer::sweep_tiles(const PassInput& in, const Sweep& sweep, StageTimes& times) {
    const int tiles = static_cast<int>(tile_count());
    std::vector<TileCounters> counters(tile_buffers_.size());  // per thread of the arena
    const auto sweep_start = Clock::now();
    tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& r) {
        const size_t thread = static_cast<size_t>(std::max(0, tbb::this_task_arena::current_thread_index()));
        TileBuffers& buffers = tile_buffers_[thread % tile_buffers_.size()];
        TileCounters& counted = counters[thread % counters.size()];
        // (Isolated: no step of a tile waits on nested parallel work today, but if one did, this
        // thread must not take up another tile meanwhile, which would reuse its buffer.)
        tbb::this_task_arena::isolate([&] {
            for (int t = r.begin(); t != r.end() && (sweep.update_in_tile || !cancelled_.load()); ++t)
                sweep_tile(in, sweep, tile_block(static_cast<size_t>(t)), buffers, counted);
        });
    });
    // The sweep's time, shared among its stages by the threads' seconds in each.
    TileCounters total;
    for (const TileCounters& c : counters) {
        total.seconds += c.seconds;
        total.camera_rays += c.camera_rays, total.shadow_rays += c.shadow_rays;
        total.final_gather_rays += c.final_gather_rays, total.coverage_rays += c.coverage_rays;
    }
    stats_.camera_rays += total.camera_rays;
    stats_.shadow_rays += total.shadow_rays;
    stats_.final_gather_rays += total.final_gather_rays;
    stats_.coverage_rays += total.coverage_rays;
    const double busy = total.seconds.total();
    const double share = busy > 0 ? seconds_since(sweep_start) / busy : 0.0;
    times.camera += total.seconds.camera * share, times.direct += total.seconds.direct * share;
    times.final_gather += total.seconds.final_gather * share, times.coverage += total.seconds.coverage * share;
    times.gather += total.seconds.gather * share, times.update += total.seconds.update * share;
    return sweep.update_in_tile || !cancelled_.load();
}

void Renderer::sweep_tile(const PassInput& in, const Sweep& sweep, const RowBlock& block, TileBuffers& buffers,
                          TileCounters& counted) {
    // Sized for a whole tile at once, so that a thread's buffer is what tile_buffer_bytes says.
    const size_t whole_tile = static_cast<size_t>(std::min(tile_rows(block.width), height())) * block.width;
    buffers.points.reserve(whole_tile);
    buffers.points.resize(block.size());
    VisiblePoint* points = buffers.points.data();
    auto start = Clock::now();
    trace_camera_rows(in, pixels_, points, block, counted.camera_rays);
    counted.seconds.camera += seconds_since(start);
    if (sweep.first && samples_direct_light(methods_)) {
        start = Clock::now();
        estimate_direct_light_rows(in, points, block, counted.shadow_rays);
        counted.seconds.direct += seconds_since(start);
    }
    VisiblePoint* final_gather_points = nullptr;
    if (sweep.final_gather) {
        // One path per visible point to where its indirect light is read.
        start = Clock::now();
        buffers.final_gather_points.reserve(whole_tile);
        buffers.final_gather_points.resize(block.size());
        final_gather_points = buffers.final_gather_points.data();
        trace_final_gather_rows(in, points, final_gather_points, block, sweep.first, counted.final_gather_rays);
        counted.seconds.final_gather += seconds_since(start);
    }
    if (sweep.probe_coverage) {
        start = Clock::now();
        counted.coverage_rays += update_coverage(points, block);
        counted.seconds.coverage += seconds_since(start);
    }
    // The pass's sums of the tile's pixels: the tile's own, or with several batches the pass's.
    PassSums* sums = nullptr;
    if (sweep.update_in_tile) {
        buffers.sums.reserve(whole_tile);
        buffers.sums.assign(block.size(), PassSums{});
        sums = buffers.sums.data();
    } else if (!pass_.empty()) {
        sums = &pass_[block.pixel(block.row_begin, 0)];
    }
    for (int row = block.row_begin; row < block.row_end; ++row)
        for (int column = 0; column < block.width; ++column) {
            const VisiblePoint& x = points[block.local(row, column)];
            const size_t pixel = block.pixel(row, column);
            // A pixel's first visible point sets its radius (the same in every sweep of the pass; a
            // cancelled pass takes it back: PassSums::radius_set).
            if (x.valid && pixels_[pixel].radius2 == 0) {
                pixels_[pixel].radius2 = static_cast<float>(x.radius2);
                if (sums) sums[block.local(row, column)].radius_set = 1;
            }
            if (!sweep.first) continue;
            // The camera part of the pass: what does not depend on the photons. (A first sweep has
            // sums: the tile's, if it updates in the tile, else the pass's.)
            PassSums& pass = sums[block.local(row, column)];
            Vec3 camera = x.emission + x.direct;
            if (final_gather_points && x.valid) {
                const VisiblePoint& y = final_gather_points[block.local(row, column)];
                camera += y.emission;
                if (y.valid) camera += y.direct;
            }
            pass.camera[0] = camera.x, pass.camera[1] = camera.y, pass.camera[2] = camera.z;
            pass.valid = x.valid, pass.covered = x.covered;
        }
    if (sweep.grid || sweep.all_photons) {
        start = Clock::now();
        if (sweep.grid) gather_at_points(*sweep.grid, points, block, sums);
        if (final_gather_points && sweep.all_photons)
            gather_at_final_gather_points(*sweep.all_photons, final_gather_points, block, sums);
        counted.seconds.gather += seconds_since(start);
    }
    if (sweep.update_in_tile) {
        start = Clock::now();
        update_tile(block, sums, *sweep.update_in_tile);
        counted.seconds.update += seconds_since(start);
    }
}

bool Renderer::set_first_radii(const PassInput& in, StageTimes& times) {
    for (const PixelStatistics& p : pixels_)
        if (p.radius2 > 0) return true;
    first_radii_this_pass_ = true;
    return sweep_tiles(in, Sweep{false, false, false, nullptr, nullptr, nullptr}, times);
}

float Renderer::photon_cell_size() {
    // Grid cells about the typical gather diameter, but at least 1/16 of the
    // largest radius so that no query visits more than 33^3 cells.
    // The radii of the pixels that render (-1: left out).
    auto radius2 = [&](size_t i) { return pixels_[i].radius2 > 0 && !pixels_[i].stopped ? pixels_[i].radius2 : -1.0f; };
    double largest = 0;
    for (size_t i = 0; i < pixels_.size(); ++i) largest = std::max<double>(largest, radius2(i));
    if (largest == 0) return 0.0f;
    const double median_radius = std::sqrt(quantile_of(pixels_.size(), radius2, 0.5));
    // The final-gather schedule starts from the first pass's radii.
    if (gathers_finally(methods_) && final_gather_radius2_ == 0)
        final_gather_radius2_ = kFinalGatherRadiusScale * kFinalGatherRadiusScale * median_radius * median_radius;
    return static_cast<float>(std::max(1.5 * median_radius, std::sqrt(largest) / 16.0));
}

bool Renderer::trace_photon_batches(const PassInput& in, StageTimes& times, bool probe, bool probe_coverage,
                                    uint64_t& photons_traced) {
    const uint64_t photons_asked = static_cast<uint64_t>(settings_.photons_per_pass);
    const uint64_t photons_per_pass = PhotonAllocation::photons_for_pass(photons_asked, probe);
    photons_traced = photons_per_pass;  // unless finish_pass() ends the pass early
    const bool final_gather = gathers_finally(methods_);
    // A pass of one batch updates its pixels in the sweep that gathers it (its only one).
    const PassScale scale = pass_scale(photons_per_pass);
    const PassScale* in_tile = pass_.empty() ? &scale : nullptr;
    const Sweep camera_part{true, probe_coverage, final_gather, nullptr, nullptr, in_tile};
    if (!set_first_radii(in, times)) return false;
    const float cell_size = photon_cell_size();
    const EmitterDistribution& emitters = allocation_.distribution();
    // Nothing to gather at: the camera part alone.
    if (cell_size == 0 || emitters.empty()) return sweep_tiles(in, camera_part, times);
    // With final gathering grid_ serves only the final-gather points, in
    // cells of their radius (a query visits 2^3 to 3^3 of them; of 2/3, 1
    // and 2 times the radius, 1 gathered fastest on the diffuse Cornell box).
    const float all_cell_size = final_gather ? static_cast<float>(std::sqrt(final_gather_radius2_)) : cell_size;
    stats_.caustic_photons_deposited = 0;

    // Each pass's photons start where a whole pass's would: a probe pass takes the first of its.
    const uint64_t pass_first = stats_.passes * photons_asked;
    stats_.photons_deposited = 0;
    bool first_sweep = true;
    for (uint64_t batch_first = 0; batch_first < photons_per_pass; batch_first += kPhotonBatch) {
        const uint64_t batch_count = std::min(kPhotonBatch, photons_per_pass - batch_first);
        const size_t chunks = static_cast<size_t>((batch_count + kPhotonChunk - 1) / kPhotonChunk);
        if (chunk_photons_.size() < chunks) chunk_photons_.resize(chunks);
        auto start = Clock::now();
        allocation_.begin_batch(batch_count);
        std::atomic<uint64_t> segments{0};
        std::atomic<bool> stopped{false};
        tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t c = r.begin(); c != r.end(); ++c) {
                std::vector<Photon>& out = chunk_photons_[c];
                out.clear();
                uint64_t first = pass_first + batch_first + c * kPhotonChunk;
                uint64_t count = std::min<uint64_t>(kPhotonChunk, batch_count - c * kPhotonChunk);
                PhotonTraceCounters counters;
                const uint32_t first_path = static_cast<uint32_t>(c * kPhotonChunk);
                if (!trace_photons(scene_, settings_, methods_, emitters, first, count, first_path,
                                   allocation_.batch_sources() + first_path, out, counters, cancelled_))
                    stopped = true;
                segments += counters.segments;
            }
        });
        stats_.photon_segments += segments;
        if (stopped.load() || cancelled_.load()) return false;
        batch_photons_.clear();
        for (size_t c = 0; c < chunks; ++c)
            batch_photons_.insert(batch_photons_.end(), chunk_photons_[c].begin(), chunk_photons_[c].end());
        stats_.photons_deposited += batch_photons_.size();
        times.photons += seconds_since(start);

        // The tiles gather the batch. (A batch that deposited nothing has nothing to gather: a convex
        // object alone, every photon left. The first sweep still takes the pass's camera part.)
        if (!batch_photons_.empty()) {
            start = Clock::now();
            build_grids(cell_size, all_cell_size, final_gather);
            times.grid += seconds_since(start);
            Sweep sweep{first_sweep, first_sweep && probe_coverage, final_gather,
                        final_gather ? &caustic_grid_ : &grid_, final_gather ? &grid_ : nullptr,
                        first_sweep ? in_tile : nullptr};
            if (!sweep_tiles(in, sweep, times)) return false;
            first_sweep = false;
        }
        allocation_.end_batch();
        if (finish_requested_.load() && batch_first + batch_count < photons_per_pass) {
            photons_traced = batch_first + batch_count;
            break;
        }
    }
    return !first_sweep || sweep_tiles(in, camera_part, times);
}

// The grid of this batch's photons (with final gathering: grid_ all of them, for the final-gather
// points, and caustic_grid_ the caustic ones, for the visible points).
void Renderer::build_grids(float cell_size, float all_cell_size, bool final_gather) {
    grid_.build(batch_photons_, all_cell_size);
    if (final_gather) {
        caustic_photons_.clear();
        for (const Photon& ph : batch_photons_)
            if (ph.caustic) caustic_photons_.push_back(ph);
        caustic_grid_.build(caustic_photons_, cell_size);
        stats_.caustic_photons_deposited += caustic_photons_.size();
    }
}

void Renderer::gather_at_points(const PhotonGrid& grid, const VisiblePoint* points, const RowBlock& block,
                                PassSums* sums) {
    // Every pixel sums its photons in grid order, independently, in double, and adds the batch to its pass.
    for (size_t i = 0; i < block.size(); ++i) {
        const VisiblePoint& vp = points[i];
        if (!vp.valid) continue;
        double flux[3] = {0, 0, 0}, gradient[3] = {0, 0, 0}, bias = 0;
        uint32_t photons = 0;
        const double radius2 = vp.radius2;
        // Adds one photon whose BSDF-weighted power (without the visible point's throughput) is `power`, at offset d.
        auto add = [&](const Photon& ph, Vec3 d, double distance2, Vec3 power) {
            allocation_.mark_used(ph.path);
            KernelWeight k = evaluate_kernel(methods_.kernel, distance2, radius2);
            flux[0] += power.x * k.value;
            flux[1] += power.y * k.value;
            flux[2] += power.z * k.value;
            Vec3 tangent = d - vp.normal * dot(d, vp.normal);  // offset in the tangent plane
            const double weighted = luminance(vp.weight * power);  // the gradient's and the bias's weight
            double w = weighted * k.gradient_factor;
            gradient[0] += w * tangent.x;
            gradient[1] += w * tangent.y;
            gradient[2] += w * tangent.z;
            bias += weighted * k.bias;
            ++photons;
        };
        gather_photons(grid, vp, radius2, add);
        if (photons == 0) continue;
        PassSums& pass = sums[i];
        const double weight[3] = {vp.weight.x, vp.weight.y, vp.weight.z};
        for (int k = 0; k < 3; ++k) {
            pass.flux[k] += static_cast<float>(weight[k] * flux[k]);
            pass.gradient[k] += static_cast<float>(gradient[k]);
        }
        pass.bias += static_cast<float>(bias);
        pass.photons += photons;
    }
}

RenderStats Renderer::stats() const {
    RenderStats s = stats_;
    size_t chunk_bytes = 0, tile_bytes = 0;
    for (const auto& c : chunk_photons_) chunk_bytes += c.capacity() * sizeof(Photon);
    for (const TileBuffers& b : tile_buffers_)
        tile_bytes += (b.points.capacity() + b.final_gather_points.capacity()) * sizeof(VisiblePoint) +
                      b.sums.capacity() * sizeof(PassSums);
    s.state_bytes = pixels_.capacity() * sizeof(PixelStatistics) + error_sums_.capacity() * sizeof(ErrorSums) +
                    pass_.capacity() * sizeof(PassSums) + tile_bytes + chunk_bytes +
                    batch_photons_.capacity() * sizeof(Photon) + grid_.memory_bytes() +
                    caustic_photons_.capacity() * sizeof(Photon) + caustic_grid_.memory_bytes();
    s.texture_bytes = scene_.texture_bytes();
    return s;
}

std::vector<std::string> Renderer::warnings() const {
    std::vector<std::string> w;
    if (!scene_.has_light()) w.push_back("the scene has no light: it renders black except for what emits");
    if (scene_.dropped_triangles() > 0)
        w.push_back(std::to_string(scene_.dropped_triangles()) + " zero-area triangles were dropped");
    if (scene_.triangle_count() == 0) w.push_back("the scene has no triangles");
    return w;
}

uint64_t Renderer::passes_of_pixel(size_t i) const {
    return pixels_[i].stopped ? passes_of(error_sums_[i], stats_.passes) : stats_.passes;
}

Vec3d Renderer::radiance(size_t i) const {
    const PixelStatistics& p = pixels_[i];
    // A stopped pixel's sums are over the photons it took part in.
    const double emitted = p.stopped ? error_sums_[i].stopped_photons : static_cast<double>(stats_.photons_emitted);
    double value[3];
    for (int k = 0; k < 3; ++k)
        // L = S_L / N_emitted + (emission + sampled direct light) averaged over passes (kept as that mean).
        value[k] = (emitted > 0 ? p.flux[k] / emitted : 0.0) + static_cast<double>(p.camera[k]);
    return {value[0], value[1], value[2]};
}

void Renderer::write_image(float* out, bool bottom_up) const {
    const size_t w = static_cast<size_t>(width());
    // Rows in parallel: a refresh of the image Blender shows is on the render's clock (27 ms on one
    // core at 1080p); each pixel's value is its own, so the output is the same for any thread count.
    arena_->execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, static_cast<size_t>(height()), 16),
                          [&](const tbb::blocked_range<size_t>& rows) {
            for (size_t row = rows.begin(); row < rows.end(); ++row) {
                float* line = out + output_row(row, bottom_up) * w * 4;
                for (size_t x = 0; x < w; ++x) {
                    const size_t i = row * w + x;
                    const Vec3d value = radiance(i);
                    line[4 * x + 0] = static_cast<float>(value.x);
                    line[4 * x + 1] = static_cast<float>(value.y);
                    line[4 * x + 2] = static_cast<float>(value.z);
                    const double own = static_cast<double>(passes_of_pixel(i));
                    double coverage = own > 0 ? pixels_[i].covered_passes / own : 0.0;
                    line[4 * x + 3] = static_cast<float>(coverage);  // the camera pass's rule (follow_to_gather_point)
                }
            }
        });
    });
}

std::vector<double> Renderer::luminances() const {
    std::vector<double> values(pixels_.size());
    for (size_t i = 0; i < pixels_.size(); ++i) values[i] = radiance(i).luminance();
    return values;
}

void Renderer::require_error_estimate(const char* what) const {
    if (error_sums_.empty() && !pixels_.empty())
        throw std::invalid_argument(std::string(what) +
                                    ": this Renderer keeps no error estimate (Settings(error_estimate=False))");
}

ImageError Renderer::error_estimate() const {
    require_error_estimate("error_estimate");
    return image_error(pixels_, error_sums_, luminances(),
                       camera_convergence(pixels_, error_sums_, width(), height(), stats_.passes),
                       stats_.passes);
}

void Renderer::stop_finished_tiles() {
    update_tile_errors(pixels_, error_sums_, [&](size_t i) { return radiance(i).luminance(); }, width(), height(),
                       stats_.passes, tile_errors_);
    const FinishedTiles finished = finished_tiles(tile_errors_, stats_.passes, settings_.tile_stop_threshold, width(),
                                                  height(), static_cast<double>(settings_.photons_per_pass));
    stats_.tiles_lit = finished.lit_tiles;
    stats_.tiles_planned_passes = finished.planned_passes;
    const size_t w = static_cast<size_t>(width());
    for (size_t tile : finished.tiles) {
        const ErrorTile t = error_tile(width(), height(), tile);
        for (int y = t.y0; y < t.y1; ++y)
            for (int x = t.x0; x < t.x1; ++x) {
                const size_t i = static_cast<size_t>(y) * w + x;
                pixels_[i].stopped = 1;
                error_sums_[i].stopped_after = static_cast<uint32_t>(stats_.passes);
                error_sums_[i].stopped_photons = static_cast<float>(stats_.photons_emitted);
            }
        tile_errors_[tile].stopped = true;  // its entry, as of this pass, stays
    }
    stats_.tiles_stopped += finished.tiles.size();
}

void Renderer::write_map(PixelMap map, float* out, bool bottom_up) const {
    const size_t w = static_cast<size_t>(width());
    const bool of_error = map == PixelMap::Error || map == PixelMap::Bias || map == PixelMap::ErrorVariance ||
                          map == PixelMap::BiasVariance;
    if (of_error) require_error_estimate("the error maps");
    const std::vector<float> deltas =
        of_error ? camera_convergence(pixels_, error_sums_, width(), height(), stats_.passes) : std::vector<float>();
    for (size_t row = 0; row < static_cast<size_t>(height()); ++row) {
        float* line = out + output_row(row, bottom_up) * w;
        for (size_t x = 0; x < w; ++x) {
            const PixelStatistics& p = pixels_[row * w + x];
            const auto error = [&] {
                return pixel_error(p, error_sums_[row * w + x], stats_.passes, radiance(row * w + x).luminance(),
                                   deltas[row * w + x]);
            };
            switch (map) {
                case PixelMap::Alpha: line[x] = static_cast<float>(alpha_of(p, alpha_rule_, mu_applied_)); break;
                case PixelMap::Radius: line[x] = static_cast<float>(std::sqrt(p.radius2)); break;
                case PixelMap::RelativeGradient: line[x] = std::max(p.s, 0.0f); break;
                case PixelMap::PhotonCount: line[x] = static_cast<float>(p.photon_count); break;
                case PixelMap::Error:
                    line[x] = static_cast<float>(std::sqrt(error().mse()));
                    break;
                case PixelMap::Bias:
                    line[x] = static_cast<float>(error().bias);
                    break;
                case PixelMap::ErrorVariance:
                    line[x] = static_cast<float>(error().variance);
                    break;
                case PixelMap::BiasVariance:
                    line[x] = static_cast<float>(error().bias_variance);
                    break;
            }
        }
    }
}

void Renderer::for_each_row_block(const std::function<void(const PassInput&, int, int)>& rows_of) const {
    const PassInput in{scene_, camera_, settings_, methods_, 0};
    arena_->execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, height(), 4),
                          [&](const tbb::blocked_range<int>& rows) { rows_of(in, rows.begin(), rows.end()); });
    });
}

void Renderer::write_denoising_features(int samples, int varying_samples, float* albedo, float* normal,
                                        bool bottom_up) const {
    if (samples < 1) throw std::invalid_argument("denoising_features: samples must be at least 1");
    if (varying_samples < 0) throw std::invalid_argument("denoising_features: varying_samples must be at least 0");
    for_each_row_block([&](const PassInput& in, int begin, int end) {
        trace_denoising_feature_rows(in, samples, varying_samples, albedo, normal, bottom_up, begin, end);
    });
}

void Renderer::write_data_passes(const DataPassRequest& request) const {
    if (request.samples < 1) throw std::invalid_argument("data_passes: samples must be at least 1");
    for_each_row_block([&](const PassInput& in, int begin, int end) { trace_data_pass_rows(in, request, begin, end); });
}

// A pixel's coverage is probed at its first visible point and then every
// kCoverageEvery passes (pixels take turns), each probe's pattern turned from
// the last; the mean of the last kCoverageMemory probes is used, so that it
// follows the shrinking radius and averages the points a pixel's passes
// land on. (Probing at every pass would be most of a short pass's cost:
// measured 2.5 times longer passes on the Cornell box.)
constexpr uint64_t kCoverageEvery = 8;
constexpr uint32_t kCoverageMemory = 8;

uint64_t Renderer::update_coverage(const VisiblePoint* points, const RowBlock& block) {
    uint64_t traced = 0;
    const uint64_t pass = stats_.passes;
    for (int row = block.row_begin; row < block.row_end; ++row)
        for (int column = 0; column < block.width; ++column) {
            const VisiblePoint& vp = points[block.local(row, column)];
            if (!vp.valid) continue;
            const size_t i = block.pixel(row, column);
            PixelStatistics& p = pixels_[i];
            const uint64_t key = mix64(i);
            if (p.coverage_probes > 0 && (pass + key) % kCoverageEvery != 0) continue;
            // A fixed angle per pixel and probe: deterministic for any thread count.
            const float rotation = static_cast<float>(key >> 40) * (2.0f * kPi / 16777216.0f) +
                                   kCoverageTurn * static_cast<float>(p.coverage_probes);
            const DiskCoverage probed = disk_coverage(scene_, vp.position, vp.normal,
                                                      static_cast<float>(std::sqrt(vp.radius2)), methods_.kernel,
                                                      rotation, traced);
            const uint32_t n = std::min<uint32_t>(p.coverage_probes + 1, kCoverageMemory);
            // A running mean of the last kCoverageMemory probes (the first one alone at first).
            auto follow = [&](float mean, float value) {
                return p.coverage_probes == 0 ? value : mean + (value - mean) / static_cast<float>(n);
            };
            p.set_coverage(follow(p.coverage(), probed.share));
            p.set_coverage_bias(follow(p.coverage_bias(), probed.bias_share));
            p.count_probe();
        }
    return traced;
}

void Renderer::gather_at_final_gather_points(const PhotonGrid& grid, const VisiblePoint* points,
                                             const RowBlock& block, PassSums* sums) {
    const double radius2 = final_gather_radius2_;
    for (size_t i = 0; i < block.size(); ++i) {
        const VisiblePoint& y = points[i];
        if (!y.valid) continue;
        // Every photon counts here (its last bounce is on a gathering lobe, or y is that bounce).
        double flux[3] = {0, 0, 0};
        gather_photons(grid, y, radius2, [&](const Photon& ph, Vec3, double distance2, Vec3 power) {
            allocation_.mark_used(ph.path);
            const double k = evaluate_kernel(methods_.kernel, distance2, radius2).value;
            flux[0] += power.x * k;
            flux[1] += power.y * k;
            flux[2] += power.z * k;
        });
        // Photon power is as if each were the only one emitted: the update divides by the photons traced.
        float* out = sums[i].final_gather;
        out[0] += static_cast<float>(y.weight.x * flux[0]);
        out[1] += static_cast<float>(y.weight.y * flux[1]);
        out[2] += static_cast<float>(y.weight.z * flux[2]);
    }
}

void Renderer::shrink_final_gather_radius() {
    if (final_gather_radius2_ > 0) {
        stats_.final_gather_radius = std::sqrt(final_gather_radius2_);
        ++final_gather_passes_;
        const double i = static_cast<double>(final_gather_passes_);
        final_gather_radius2_ *= (i + kFinalGatherAlpha) / (i + 1.0);
    }
}

}  // namespace appm
