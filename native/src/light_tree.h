// Choosing the emitter of a light sample by what it is expected to bring to
// the shading point, not by its emitted power: a light tree after Conty
// Estevez and Kulla, "Importance Sampling of Many Lights with Adaptive Tree
// Splitting" (2018), with the refinements Cycles 3.5+ measured (an importance
// between a conservative upper and a lower bound, distant lights beside the
// tree).
//
// A binary tree over the local emitters (point, sphere, spot, area lights,
// emissive triangles), each node bounding its emitters' extent (a box), their
// emission normals (a cone) and their energy; the distant emitters (suns, the
// world) form a second subtree beside it under the root. At each inner node
// the child is chosen in proportion to its importance at the receiver, so that
// the probability of an emitter is the product of the choices on its way from
// the root: exact, and computable again for an emitter that a BSDF sample hits
// (multiple importance sampling). A choice costs two importance evaluations
// per level: logarithmic in the number of emitters. An importance is zero only
// where the emitter cannot light the receiver, so the estimate stays unbiased.
#pragma once
#include <cstdint>
#include <vector>

#include "lights.h"
#include "vec3.h"

namespace appm {

// Where emitters are and which way they emit. Local emitters: the box of their
// extent, the cone holding their normals (every normal within theta_o of axis)
// and the spread of emission about each normal (theta_e: pi/2 for a surface);
// isotropic when every one emits alike in all directions (point lights,
// spheres). Distant emitters: the cone of directions towards them (axis,
// theta_o) and the angular radius of each (theta_e). The energy is what the
// emitters send along their normals in W/sr (distant: the irradiance they
// bring at normal incidence), so that energy cos / d^2 is an irradiance.
struct LightBounds {
    Vec3 lower{INFINITY, INFINITY, INFINITY}, upper{-INFINITY, -INFINITY, -INFINITY};
    Vec3 axis{0, 0, 1};
    float theta_o = 0, theta_e = 0;
    float energy = 0;
    bool isotropic = true;
    bool empty() const { return !(energy > 0); }
};

// The bounds of both: boxes and energies added, the smallest cone holding
// both cones (Conty Estevez and Kulla's merge).
LightBounds merge(const LightBounds& a, const LightBounds& b);

// The bounds of one emitter (empty when it emits nothing).
LightBounds emitter_bounds(const Emitter& e);
inline bool is_distant(const Emitter& e) { return e.kind == Emitter::Kind::Sun || e.kind == Emitter::Kind::World; }

struct LightChoice {
    int emitter = -1;       // -1: no emitter can light the receiver
    float probability = 0;  // of this choice, given the receiver
};

// The emitters are not kept: every query takes the vector the tree was built
// from (the scene's).
class LightTree {
public:
    explicit LightTree(const std::vector<Emitter>& emitters);

    bool empty() const { return nodes_.empty(); }
    // Chooses an emitter for a receiver at `point` with unit normal `normal`
    // (light arrives from the normal's side), with the uniform number u in [0, 1).
    // without_world: the world is not among the choices (a receiver whose BSDF
    // samples take the uniform world; its probability is then 0).
    LightChoice choose(const std::vector<Emitter>& emitters, Vec3 point, Vec3 normal, double u,
                       bool without_world = false) const;
    // The probability with which choose() picks `emitter` at that receiver.
    float probability(const std::vector<Emitter>& emitters, int emitter, Vec3 point, Vec3 normal,
                      bool without_world = false) const;
    size_t node_count() const { return nodes_.size(); }
    // Levels from the root to the deepest leaf.
    int depth() const { return depth_; }

    struct CosSin {
        float c = 1, s = 0;  // cosine and sine of an angle in [0, pi]
    };

private:
    struct Node {
        LightBounds bounds;
        CosSin theta_o, theta_e;
        Vec3 center;
        float radius = 0;            // of the sphere around the box
        int32_t child[2] = {-1, -1};  // inner node: both children
        int32_t emitter = -1;         // leaf: its emitter
        int32_t parent = -1;
        bool distant = false;  // in the subtree of the suns and the world
    };
    struct Importance {
        // bounds of the node's contribution at the receiver (a spot's lower: an estimate, see importance())
        float upper = 0, lower = 0;
    };

    int32_t add_node(const LightBounds& bounds, bool distant, int32_t parent);
    void build(std::vector<int32_t>& order, size_t begin, size_t end, bool distant, int32_t node);
    Importance importance(const std::vector<Emitter>& emitters, const Node& node, Vec3 point, Vec3 normal,
                          bool without_world) const;
    // The probability of taking child 0 of `node` (false: neither child can light the receiver).
    bool first_child_probability(const std::vector<Emitter>& emitters, const Node& node, Vec3 point, Vec3 normal,
                                 bool without_world, float& probability) const;

    std::vector<LightBounds> emitter_bounds_;
    std::vector<Node> nodes_;               // nodes_[0] is the root
    std::vector<int32_t> leaf_of_emitter_;  // node of each emitter, or -1 (it emits nothing)
    int depth_ = 0;
};

}  // namespace appm
