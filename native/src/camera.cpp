#include "camera.h"

#include <cmath>
#include <stdexcept>

#include "bsdf.h"

namespace appm {

namespace {
[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }
Vec3 column(const float* m, int c) { return {m[c], m[4 + c], m[8 + c]}; }
}  // namespace

Camera::Camera(const CameraRecord& in) {
    validate_records(&in, 1, {});
    if (!(in.clip_start < in.clip_end)) fail("camera clip_start: must be below clip_end");
    if (in.aperture_radius > 0 && !(in.focus_distance > 0))
        fail("camera focus_distance: must be positive with an aperture");
    const float* matrix = &in.matrix_world[0][0];
    const bool orthographic = static_cast<Projection>(in.projection) == Projection::Orthographic;
    const auto fit = static_cast<SensorFit>(in.sensor_fit);

    position_ = column(matrix, 3);
    right_ = normalize(column(matrix, 0));
    up_ = normalize(column(matrix, 1));
    back_ = normalize(column(matrix, 2));
    if (length(right_) == 0 || length(up_) == 0 || length(back_) == 0)
        fail("camera matrix_world: the rotation part is degenerate (zero scale)");
    orthographic_ = orthographic;
    width_ = in.resolution[0];
    height_ = in.resolution[1];

    // Sensor fit: the fitted dimension gets the sensor size (or ortho scale),
    // the other follows the aspect ratio including the pixel aspect.
    float xr = width_ * in.pixel_aspect[0], yr = height_ * in.pixel_aspect[1];
    bool horizontal = fit == SensorFit::Horizontal || (fit == SensorFit::Auto && xr >= yr);
    float sensor = fit == SensorFit::Vertical ? in.sensor_height : in.sensor_width;
    float half_fitted = orthographic_ ? 0.5f * in.ortho_scale : sensor / (2.0f * in.lens);
    if (horizontal) {
        half_width_ = half_fitted;
        half_height_ = half_fitted * yr / xr;
    } else {
        half_height_ = half_fitted;
        half_width_ = half_fitted * xr / yr;
    }
    // Shift is a fraction of the fitted dimension's full extent.
    offset_x_ = in.shift_x * 2.0f * half_fitted;
    offset_y_ = in.shift_y * 2.0f * half_fitted;
    clip_start_ = in.clip_start;
    clip_end_ = in.clip_end;
    aperture_radius_ = in.aperture_radius;
    focus_distance_ = in.focus_distance;
    pixel_spacing_ = std::sqrt((2.0f * half_width_ / width_) * (2.0f * half_height_ / height_));

    crop_x_min_ = in.crop[0];
    crop_y_min_ = in.crop[1];
    int x_max = in.crop[2] < 0 ? width_ : in.crop[2];
    int y_max = in.crop[3] < 0 ? height_ : in.crop[3];
    if (crop_x_min_ < 0 || crop_y_min_ < 0 || x_max > width_ || y_max > height_ || crop_x_min_ >= x_max ||
        crop_y_min_ >= y_max)
        fail("camera crop: (" + std::to_string(in.crop[0]) + ", " + std::to_string(in.crop[1]) + ", " +
             std::to_string(in.crop[2]) + ", " + std::to_string(in.crop[3]) +
             ") is empty or outside the frame " + std::to_string(width_) + "x" + std::to_string(height_));
    crop_width_ = x_max - crop_x_min_;
    crop_height_ = y_max - crop_y_min_;
}

CameraRay Camera::generate_ray(float x, float y, Sample2 lens) const {
    float sx = (2.0f * x / width_ - 1.0f) * half_width_ + offset_x_;
    float sy = (1.0f - 2.0f * y / height_) * half_height_ + offset_y_;
    Vec3 origin_camera, direction_camera;  // camera space: x right, y up, looking along -z
    if (orthographic_) {
        origin_camera = {sx, sy, 0};
        direction_camera = {0, 0, -1};
    } else {
        origin_camera = {0, 0, 0};
        direction_camera = normalize(Vec3{sx, sy, -1});
    }
    if (aperture_radius_ > 0) {
        // Thin lens: every ray through the film point meets at the focal plane.
        float depth_scale = focus_distance_ / -direction_camera.z;
        Vec3 focus = origin_camera + direction_camera * depth_scale;
        float lx, ly;
        sample_unit_disk(lens, lx, ly);
        origin_camera = origin_camera + Vec3{lx * aperture_radius_, ly * aperture_radius_, 0};
        direction_camera = normalize(focus - origin_camera);
    }
    CameraRay ray;
    ray.origin = position_ + right_ * origin_camera.x + up_ * origin_camera.y + back_ * origin_camera.z;
    ray.direction = normalize(right_ * direction_camera.x + up_ * direction_camera.y + back_ * direction_camera.z);
    // Clip planes limit planar depth, not distance.
    float depth_per_distance = -direction_camera.z;
    ray.t_near = clip_start_ / depth_per_distance;
    ray.t_far = clip_end_ / depth_per_distance;
    return ray;
}

}  // namespace appm
