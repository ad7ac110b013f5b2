#include "lights.h"

#include <algorithm>
#include <cmath>

#include "bsdf.h"
#include "light_sampling.h"

namespace appm {

namespace {

Vec3 matrix_column(const float* m, int column) { return {m[column], m[4 + column], m[8 + column]}; }

float smoothstep01(float x) {
    x = std::clamp(x, 0.0f, 1.0f);
    return x * x * (3.0f - 2.0f * x);
}

// Integral of the spot mask over the sphere of directions, by the midpoint
// rule in cos(theta): the mask depends on theta only.
double spot_solid_angle(float cos_half_angle, float blend) {
    const int steps = 4096;
    double total = 0, width = (1.0 - cos_half_angle) / steps;
    for (int i = 0; i < steps; ++i) {
        float c = static_cast<float>(cos_half_angle + (i + 0.5) * width);
        total += spot_mask(c, cos_half_angle, blend) * width;
    }
    return 2.0 * kPiD * total;
}

// A point uniformly on a disk of radius r perpendicular to unit vector axis.
Vec3 disk_point(Vec3 center, Vec3 axis, float r, Sample2 s) {
    Frame frame(axis);
    float x, y;
    sample_unit_disk(s, x, y);
    return center + frame.t * (x * r) + frame.b * (y * r);
}

// The cone of directions from `from` that can meet a sphere (its axis and
// 1 - cos of its half angle), for a sphere of radius `radius` grown by
// `margin`; false when `from` is within that grown sphere (every direction can).
bool cone_to_sphere(Vec3 from, Vec3 center, float radius, float margin, Vec3& axis, float& one_minus_cos) {
    Vec3 to_center = center - from;
    float d2 = dot(to_center, to_center), reach = radius + margin;
    if (!(d2 > reach * reach * 1.0001f)) return false;
    float d = std::sqrt(d2);
    axis = to_center / d;
    float sin2 = reach * reach / d2;
    one_minus_cos = sin2 / (1.0f + std::sqrt(1.0f - sin2));  // without cancellation
    return true;
}

// Half the diagonal of an area light's parallelogram: a sphere about its centre holds it.
float area_light_reach(const Emitter& e) {
    return std::max(length(e.axis_x + e.axis_y), length(e.axis_x - e.axis_y));
}

}  // namespace

float spot_mask(float cos_theta, float cos_half_angle, float blend) {
    if (cos_theta <= cos_half_angle) return 0.0f;
    if (blend <= 0) return 1.0f;
    return smoothstep01((cos_theta - cos_half_angle) / ((1.0f - cos_half_angle) * blend));
}

Emitter make_light_emitter(const LightRecord& light, const SceneBounds& bounds) {
    Emitter e{};
    e.casts_shadow = light.cast_shadow != 0;
    const float* matrix = &light.matrix[0][0];
    e.position = matrix_column(matrix, 3);
    Vec3 local_x = matrix_column(matrix, 0);
    Vec3 local_y = matrix_column(matrix, 1);
    Vec3 local_z = matrix_column(matrix, 2);
    e.axis_z = normalize(-local_z);  // lights face local -Z
    Frame frame(e.axis_z);
    e.axis_x = frame.t;
    e.axis_y = frame.b;
    e.aim_center = bounds.center;
    e.aim_radius = bounds.radius;
    const Vec3 p{light.strength[0], light.strength[1], light.strength[2]};
    const auto kind = static_cast<LightKind>(light.kind);
    const auto shape = static_cast<AreaShape>(light.area_shape);
    switch (kind) {
        case LightKind::Point:
        case LightKind::Spot: {
            // Intensity P / (4 pi) W/sr (P / pi without normalize).
            e.intensity = light.normalize ? p / (4.0f * kPi) : p / kPi;
            e.soft_falloff = light.soft_falloff != 0 && light.radius > 0;
            if (e.soft_falloff) {
                e.radius = light.radius;
                e.radiance = e.intensity / (kPi * light.radius * light.radius);  // as seen in mirrors
            }
            if (kind == LightKind::Spot) {
                e.kind = Emitter::Kind::Spot;
                e.cos_half_angle = std::cos(0.5f * light.spot_size);
                e.spot_blend = light.spot_blend;
                e.power = e.intensity * static_cast<float>(spot_solid_angle(e.cos_half_angle, e.spot_blend));
            } else if (light.radius > 0 && !e.soft_falloff) {
                // A sphere of radiance I / (pi r^2): the same total power as the point.
                e.kind = Emitter::Kind::Sphere;
                e.radius = light.radius;
                e.radiance = e.intensity / (kPi * light.radius * light.radius);
                e.power = e.intensity * (4.0f * kPi);
            } else {
                e.kind = Emitter::Kind::Point;
                e.power = e.intensity * (4.0f * kPi);
            }
            break;
        }
        case LightKind::Area: {
            bool ellipse = shape == AreaShape::Disk || shape == AreaShape::Ellipse;
            bool square = shape == AreaShape::Square || shape == AreaShape::Disk;
            float sx = light.area_size[0], sy = square ? light.area_size[0] : light.area_size[1];
            // World-space half extents: the matrix scale is part of the size.
            e.axis_x = local_x * (0.5f * sx);
            e.axis_y = local_y * (0.5f * sy);
            float parallelogram = 4.0f * length(cross(e.axis_x, e.axis_y));
            e.area = ellipse ? parallelogram * (kPi / 4.0f) : parallelogram;
            e.kind = ellipse ? Emitter::Kind::AreaEllipse : Emitter::Kind::AreaRectangle;
            // One-sided radiance P / (pi A) (P / pi without normalize).
            e.radiance = light.normalize ? (e.area > 0 ? p / (kPi * e.area) : Vec3{}) : p / kPi;
            e.power = e.radiance * (kPi * e.area);
            break;
        }
        case LightKind::Sun: {
            // Parallel light over a disk that covers the scene's bounding sphere.
            e.kind = Emitter::Kind::Sun;
            e.irradiance = p;
            e.radius = bounds.radius;
            e.position = bounds.center;
            e.start_distance = 1.01f * bounds.radius;
            e.cos_half_angle = 1.0f;
            if (light.sun_angle > 0) {
                // A cone of directions of half angle a and uniform radiance
                // S / (pi sin^2 a): irradiance S on a surface facing the sun. Photons
                // tilted by up to a must still cover the bounding sphere R: their
                // disk (1.01 R behind the centre) grows to R / cos a + 1.01 R tan a.
                float half = 0.5f * std::min(light.sun_angle, kPi);
                e.cos_half_angle = std::cos(half);
                float sin_quarter = std::sin(0.5f * half);
                e.sun_one_minus_cos = 2.0f * sin_quarter * sin_quarter;  // without cancellation
                float sin_half = std::sin(half);
                e.radiance = p / (kPi * sin_half * sin_half);
                // Beyond 85 degrees (a sky more than a sun) the disk stops growing: the
                // grazing photons it misses carry almost no flux (cosine-weighted).
                float covered = std::min(half, 85.0f * kPi / 180.0f);
                e.radius = bounds.radius * (1.0f / std::cos(covered) + 1.01f * std::tan(covered));
            }
            e.power = p * (kPi * e.radius * e.radius);
            break;
        }
    }
    return e;
}

Emitter make_triangle_emitter(Vec3 a, Vec3 b, Vec3 c, Vec3 radiance) {
    Emitter e{};
    e.kind = Emitter::Kind::Triangle;
    e.vertices[0] = a;
    e.vertices[1] = b;
    e.vertices[2] = c;
    Vec3 n = cross(b - a, c - a);
    e.area = 0.5f * length(n);
    e.axis_z = normalize(n);
    e.radiance = radiance;
    e.power = radiance * (2.0f * kPi * e.area);  // both sides
    e.aimed_power = e.power;  // scene geometry: inside the aim sphere
    return e;
}

Emitter make_world_emitter(Vec3 radiance, const SceneBounds& bounds,
                           std::shared_ptr<const EnvironmentMap> environment) {
    Emitter e{};
    e.kind = Emitter::Kind::World;
    e.radiance = environment ? environment->mean_radiance() : radiance;
    e.environment = std::move(environment);
    e.position = bounds.center;
    e.radius = bounds.radius;
    // Flux through the bounding sphere from a constant environment:
    // L * (4 pi directions) * (pi R^2 cross-section).
    e.power = e.radiance * (4.0f * kPi * kPi * bounds.radius * bounds.radius);
    e.aimed_power = e.power;  // already over the scene's disk
    return e;
}

Vec3 sample_area_light_point(const Emitter& e, Sample2 s) {
    float x, y;
    if (e.kind == Emitter::Kind::AreaEllipse) {
        sample_unit_disk(s, x, y);
    } else {
        x = 2.0f * s.u - 1.0f;
        y = 2.0f * s.v - 1.0f;
    }
    return e.position + e.axis_x * x + e.axis_y * y;
}

EmittedPhoton emit_photon(const Emitter& e, SampleStream& samples) {
    Sample2 s_position = samples.next2();
    Sample2 s_direction = samples.next2();
    EmittedPhoton photon;
    if (e.soft_falloff) photon.soft_radius2 = e.radius * e.radius;
    switch (e.kind) {
        case Emitter::Kind::Point:
        case Emitter::Kind::Sphere: {
            // Directions uniform (intensity I every way), within the cone that can
            // meet the scene's sphere when the light is outside it: power I times
            // the cone's solid angle. A sphere of radius r sends I from its disk
            // facing each direction: the origin uniform on that disk, lifted onto
            // the sphere, and the cone is that to the scene's sphere grown by r.
            Vec3 axis;
            float one_minus_cos;
            float r = e.kind == Emitter::Kind::Sphere ? e.radius : 0.0f;
            if (cone_to_sphere(e.position, e.aim_center, e.aim_radius, r, axis, one_minus_cos)) {
                photon.direction = sample_uniform_cone(axis, one_minus_cos, s_direction);
                photon.power = e.intensity * (2.0f * kPi * one_minus_cos);
            } else {
                photon.direction = sample_uniform_sphere(s_direction);
                photon.power = e.intensity * (4.0f * kPi);
            }
            photon.origin = e.position;
            if (r > 0) {
                Frame frame(photon.direction);
                float x, y;
                sample_unit_disk(s_position, x, y);
                float lift = std::sqrt(std::max(0.0f, 1.0f - x * x - y * y));
                photon.origin = e.position + (frame.t * x + frame.b * y + frame.n * lift) * r;
            }
            break;
        }
        case Emitter::Kind::Spot: {
            // Uniform in the spot's cone weighted by the mask, or, when the
            // cone towards the scene's sphere is the narrower, uniform in that.
            photon.origin = e.position;
            float spot_one_minus_cos = 1.0f - e.cos_half_angle;
            Vec3 axis;
            float one_minus_cos;
            bool aimed = cone_to_sphere(e.position, e.aim_center, e.aim_radius, 0.0f, axis, one_minus_cos);
            if (aimed && one_minus_cos < spot_one_minus_cos) {
                photon.direction = sample_uniform_cone(axis, one_minus_cos, s_direction);
                float mask = spot_mask(dot(photon.direction, e.axis_z), e.cos_half_angle, e.spot_blend);
                photon.power = e.intensity * (mask * 2.0f * kPi * one_minus_cos);
            } else {
                photon.direction = sample_uniform_cone(e.axis_z, spot_one_minus_cos, s_direction);
                float mask = spot_mask(dot(photon.direction, e.axis_z), e.cos_half_angle, e.spot_blend);
                // Outside the cone to the scene's sphere it could only miss.
                bool may_meet = !aimed || dot(photon.direction, axis) >= 1.0f - one_minus_cos;
                photon.power = may_meet ? e.intensity * (mask * 2.0f * kPi * spot_one_minus_cos) : Vec3{};
            }
            break;
        }
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse: {
            photon.origin = sample_area_light_point(e, s_position);
            Vec3 axis;
            float one_minus_cos;
            if (cone_to_sphere(e.position, e.aim_center, e.aim_radius, area_light_reach(e), axis, one_minus_cos)) {
                // Wholly outside the scene's sphere: from this point, uniform in the
                // cone that can meet it, weighted by the radiance's cosine: L cos A omega.
                cone_to_sphere(photon.origin, e.aim_center, e.aim_radius, 0.0f, axis, one_minus_cos);
                photon.direction = sample_uniform_cone(axis, one_minus_cos, s_direction);
                float cosine = dot(photon.direction, e.axis_z);
                photon.power = cosine > 0 ? e.radiance * (cosine * e.area * 2.0f * kPi * one_minus_cos) : Vec3{};
            } else {
                photon.direction = Frame(e.axis_z).to_world(sample_cosine_hemisphere(s_direction));
                photon.power = e.power;
            }
            break;
        }
        case Emitter::Kind::Sun:
            photon.direction = e.axis_z;
            if (e.sun_one_minus_cos > 0) {
                // Within the cone, in proportion to radiance times the cosine to the
                // axis (the flux through the disk): uniform on a disk of radius sin a, lifted.
                float x, y, sin_half = std::sqrt(e.sun_one_minus_cos * (2.0f - e.sun_one_minus_cos));
                sample_unit_disk(s_direction, x, y);
                x *= sin_half;
                y *= sin_half;
                photon.direction = Frame(e.axis_z).to_world({x, y, std::sqrt(std::max(0.0f, 1.0f - x * x - y * y))});
            }
            photon.origin = disk_point(e.position - e.axis_z * e.start_distance, e.axis_z, e.radius, s_position);
            photon.power = e.power;
            break;
        case Emitter::Kind::Triangle: {
            // Uniform on the triangle (square-root warp), either side with
            // probability 1/2, cosine-weighted about that side's normal.
            float su = std::sqrt(s_position.u);
            photon.origin = e.vertices[0] * (1.0f - su) + e.vertices[1] * (su * (1.0f - s_position.v)) +
                            e.vertices[2] * (su * s_position.v);
            Vec3 normal = samples.next1() < 0.5f ? e.axis_z : -e.axis_z;
            photon.direction = Frame(normal).to_world(sample_cosine_hemisphere(s_direction));
            photon.power = e.power;
            break;
        }
        case Emitter::Kind::World: {
            // A direction towards the world (uniform, or by the map), then a point of the disk
            // covering the scene across it: the flux L(w) pi R^2 per solid angle, over its density.
            Vec3 toward_world;
            if (e.environment) {
                float pdf = 0;
                toward_world = e.environment->sample(s_direction, pdf);
                photon.power = e.environment->radiance(toward_world) * (kPi * e.radius * e.radius / pdf);
            } else {
                toward_world = sample_uniform_sphere(s_direction);
                photon.power = e.power;
            }
            photon.direction = -toward_world;
            photon.origin = disk_point(e.position + toward_world * (1.01f * e.radius), toward_world, e.radius,
                                       s_position);
            break;
        }
    }
    return photon;
}

float visible_light_distance(const Emitter& e, Vec3 origin, Vec3 direction) {
    if (e.kind == Emitter::Kind::AreaRectangle || e.kind == Emitter::Kind::AreaEllipse) {
        float facing = dot(direction, e.axis_z);
        if (facing >= 0) return -1;  // one-sided: seen only from the side it lights
        float t = dot(e.position - origin, e.axis_z) / facing;
        if (!(t > 0)) return -1;
        // Coordinates in the light's half-extent axes (they may be skewed by the matrix).
        Vec3 d = origin + direction * t - e.position;
        Vec3 n = cross(e.axis_x, e.axis_y);
        float inv = 1.0f / dot(n, n);
        float x = dot(cross(d, e.axis_y), n) * inv, y = dot(cross(e.axis_x, d), n) * inv;
        bool inside = e.kind == Emitter::Kind::AreaEllipse ? x * x + y * y <= 1.0f
                                                            : std::fabs(x) <= 1.0f && std::fabs(y) <= 1.0f;
        return inside ? t : -1;
    }
    if (e.kind == Emitter::Kind::Sphere || (e.kind == Emitter::Kind::Point && e.soft_falloff)) {
        Vec3 oc = origin - e.position;
        float b = dot(oc, direction), c = dot(oc, oc) - e.radius * e.radius;
        float discriminant = b * b - c;
        if (discriminant < 0) return -1;
        return -b - std::sqrt(discriminant);
    }
    return -1;
}

Vec3 aimed_photon_power(const Emitter& e) {
    Vec3 axis;
    float one_minus_cos;
    switch (e.kind) {
        case Emitter::Kind::Point:
        case Emitter::Kind::Sphere:
            if (cone_to_sphere(e.position, e.aim_center, e.aim_radius,
                               e.kind == Emitter::Kind::Sphere ? e.radius : 0.0f, axis, one_minus_cos))
                return e.intensity * (2.0f * kPi * one_minus_cos);
            return e.power;
        case Emitter::Kind::Spot:
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse: {
            if (e.kind == Emitter::Kind::Spot
                    ? !cone_to_sphere(e.position, e.aim_center, e.aim_radius, 0.0f, axis, one_minus_cos)
                    : !cone_to_sphere(e.position, e.aim_center, e.aim_radius, area_light_reach(e), axis, one_minus_cos))
                return e.power;
            // The mean of a fixed set of photons (it only shares photons among emitters:
            // each photon's own power keeps the image unbiased).
            const int count = 4096;
            Vec3 sum{0, 0, 0};
            for (int i = 0; i < count; ++i) {
                SampleStream samples(0x5eed, static_cast<uint64_t>(i));
                sum += emit_photon(e, samples).power;
            }
            return sum * (1.0f / count);
        }
        default: return e.power;
    }
}

EmitterDistribution::EmitterDistribution(const std::vector<Emitter>& emitters) {
    cumulative_.reserve(emitters.size());
    for (const Emitter& e : emitters) {
        total_ += std::max(0.0f, luminance(e.aimed_power));
        cumulative_.push_back(total_);
    }
}

EmitterDistribution::EmitterDistribution(const std::vector<double>& weights) {
    cumulative_.reserve(weights.size());
    for (double w : weights) {
        total_ += std::max(0.0, w);
        cumulative_.push_back(total_);
    }
}

float EmitterDistribution::probability(uint32_t i) const {
    double previous = i == 0 ? 0.0 : cumulative_[i - 1];
    return static_cast<float>((cumulative_[i] - previous) / total_);
}

uint32_t EmitterDistribution::sample(float u, float& probability) const {
    double target = u * total_;
    auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
    size_t i = std::min<size_t>(it - cumulative_.begin(), cumulative_.size() - 1);
    // Skip emitters of zero power that share the cumulative value.
    double previous = i == 0 ? 0.0 : cumulative_[i - 1];
    probability = static_cast<float>((cumulative_[i] - previous) / total_);
    return static_cast<uint32_t>(i);
}

}  // namespace appm
