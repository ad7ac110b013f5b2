#include "light_sampling.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "bsdf.h"

namespace appm {

namespace {

// A sampled point y of a surface emitter with radiance L and unit normal n_light
// (the side it emits to, or either side when two_sided), chosen with area
// density 1 / area: Li cos_r / pdf_omega = L cos_r cos_l area / d^2.
LightSample from_area_point(Vec3 point, Vec3 normal, Vec3 y, Vec3 n_light, bool two_sided, Vec3 radiance,
                            float area) {
    LightSample ls;
    Vec3 to_light = y - point;
    float d2 = dot(to_light, to_light);
    if (!(d2 > 0)) return ls;
    float d = std::sqrt(d2);
    ls.direction = to_light / d;
    ls.distance = d;
    float cos_light = -dot(ls.direction, n_light);  // > 0 when the light faces the receiver
    if (two_sided) cos_light = std::fabs(cos_light);
    float cos_receiver = dot(ls.direction, normal);
    if (cos_light <= 0 || cos_receiver <= 0 || !(area > 0)) return ls;
    ls.pdf = d2 / (cos_light * area);
    ls.irradiance = radiance * (cos_receiver / ls.pdf);
    return ls;
}

// A delta light of intensity I (W/sr) at `position`.
LightSample from_point(Vec3 point, Vec3 normal, Vec3 position, Vec3 intensity) {
    LightSample ls;
    Vec3 to_light = position - point;
    float d2 = dot(to_light, to_light);
    if (!(d2 > 0)) return ls;
    float d = std::sqrt(d2);
    ls.direction = to_light / d;
    ls.distance = d;
    float cos_receiver = dot(ls.direction, normal);
    if (cos_receiver > 0) ls.irradiance = intensity * (cos_receiver / d2);
    return ls;
}

// Soft falloff: a disk of radius r and radiance I / (pi r^2) centred on the
// light and facing the receiver. The receiver is on its axis, so its
// irradiance is I cos / (d^2 + r^2) while the disk is above the horizon.
LightSample from_facing_disk(Vec3 point, Vec3 normal, Vec3 center, float r, Vec3 intensity, Sample2 s) {
    Vec3 axis = point - center;
    float d = length(axis);
    if (!(d > 0)) return {};
    axis = axis / d;
    Frame frame(axis);
    float x, y;
    sample_unit_disk(s, x, y);
    Vec3 on_disk = center + frame.t * (x * r) + frame.b * (y * r);
    float area = kPi * r * r;
    return from_area_point(point, normal, on_disk, axis, false, intensity / area, area);
}

// A spot's soft-falloff disk (radius r, radiance I / (pi r^2), facing the
// receiver), its points chosen by the spot's mask: on the rim of the cone a
// part of the disk is masked away, and a uniform point there is a coin toss.
// The mask varies across a small disk mostly along g, the spot's axis seen
// in the disk's plane: the disk is cut into kSlabs slabs of equal area across
// g, a slab is chosen by the mask at its middle (plus a floor, so that every
// slab keeps some density), and the point is uniform by area within it (so
// that where the mask is 1 all over, the estimate stays as exact as a
// uniform disk's).
constexpr int kSlabs = 16;

// x in [-1, 1] where the part of the unit disk with coordinate below x has area
// fraction f: f = 1/2 + (x sqrt(1 - x^2) + asin x) / pi, solved by bisection
// (once, for the slab table).
double disk_fraction_to_coordinate(double f) {
    double lo = -1, hi = 1;
    for (int i = 0; i < 60; ++i) {
        double x = 0.5 * (lo + hi);
        double value = 0.5 + (x * std::sqrt(std::max(0.0, 1.0 - x * x)) + std::asin(x)) / 3.14159265358979323846;
        (value < f ? lo : hi) = x;
    }
    return 0.5 * (lo + hi);
}

struct DiskSlabs {
    std::array<float, kSlabs + 1> bound;  // slab k spans [bound[k], bound[k + 1]], in units of r
    std::array<float, kSlabs> middle;     // of equal area on either side
    DiskSlabs() {
        for (int k = 0; k <= kSlabs; ++k) bound[k] = static_cast<float>(disk_fraction_to_coordinate(double(k) / kSlabs));
        for (int k = 0; k < kSlabs; ++k)
            middle[k] = static_cast<float>(disk_fraction_to_coordinate((k + 0.5) / kSlabs));
    }
};

LightSample from_masked_facing_disk(const Emitter& e, Vec3 point, Vec3 normal, Sample2 s) {
    Vec3 to_point = point - e.position;
    float d = length(to_point);
    if (!(d > 0)) return {};
    Vec3 facing = to_point / d;
    Vec3 g = e.axis_z - facing * dot(e.axis_z, facing);
    float g_length = length(g);
    if (!(g_length > 1e-6f)) return from_facing_disk(point, normal, e.position, e.radius, e.intensity, s);
    g = g / g_length;
    Vec3 h = cross(facing, g);
    static const DiskSlabs slabs;
    auto mask_at = [&](Vec3 x) {
        Vec3 from_light = point - x;
        return spot_mask(dot(from_light, e.axis_z) / length(from_light), e.cos_half_angle, e.spot_blend);
    };
    std::array<float, kSlabs> weight;
    float highest = 0;
    for (int k = 0; k < kSlabs; ++k) {
        weight[k] = mask_at(e.position + g * (slabs.middle[k] * e.radius));
        highest = std::max(highest, weight[k]);
    }
    float total = 0;
    for (int k = 0; k < kSlabs; ++k) {
        weight[k] += 0.05f * highest + 1e-6f;
        total += weight[k];
    }
    // The slab by the first coordinate, then that coordinate again within it.
    float u = s.u * total;
    int slab = 0;
    while (slab < kSlabs - 1 && u >= weight[slab]) u -= weight[slab++];
    float within = std::clamp(u / weight[slab], 0.0f, 1.0f);
    // The coordinate across g at that area fraction: Newton steps on the disk's
    // fraction f(x) = 1/2 + (x sqrt(1 - x^2) + asin x) / pi from the slab's
    // linear guess (a thin slab: a few steps reach float precision).
    const float target = (slab + within) / kSlabs;
    float x0 = slabs.bound[slab], x1 = slabs.bound[slab + 1];
    float x = x0 + within * (x1 - x0);
    for (int i = 0; i < 4; ++i) {
        float root = std::sqrt(std::max(0.0f, 1.0f - x * x));
        float slope = 2.0f * root / kPi;
        if (!(slope > 1e-6f)) break;
        x = std::clamp(x - (0.5f + (x * root + std::asin(x)) / kPi - target) / slope, x0, x1);
    }
    float half_chord = std::sqrt(std::max(0.0f, 1.0f - x * x));
    float y = (2.0f * s.v - 1.0f) * half_chord;
    Vec3 on_disk = e.position + (g * x + h * y) * e.radius;
    // Area density: the slab's probability over its area, pi r^2 / kSlabs.
    float area = kPi * e.radius * e.radius;
    float density = weight[slab] / total * kSlabs / area;
    LightSample ls = from_area_point(point, normal, on_disk, facing, false, e.intensity / area, 1.0f / density);
    ls.irradiance *= mask_at(on_disk);
    return ls;
}

}  // namespace

Vec3 sample_uniform_cone(Vec3 axis, float one_minus_cos_max, Sample2 s) {
    float one_minus_cos = s.u * one_minus_cos_max;
    float cos_theta = 1.0f - one_minus_cos;
    float sin_theta = std::sqrt(std::max(0.0f, one_minus_cos * (2.0f - one_minus_cos)));
    float phi = 2.0f * kPi * s.v;
    return Frame(axis).to_world({sin_theta * std::cos(phi), sin_theta * std::sin(phi), cos_theta});
}

LightSample sample_light(const Emitter& e, Vec3 point, Vec3 normal, Sample2 s) {
    switch (e.kind) {
        case Emitter::Kind::Point:
            if (e.soft_falloff) return from_facing_disk(point, normal, e.position, e.radius, e.intensity, s);
            return from_point(point, normal, e.position, e.intensity);
        case Emitter::Kind::Spot: {
            // The mask follows the direction from the sampled point of the
            // light, as in Cycles: the light's size softens the cone's rim.
            if (e.soft_falloff && e.radius > 0) return from_masked_facing_disk(e, point, normal, s);
            // A point: the mask follows the direction from the light's centre, as the photons do.
            Vec3 to_point = point - e.position;
            float d = length(to_point);
            if (!(d > 0)) return {};
            float mask = spot_mask(dot(to_point, e.axis_z) / d, e.cos_half_angle, e.spot_blend);
            if (mask <= 0) return {};
            LightSample ls = from_point(point, normal, e.position, e.intensity);
            ls.irradiance *= mask;
            return ls;
        }
        case Emitter::Kind::Sphere: {
            // Uniform in the cone of directions the sphere subtends.
            Vec3 to_center = e.position - point;
            float d2 = dot(to_center, to_center);
            float r2 = e.radius * e.radius;
            if (!(d2 > r2)) return {};  // inside the sphere: it does not light its inside
            float d = std::sqrt(d2);
            Vec3 axis = to_center / d;
            float sin2_max = r2 / d2;
            float cos_max = std::sqrt(std::max(0.0f, 1.0f - sin2_max));
            float one_minus_cos_max = sin2_max / (1.0f + cos_max);  // without cancellation
            LightSample ls;
            ls.direction = sample_uniform_cone(axis, one_minus_cos_max, s);
            // Distance to the sphere along it (near root).
            float b = dot(ls.direction, to_center);
            float disc = std::max(0.0f, b * b - (d2 - r2));
            ls.distance = b - std::sqrt(disc);
            float cos_receiver = dot(ls.direction, normal);
            ls.pdf = 1.0f / (2.0f * kPi * one_minus_cos_max);
            if (cos_receiver > 0 && one_minus_cos_max > 0) ls.irradiance = e.radiance * (cos_receiver / ls.pdf);
            return ls;
        }
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse: {
            Vec3 on_light = sample_area_light_point(e, s);
            return from_area_point(point, normal, on_light, e.axis_z, false, e.radiance, e.area);
        }
        case Emitter::Kind::Sun: {
            LightSample ls;
            ls.distance = INFINITY;
            if (e.sun_one_minus_cos > 0) {
                // A cone of directions of uniform radiance S / (pi sin^2(angle / 2)):
                // irradiance S on a surface facing its centre.
                ls.direction = sample_uniform_cone(-e.axis_z, e.sun_one_minus_cos, s);
                ls.pdf = 1.0f / (2.0f * kPi * e.sun_one_minus_cos);
                float cos_receiver = dot(ls.direction, normal);
                if (cos_receiver > 0) ls.irradiance = e.radiance * (cos_receiver / ls.pdf);
            } else {
                ls.direction = -e.axis_z;
                float cos_receiver = dot(ls.direction, normal);
                if (cos_receiver > 0) ls.irradiance = e.irradiance * cos_receiver;
            }
            return ls;
        }
        case Emitter::Kind::Triangle: {
            float su = std::sqrt(s.u);
            Vec3 y = e.vertices[0] * (1.0f - su) + e.vertices[1] * (su * (1.0f - s.v)) + e.vertices[2] * (su * s.v);
            return from_area_point(point, normal, y, e.axis_z, true, e.radiance, e.area);
        }
        case Emitter::Kind::World: {
            LightSample ls;
            ls.distance = INFINITY;
            if (e.environment) {
                // By the map's density (half of its directions are below a receiver's horizon).
                float pdf = 0;
                ls.direction = e.environment->sample(s, pdf);
                float cos_receiver = dot(ls.direction, normal);
                if (cos_receiver > 0 && pdf > 0) {
                    ls.pdf = pdf;
                    ls.irradiance = e.environment->radiance(ls.direction) * (cos_receiver / pdf);
                }
                return ls;
            }
            // Uniform: cosine-weighted about the normal, Li cos / pdf = L pi.
            ls.direction = Frame(normal).to_world(sample_cosine_hemisphere(s));
            float cos_receiver = dot(ls.direction, normal);
            if (cos_receiver > 0) {
                ls.pdf = cos_receiver / kPi;
                ls.irradiance = e.radiance * kPi;
            }
            return ls;
        }
    }
    return {};
}

float light_pdf(const Emitter& e, Vec3 point, Vec3 normal, Vec3 direction, float distance) {
    switch (e.kind) {
        case Emitter::Kind::Point: {
            if (!e.soft_falloff) return 0;
            // The disk of radius r through the centre, facing the receiver (from_facing_disk).
            Vec3 axis = point - e.position;
            float d = length(axis);
            if (!(d > 0)) return 0;
            axis = axis / d;
            float cos_light = -dot(direction, axis);
            if (cos_light <= 0) return 0;
            float t = d / cos_light;
            Vec3 offset = point + direction * t - e.position;
            if (dot(offset, offset) > e.radius * e.radius) return 0;
            return t * t / (cos_light * kPi * e.radius * e.radius);
        }
        case Emitter::Kind::Sphere: {
            Vec3 to_center = e.position - point;
            float d2 = dot(to_center, to_center), r2 = e.radius * e.radius;
            if (!(d2 > r2)) return 0;
            float sin2_max = r2 / d2;
            float cos_max = std::sqrt(std::max(0.0f, 1.0f - sin2_max));
            float one_minus_cos_max = sin2_max / (1.0f + cos_max);
            if (dot(direction, to_center) < cos_max * std::sqrt(d2)) return 0;  // outside the cone
            return 1.0f / (2.0f * kPi * one_minus_cos_max);
        }
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse:
        case Emitter::Kind::Triangle: {
            // Uniform by area: d^2 / (cos_light area).
            float cos_light = -dot(direction, e.axis_z);
            if (e.kind == Emitter::Kind::Triangle) cos_light = std::fabs(cos_light);
            if (cos_light <= 0 || !(e.area > 0) || !std::isfinite(distance)) return 0;
            return distance * distance / (cos_light * e.area);
        }
        case Emitter::Kind::World:
            return e.environment ? e.environment->pdf(direction) : std::max(0.0f, dot(direction, normal)) / kPi;
        default: return 0;
    }
}

}  // namespace appm
