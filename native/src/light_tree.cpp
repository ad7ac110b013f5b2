#include "light_tree.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace appm {

namespace {

using CosSin = LightTree::CosSin;

// The angle algebra of the importance, in cosines and sines (no acos per query).
CosSin of_cos(float c) {
    c = std::clamp(c, -1.0f, 1.0f);
    return {c, std::sqrt(std::max(0.0f, 1.0f - c * c))};
}
CosSin of_angle(float a) { return {std::cos(a), std::max(0.0f, std::sin(a))}; }
// max(a - b, 0), for a and b in [0, pi].
CosSin minus_clamped(CosSin a, CosSin b) {
    if (a.c >= b.c) return {1, 0};
    return {a.c * b.c + a.s * b.s, std::max(0.0f, a.s * b.c - a.c * b.s)};
}
// min(a + b, pi).
CosSin plus_clamped(CosSin a, CosSin b) {
    if (a.c <= -b.c) return {-1, 0};
    return {a.c * b.c - a.s * b.s, std::max(0.0f, a.s * b.c + a.c * b.s)};
}
float positive(float x) { return x > 0 ? x : 0.0f; }

float angle_between(Vec3 a, Vec3 b) { return std::acos(std::clamp(dot(a, b), -1.0f, 1.0f)); }

void grow(LightBounds& b, Vec3 p) {
    b.lower = {std::min(b.lower.x, p.x), std::min(b.lower.y, p.y), std::min(b.lower.z, p.z)};
    b.upper = {std::max(b.upper.x, p.x), std::max(b.upper.y, p.y), std::max(b.upper.z, p.z)};
}

// The measure of the cone of emission directions (Conty Estevez and Kulla, eq. 1).
float orientation_measure(float theta_o, float theta_e) {
    float theta_w = std::min(theta_o + theta_e, kPi);
    float so = std::sin(theta_o), co = std::cos(theta_o);
    return 2.0f * kPi * (1.0f - co) +
           0.5f * kPi * (2.0f * theta_w * so - std::cos(theta_o - 2.0f * theta_w) - 2.0f * theta_o * so + co);
}

float surface_area(const LightBounds& b) {
    Vec3 e = b.upper - b.lower;
    return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
}

Vec3 bounds_centroid(const LightBounds& b) { return (b.lower + b.upper) * 0.5f; }

// The corners of an area light's parallelogram (it holds the ellipse) or a
// triangle's vertices, with its centre and emitting normal.
int emitter_corners(const Emitter& e, std::array<Vec3, 4>& corners, Vec3& center) {
    if (e.kind == Emitter::Kind::Triangle) {
        for (int k = 0; k < 3; ++k) corners[k] = e.vertices[k];
        center = (e.vertices[0] + e.vertices[1] + e.vertices[2]) * (1.0f / 3.0f);
        return 3;
    }
    center = e.position;
    corners = {e.position + e.axis_x + e.axis_y, e.position + e.axis_x - e.axis_y, e.position - e.axis_x + e.axis_y,
               e.position - e.axis_x - e.axis_y};
    return 4;
}

}  // namespace

LightBounds merge(const LightBounds& a_in, const LightBounds& b_in) {
    if (a_in.empty()) return b_in;
    if (b_in.empty()) return a_in;
    // a: the wider cone.
    const LightBounds& a = a_in.theta_o >= b_in.theta_o ? a_in : b_in;
    const LightBounds& b = a_in.theta_o >= b_in.theta_o ? b_in : a_in;
    LightBounds m;
    m.lower = {std::min(a.lower.x, b.lower.x), std::min(a.lower.y, b.lower.y), std::min(a.lower.z, b.lower.z)};
    m.upper = {std::max(a.upper.x, b.upper.x), std::max(a.upper.y, b.upper.y), std::max(a.upper.z, b.upper.z)};
    m.energy = a.energy + b.energy;
    m.isotropic = a.isotropic && b.isotropic;
    m.theta_e = std::max(a.theta_e, b.theta_e);
    float theta_d = angle_between(a.axis, b.axis);
    if (std::min(theta_d + b.theta_o, kPi) <= a.theta_o) {
        m.axis = a.axis;
        m.theta_o = a.theta_o;
        return m;
    }
    float theta_o = 0.5f * (a.theta_o + theta_d + b.theta_o);
    if (theta_o >= kPi) {
        m.axis = a.axis;
        m.theta_o = kPi;
        return m;
    }
    // Turn a's axis towards b's by theta_o - a.theta_o.
    Vec3 towards = b.axis - a.axis * dot(a.axis, b.axis);
    float towards_length = length(towards);
    towards = towards_length > 1e-7f ? towards / towards_length : Frame(a.axis).t;
    float turn = theta_o - a.theta_o;
    m.axis = normalize(a.axis * std::cos(turn) + towards * std::sin(turn));
    m.theta_o = theta_o;
    return m;
}

LightBounds emitter_bounds(const Emitter& e) {
    LightBounds b;
    switch (e.kind) {
        case Emitter::Kind::Point:
        case Emitter::Kind::Sphere:
        case Emitter::Kind::Spot: {
            Vec3 r{e.radius, e.radius, e.radius};
            grow(b, e.position - r);
            grow(b, e.position + r);
            b.energy = luminance(e.intensity);
            if (e.kind == Emitter::Kind::Spot) {
                b.axis = e.axis_z;
                b.theta_o = 0;
                // (The mask follows the direction from the centre, or from a point of the light's disk:
                // the box holds both.)
                b.theta_e = std::acos(std::clamp(e.cos_half_angle, -1.0f, 1.0f));
                b.isotropic = false;
            } else {
                b.theta_o = kPi;
                b.theta_e = 0.5f * kPi;
            }
            break;
        }
        case Emitter::Kind::AreaRectangle:
        case Emitter::Kind::AreaEllipse:
        case Emitter::Kind::Triangle: {
            std::array<Vec3, 4> corners;
            Vec3 center;
            int n = emitter_corners(e, corners, center);
            for (int k = 0; k < n; ++k) grow(b, corners[k]);
            b.energy = luminance(e.radiance) * e.area;
            b.theta_e = 0.5f * kPi;
            b.isotropic = false;
            if (e.kind == Emitter::Kind::Triangle) {
                // Both sides: a cone of half angle pi/2 about an axis in the plane holds +n and -n.
                b.axis = Frame(e.axis_z).t;
                b.theta_o = 0.5f * kPi;
            } else {
                b.axis = e.axis_z;
                b.theta_o = 0;
            }
            break;
        }
        case Emitter::Kind::Sun:
            b.axis = -e.axis_z;
            b.theta_o = 0;
            b.theta_e = e.sun_one_minus_cos > 0 ? std::acos(std::clamp(e.cos_half_angle, -1.0f, 1.0f)) : 0.0f;
            b.energy = luminance(e.irradiance);
            b.isotropic = false;
            break;
        case Emitter::Kind::World:
            // Irradiance pi L from every side.
            b.theta_o = kPi;
            b.theta_e = 0.5f * kPi;
            b.energy = kPi * luminance(e.radiance);
            break;
    }
    if (!(b.energy > 0) || !std::isfinite(b.energy)) b.energy = 0;
    return b;
}

LightTree::LightTree(const std::vector<Emitter>& emitters) {
    emitter_bounds_.reserve(emitters.size());
    leaf_of_emitter_.assign(emitters.size(), -1);
    std::vector<int32_t> local, distant;
    for (size_t i = 0; i < emitters.size(); ++i) {
        emitter_bounds_.push_back(emitter_bounds(emitters[i]));
        if (emitter_bounds_.back().empty()) continue;
        (is_distant(emitters[i]) ? distant : local).push_back(static_cast<int32_t>(i));
    }
    if (local.empty() && distant.empty()) return;
    nodes_.reserve(2 * (local.size() + distant.size()) + 1);
    auto range_bounds = [&](const std::vector<int32_t>& order) {
        LightBounds b;
        for (int32_t i : order) b = merge(b, emitter_bounds_[i]);
        return b;
    };
    if (!local.empty() && !distant.empty()) {
        // The root holds the local tree (child 0) and the distant one (child 1).
        LightBounds local_bounds = range_bounds(local), distant_bounds = range_bounds(distant);
        int32_t root = add_node(merge(local_bounds, distant_bounds), false, -1);
        int32_t local_root = add_node(local_bounds, false, root);
        int32_t distant_root = add_node(distant_bounds, true, root);
        nodes_[root].child[0] = local_root;
        nodes_[root].child[1] = distant_root;
        build(local, 0, local.size(), false, local_root);
        build(distant, 0, distant.size(), true, distant_root);
    } else {
        bool only_distant = local.empty();
        std::vector<int32_t>& order = only_distant ? distant : local;
        int32_t root = add_node(range_bounds(order), only_distant, -1);
        build(order, 0, order.size(), only_distant, root);
    }
    for (size_t i = 0; i < nodes_.size(); ++i) {
        int levels = 0;
        for (int32_t n = static_cast<int32_t>(i); nodes_[n].parent >= 0; n = nodes_[n].parent) ++levels;
        depth_ = std::max(depth_, levels);
    }
}

int32_t LightTree::add_node(const LightBounds& bounds, bool distant, int32_t parent) {
    Node node;
    node.bounds = bounds;
    node.theta_o = of_angle(bounds.theta_o);
    node.theta_e = of_angle(bounds.theta_e);
    node.distant = distant;
    node.parent = parent;
    if (!distant) {
        node.center = bounds_centroid(bounds);
        node.radius = 0.5f * length(bounds.upper - bounds.lower);
    }
    nodes_.push_back(node);
    return static_cast<int32_t>(nodes_.size() - 1);
}

// Splits order[begin, end) under `node` (its bounds already set) by the
// surface area orientation heuristic of Conty Estevez and Kulla over 12 bins
// per axis; iteratively, so that a long chain of splits cannot exhaust the stack.
void LightTree::build(std::vector<int32_t>& order, size_t begin_, size_t end_, bool distant, int32_t node_) {
    struct Task {
        size_t begin, end;
        int32_t node;
    };
    std::vector<Task> tasks{{begin_, end_, node_}};
    constexpr int kBins = 12;
    while (!tasks.empty()) {
        Task task = tasks.back();
        tasks.pop_back();
        if (task.end - task.begin == 1) {
            nodes_[task.node].emitter = order[task.begin];
            leaf_of_emitter_[order[task.begin]] = task.node;
            continue;
        }
        const LightBounds& parent = nodes_[task.node].bounds;
        // Bins by the centre of each emitter's box (distant emitters: by their direction).
        auto key = [&](int32_t i) {
            const LightBounds& b = emitter_bounds_[i];
            return distant ? b.axis : bounds_centroid(b);
        };
        LightBounds centroids;
        for (size_t k = task.begin; k < task.end; ++k) grow(centroids, key(order[k]));
        Vec3 extent = centroids.upper - centroids.lower;
        float max_extent = max_component(extent);
        int best_axis = -1, best_split = 0;
        float best_cost = INFINITY;
        float parent_measure = std::max(1e-20f, orientation_measure(parent.theta_o, parent.theta_e) *
                                                    std::max(surface_area(parent), 1e-20f));
        for (int axis = 0; axis < 3 && max_extent > 0; ++axis) {
            float low = centroids.lower[axis], width = extent[axis];
            if (!(width > 1e-9f * max_extent)) continue;
            std::array<LightBounds, kBins> bins;
            std::array<int, kBins> counts{};
            for (size_t k = task.begin; k < task.end; ++k) {
                int bin = std::min(kBins - 1, static_cast<int>(kBins * (key(order[k])[axis] - low) / width));
                bins[bin] = merge(bins[bin], emitter_bounds_[order[k]]);
                ++counts[bin];
            }
            // Cost of each split: the children's energy times orientation measure times area.
            std::array<float, kBins> left_cost{};
            LightBounds left;
            for (int s = 0; s < kBins - 1; ++s) {
                left = merge(left, bins[s]);
                left_cost[s] = left.energy * orientation_measure(left.theta_o, left.theta_e) * surface_area(left);
            }
            LightBounds right;
            int right_count = 0, left_count = static_cast<int>(task.end - task.begin);
            for (int s = kBins - 1; s > 0; --s) {
                right = merge(right, bins[s]);
                right_count += counts[s];
                left_count -= counts[s];
                if (right_count == 0 || left_count == 0) continue;
                float right_cost = right.energy * orientation_measure(right.theta_o, right.theta_e) * surface_area(right);
                // Thin boxes are split across, not along (the regularisation of the paper).
                float cost = (max_extent / width) * (left_cost[s - 1] + right_cost) / parent_measure;
                if (cost < best_cost) {
                    best_cost = cost;
                    best_axis = axis;
                    best_split = s;
                }
            }
        }
        size_t middle;
        if (best_axis >= 0) {
            float low = centroids.lower[best_axis], width = extent[best_axis];
            auto first = order.begin() + task.begin, last = order.begin() + task.end;
            middle = task.begin + (std::partition(first, last, [&](int32_t i) {
                                       int bin = std::min(kBins - 1, static_cast<int>(kBins * (key(i)[best_axis] - low) / width));
                                       return bin < best_split;
                                   }) - first);
        } else {
            middle = (task.begin + task.end) / 2;  // coincident emitters: any halves
        }
        if (middle == task.begin || middle == task.end) middle = (task.begin + task.end) / 2;
        LightBounds halves[2];
        for (size_t k = task.begin; k < middle; ++k) halves[0] = merge(halves[0], emitter_bounds_[order[k]]);
        for (size_t k = middle; k < task.end; ++k) halves[1] = merge(halves[1], emitter_bounds_[order[k]]);
        int32_t children[2];
        for (int c = 0; c < 2; ++c) children[c] = add_node(halves[c], distant, task.node);
        nodes_[task.node].child[0] = children[0];
        nodes_[task.node].child[1] = children[1];
        tasks.push_back({task.begin, middle, children[0]});
        tasks.push_back({middle, task.end, children[1]});
    }
}

LightTree::Importance LightTree::importance(const std::vector<Emitter>& emitters, const Node& node, Vec3 p,
                                            Vec3 n, bool without_world) const {
    const LightBounds& b = node.bounds;
    Importance out;
    if (node.emitter >= 0) {
        // A leaf: the emitter's own shape.
        const Emitter& e = emitters[node.emitter];
        switch (e.kind) {
            case Emitter::Kind::Point:
            case Emitter::Kind::Sphere:
            case Emitter::Kind::Spot: {
                Vec3 v = e.position - p;
                float d2 = dot(v, v);
                if (!(d2 > 0)) return out;
                float d = std::sqrt(d2);
                Vec3 w = v / d;
                float r = e.radius;
                CosSin u;  // the angular radius of the light as seen from p
                float far2 = d2;
                if (e.kind == Emitter::Kind::Sphere) {
                    if (!(d > r)) return out;  // a sphere does not light its inside
                    u = {std::sqrt(std::max(0.0f, 1.0f - r * r / d2)), r / d};
                } else if (e.soft_falloff) {
                    float h = std::sqrt(d2 + r * r);  // the disk facing the receiver
                    u = {d / h, r / h};
                    far2 = d2 + r * r;
                }
                float mask_upper = 1, mask_lower = 1;
                if (e.kind == Emitter::Kind::Spot) {
                    // The mask follows the direction from a point of the light (sample_light):
                    // within u of the direction from its centre, and monotonic in the angle. The
                    // upper bound takes the most central of those directions. The lower side takes
                    // the mask's mean over the innermost, the centre's and the outermost direction,
                    // an estimate rather than a bound: the choice weighs the two
                    // (first_child_probability). With the outermost direction's mask, 0 across the
                    // whole rim of a spot with a size, the rim chose the spot by its unmasked bound
                    // alone and the world too seldom (measured: 1.47x Cycles' error on a spot over
                    // a floor at 5 s; 0.56x with the mean, 0.73x with the centre's mask alone).
                    CosSin t = of_cos(-dot(w, e.axis_z));
                    mask_upper = spot_mask(minus_clamped(t, u).c, e.cos_half_angle, e.spot_blend);
                    mask_lower = (mask_upper + spot_mask(t.c, e.cos_half_angle, e.spot_blend) +
                                  spot_mask(plus_clamped(t, u).c, e.cos_half_angle, e.spot_blend)) / 3.0f;
                    if (!(mask_upper > 0)) return out;
                }
                CosSin i = of_cos(dot(n, w));
                out.upper = b.energy * mask_upper * positive(minus_clamped(i, u).c) / d2;
                out.lower = b.energy * mask_lower * positive(plus_clamped(i, u).c) / far2;
                return out;
            }
            case Emitter::Kind::AreaRectangle:
            case Emitter::Kind::AreaEllipse:
            case Emitter::Kind::Triangle: {
                std::array<Vec3, 4> corners;
                Vec3 center;
                int count = emitter_corners(e, corners, center);
                Vec3 light_normal = e.axis_z;
                float side = dot(p - center, light_normal);
                if (e.kind == Emitter::Kind::Triangle) {
                    if (side == 0) return out;
                    if (side < 0) light_normal = -light_normal;  // the side facing p
                } else if (!(side > 0)) {
                    return out;  // behind a one-sided light
                }
                Vec3 v = center - p;
                float d2 = dot(v, v);
                if (!(d2 > 0)) return out;
                Vec3 w = v / std::sqrt(d2);
                float cos_u = 1, far2 = d2;
                bool above = false;
                for (int k = 0; k < count; ++k) {
                    Vec3 q = corners[k] - p;
                    float q2 = dot(q, q);
                    far2 = std::max(far2, q2);
                    if (q2 > 0) cos_u = std::min(cos_u, dot(q, w) / std::sqrt(q2));
                    above |= dot(q, n) > 0;
                }
                if (!above) return out;  // wholly below the receiver's horizon
                CosSin u = cos_u > 0 ? of_cos(cos_u) : CosSin{-1, 0};
                CosSin i = of_cos(dot(n, w));
                CosSin o = of_cos(-dot(light_normal, w));  // emission angle towards p, at the centre
                // Energy / d^2 overstates a near light: + A / pi keeps it near its irradiance (a disk on axis).
                float near = e.area * (1.0f / kPi);
                out.upper = b.energy * positive(minus_clamped(i, u).c) * positive(minus_clamped(o, u).c) / (d2 + near);
                out.lower = b.energy * positive(plus_clamped(i, u).c) * positive(plus_clamped(o, u).c) / (far2 + near);
                return out;
            }
            case Emitter::Kind::Sun: {
                CosSin i = of_cos(dot(n, b.axis));
                CosSin u = node.theta_e;
                out.upper = b.energy * positive(minus_clamped(i, u).c);
                out.lower = b.energy * positive(plus_clamped(i, u).c);
                return out;
            }
            case Emitter::Kind::World:
                if (without_world) return out;
                out.upper = out.lower = b.energy;  // pi L on every receiver
                return out;
        }
        return out;
    }
    if (node.distant) {
        // Directions within theta_o of the axis, each light theta_e wide.
        CosSin i = of_cos(dot(n, b.axis));
        CosSin spread = plus_clamped(node.theta_o, node.theta_e);
        out.upper = b.energy * positive(minus_clamped(i, spread).c);
        out.lower = b.energy * positive(plus_clamped(i, spread).c);
        return out;
    }
    // A local cluster: its bounding sphere as seen from p.
    // Wholly below the receiver's horizon: the box's farthest corner along n.
    float highest = std::max(b.lower.x * n.x, b.upper.x * n.x) + std::max(b.lower.y * n.y, b.upper.y * n.y) +
                    std::max(b.lower.z * n.z, b.upper.z * n.z) - dot(p, n);
    if (!(highest > 0)) return out;
    Vec3 v = node.center - p;
    float d2 = dot(v, v), r = node.radius;
    float d = std::sqrt(d2);
    CosSin u{-1, 0};  // inside the sphere: every direction
    Vec3 w = n;
    if (d > r) {
        u = {std::sqrt(std::max(0.0f, 1.0f - r * r / d2)), r / d};
        w = v / d;
    } else if (d > 0) {
        w = v / d;
    }
    CosSin i = of_cos(dot(n, w));
    float emit_upper = 1, emit_lower = 1;
    if (!b.isotropic) {
        CosSin theta = of_cos(-dot(b.axis, w));  // from the cone's axis to p
        CosSin least = minus_clamped(minus_clamped(theta, node.theta_o), u);
        if (!(least.c > node.theta_e.c)) return out;  // p outside every emitter's emission
        emit_upper = positive(least.c);
        CosSin most = plus_clamped(plus_clamped(theta, node.theta_o), u);
        emit_lower = most.c > node.theta_e.c ? positive(most.c) : 0.0f;
    }
    // Clamped as Cycles does: a receiver inside or near the cluster sees it at no less than r / 2.
    float near2 = std::max(d2, 0.25f * r * r);
    if (!(near2 > 0)) near2 = 1e-12f;
    out.upper = b.energy * positive(minus_clamped(i, u).c) * emit_upper / near2;
    out.lower = b.energy * positive(plus_clamped(i, u).c) * emit_lower / near2;
    return out;
}

bool LightTree::first_child_probability(const std::vector<Emitter>& emitters, const Node& node, Vec3 point,
                                        Vec3 normal, bool without_world, float& probability) const {
    Importance a = importance(emitters, nodes_[node.child[0]], point, normal, without_world);
    Importance b = importance(emitters, nodes_[node.child[1]], point, normal, without_world);
    if (!(a.upper >= 0)) a = {};
    if (!(b.upper >= 0)) b = {};
    a.lower = std::min(a.lower, a.upper);
    b.lower = std::min(b.lower, b.upper);
    float total_upper = a.upper + b.upper;
    if (!(total_upper > 0)) return false;
    // The mean of the choices by the upper and by the lower sides (bounds, but a
    // soft spot's lower side is its mask's estimate: importance()): the upper
    // alone favours large far clusters, the lower alone ignores any that may not reach p.
    // Where either lower side is 0 (a cluster around p, which may lie below
    // its horizon) the lower sides say nothing about the other: the upper alone.
    float by_upper = a.upper / total_upper;
    probability = a.lower > 0 && b.lower > 0 ? 0.5f * (by_upper + a.lower / (a.lower + b.lower)) : by_upper;
    // Never 0 or 1 for a child that may light p.
    if (a.upper > 0 && b.upper > 0) probability = std::clamp(probability, 1e-6f, 1.0f - 1e-6f);
    return true;
}

LightChoice LightTree::choose(const std::vector<Emitter>& emitters, Vec3 point, Vec3 normal, double u,
                              bool without_world) const {
    LightChoice out;
    if (nodes_.empty()) return out;
    int32_t at = 0;
    double probability = 1;
    while (nodes_[at].emitter < 0) {
        const Node& node = nodes_[at];
        float first;
        if (!first_child_probability(emitters, node, point, normal, without_world, first)) return out;
        if (u < first) {
            u = u / first;
            probability *= first;
            at = node.child[0];
        } else {
            u = (u - first) / (1.0 - first);
            probability *= 1.0 - static_cast<double>(first);
            at = node.child[1];
        }
        u = std::min(u, 1.0 - 1e-16);
    }
    // A lone leaf was not weighed against a sibling: it may be unable to light p.
    if (nodes_.size() == 1 && !(importance(emitters, nodes_[0], point, normal, without_world).upper > 0)) return out;
    out.emitter = nodes_[at].emitter;
    out.probability = static_cast<float>(probability);
    return out;
}

float LightTree::probability(const std::vector<Emitter>& emitters, int emitter, Vec3 point, Vec3 normal,
                             bool without_world) const {
    if (emitter < 0 || static_cast<size_t>(emitter) >= leaf_of_emitter_.size()) return 0;
    int32_t at = leaf_of_emitter_[emitter];
    if (at < 0) return 0;
    if (nodes_.size() == 1)
        return importance(emitters, nodes_[0], point, normal, without_world).upper > 0 ? 1.0f : 0.0f;
    double probability = 1;
    while (nodes_[at].parent >= 0) {
        const Node& parent = nodes_[nodes_[at].parent];
        float first;
        if (!first_child_probability(emitters, parent, point, normal, without_world, first)) return 0;
        probability *= parent.child[0] == at ? static_cast<double>(first) : 1.0 - static_cast<double>(first);
        at = nodes_[at].parent;
    }
    return static_cast<float>(probability);
}

}  // namespace appm
