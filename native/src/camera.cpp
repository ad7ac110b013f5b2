#include "camera.h"

#include <cmath>
#include <stdexcept>

#include "bsdf.h"

namespace appm {

namespace {
[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }
Vec3 column(const float* m, int c) { return {m[c], m[4 + c], m[8 + c]}; }
}  // namespace

Camera::Camera(const CameraInput& in) {
    for (int i = 0; i < 16; ++i)
        if (!std::isfinite(in.matrix_world[i]))
            fail("camera matrix_world: value at index " + std::to_string(i) + " is not finite");
    if (in.width <= 0 || in.height <= 0)
        fail("camera resolution: width and height must be positive, got " + std::to_string(in.width) + "x" +
             std::to_string(in.height));
    auto positive = [](const char* name, float v) {
        if (!(v > 0) || !std::isfinite(v)) fail(std::string("camera ") + name + ": must be positive and finite");
    };
    positive("lens", in.lens);
    positive("sensor_width", in.sensor_width);
    positive("sensor_height", in.sensor_height);
    positive("ortho_scale", in.ortho_scale);
    positive("pixel_aspect x", in.pixel_aspect_x);
    positive("pixel_aspect y", in.pixel_aspect_y);
    positive("clip_end", in.clip_end);
    if (!(in.clip_start >= 0) || !(in.clip_start < in.clip_end))
        fail("camera clip_start: must be >= 0 and below clip_end");
    if (!std::isfinite(in.shift_x) || !std::isfinite(in.shift_y)) fail("camera shift: must be finite");
    if (!(in.aperture_radius >= 0) || !std::isfinite(in.aperture_radius))
        fail("camera aperture_radius: must be >= 0 and finite");
    if (in.aperture_radius > 0) positive("focus_distance", in.focus_distance);
    if (in.sensor_fit != "AUTO" && in.sensor_fit != "HORIZONTAL" && in.sensor_fit != "VERTICAL")
        fail("camera sensor_fit: expected AUTO, HORIZONTAL or VERTICAL, got " + in.sensor_fit);

    position_ = column(in.matrix_world, 3);
    right_ = normalize(column(in.matrix_world, 0));
    up_ = normalize(column(in.matrix_world, 1));
    back_ = normalize(column(in.matrix_world, 2));
    if (length(right_) == 0 || length(up_) == 0 || length(back_) == 0)
        fail("camera matrix_world: the rotation part is degenerate (zero scale)");
    orthographic_ = in.orthographic;
    width_ = in.width;
    height_ = in.height;

    // Sensor fit: the fitted dimension gets the sensor size (or ortho scale),
    // the other follows the aspect ratio including the pixel aspect.
    float xr = in.width * in.pixel_aspect_x, yr = in.height * in.pixel_aspect_y;
    bool horizontal = in.sensor_fit == "HORIZONTAL" || (in.sensor_fit == "AUTO" && xr >= yr);
    float sensor = in.sensor_fit == "VERTICAL" ? in.sensor_height : in.sensor_width;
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

    crop_x_min_ = in.crop_x_min;
    crop_y_min_ = in.crop_y_min;
    int x_max = in.crop_x_max < 0 ? width_ : in.crop_x_max;
    int y_max = in.crop_y_max < 0 ? height_ : in.crop_y_max;
    if (crop_x_min_ < 0 || crop_y_min_ < 0 || x_max > width_ || y_max > height_ || crop_x_min_ >= x_max ||
        crop_y_min_ >= y_max)
        fail("camera crop: (" + std::to_string(in.crop_x_min) + ", " + std::to_string(in.crop_y_min) + ", " +
             std::to_string(in.crop_x_max) + ", " + std::to_string(in.crop_y_max) +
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
