// What the per-pixel steps of a pass (camera paths, direct light) read.
#pragma once
#include <cstddef>
#include <cstdint>

#include "camera.h"
#include "sampler.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct PassInput {
    const Scene& scene;
    const Camera& camera;
    const Settings& settings;
    const Methods& methods;  // settings, parsed
    uint64_t pass_index;
};

// The sample sequence of full-frame pixel (fx, fy) in one stream (camera,
// direct light, final gather: each its own stream_seed), at this pass: one
// sequence per pixel, indexed by pass, so that its samples are stratified over passes.
inline SampleStream pixel_samples(uint64_t stream_seed, const PassInput& in, int fx, int fy) {
    return SampleStream(stream_seed ^ mix64((static_cast<uint64_t>(fy) << 32) | static_cast<uint32_t>(fx)),
                        in.pass_index);
}

// The camera's sequence of a pixel. Its first point (next5) is the ray's
// jitter and the first light sample where the ray lands: the direct-light step draws it again.
inline SampleStream camera_samples(const PassInput& in, int fx, int fy) {
    return pixel_samples(mix64(in.settings.seed * 2 + 1), in, fx, fy);
}

// The camera ray of full-frame pixel (fx, fy) at pass `sample` (its jitter and
// lens point, the first points of its camera sequence), from the near clip
// plane: the camera pass takes its pass's; the denoiser's guides and the data
// passes follow the first passes'. `samples` goes on with the sequence.
struct PixelRay {
    SampleStream samples;
    Vec3 origin, direction;
    float t_far;   // beyond the origin, to the far clip plane
    float t_near;  // from the lens to the origin (the near clip plane)
};
inline PixelRay pixel_ray(const PassInput& in, int fx, int fy, uint64_t sample) {
    const PassInput at_sample{in.scene, in.camera, in.settings, in.methods, sample};
    PixelRay r{camera_samples(at_sample, fx, fy), {}, {}, 0, 0};
    const Sample2 jitter = r.samples.next5().jitter;
    const Sample2 lens = in.camera.has_depth_of_field() ? r.samples.next2() : Sample2{0.5f, 0.5f};
    const CameraRay ray = in.camera.generate_ray(fx + jitter.u, fy + jitter.v, lens);
    r.origin = ray.origin + ray.direction * ray.t_near;
    r.direction = ray.direction;
    r.t_far = ray.t_far - ray.t_near;
    r.t_near = ray.t_near;
    return r;
}

// Whole rows [row_begin, row_end) of the crop window: a tile of a pass. Its points live only
// while the tile is worked on, point (row, column) at local(row, column).
struct RowBlock {
    int row_begin, row_end, width;
    size_t size() const { return static_cast<size_t>(row_end - row_begin) * width; }
    size_t local(int row, int column) const { return static_cast<size_t>(row - row_begin) * width + column; }
    size_t pixel(int row, int column) const { return static_cast<size_t>(row) * width + column; }
};

// The row of an output image that holds crop-window row `row`: Blender's passes run bottom-up.
inline size_t output_row(int row, int height, bool bottom_up) {
    return static_cast<size_t>(bottom_up ? height - 1 - row : row);
}

}  // namespace appm
