// Blender's camera model: perspective or orthographic, sensor fit, shift,
// pixel aspect, planar clipping, optional thin-lens depth of field, and a crop
// window (border render). Film coordinates are pixels of the full frame with
// row 0 at the top.
#pragma once
#include <cmath>
#include <string>

#include "sampler.h"
#include "scene_records.h"
#include "vec3.h"

namespace appm {

struct CameraRay {
    Vec3 origin, direction;  // direction is unit length
    float t_near, t_far;     // clip planes converted to distances along this ray
};

class Camera {
public:
    explicit Camera(const CameraRecord& record);  // throws std::invalid_argument naming the field

    // A ray through film position (x, y) in pixels; `lens` is used for depth of field.
    CameraRay generate_ray(float x, float y, Sample2 lens) const;

    // Approximate width of one pixel on a surface at distance t along a ray.
    float pixel_footprint(float t) const { return orthographic_ ? pixel_spacing_ : pixel_spacing_ * t; }

    // A world direction in Cycles' camera space: x right, y up, z along the view.
    Vec3 to_camera_space(Vec3 d) const { return {dot(d, right_), dot(d, up_), -dot(d, back_)}; }

    // Cycles' Depth pass: the point's depth along the view axis.
    float view_depth(Vec3 p) const { return -dot(p - position_, back_); }
    // Cycles' distance for the Mist pass: from the camera, or along the view axis when orthographic.
    float mist_distance(Vec3 p) const {
        return orthographic_ ? std::fabs(dot(p - position_, back_)) : length(p - position_);
    }

    bool has_depth_of_field() const { return aperture_radius_ > 0; }
    int full_width() const { return width_; }
    int full_height() const { return height_; }
    int crop_x() const { return crop_x_min_; }
    int crop_y() const { return crop_y_min_; }
    int width() const { return crop_width_; }
    int height() const { return crop_height_; }

private:
    Vec3 right_, up_, back_, position_;  // orthonormal camera frame; looks along -back
    bool orthographic_;
    int width_, height_;
    int crop_x_min_, crop_y_min_, crop_width_, crop_height_;
    float half_width_, half_height_;  // image plane half extents (at unit depth, or world units if ortho)
    float offset_x_, offset_y_;       // shift
    float clip_start_, clip_end_;
    float aperture_radius_, focus_distance_;
    float pixel_spacing_;
};

}  // namespace appm
