// Density-estimation kernels that fall to zero continuously at the radius, so
// that their gradient is usable (shared/ALGORITHM.md section 2). With
// u = |d|^2 / R^2 and d = photon - point:
//   Epanechnikov K = 2/(pi R^2) (1 - u),    grad_x K = 4/(pi R^4) d
//   biweight     K = 3/(pi R^2) (1 - u)^2,  grad_x K = 12/(pi R^4) (1 - u) d
// (the gradient is with respect to the measurement point x, so it points
// towards where the photons are denser).
#pragma once

#include "vec3.h"

namespace appm {

enum class KernelKind { Epanechnikov, Biweight };

struct KernelWeight {
    double value;            // K_R(d)
    double gradient_factor;  // grad_x K_R(d) = gradient_factor * d
};

inline KernelWeight evaluate_kernel(KernelKind kind, double distance2, double radius2) {
    double u = distance2 / radius2;
    if (!(u < 1.0)) return {0.0, 0.0};
    double inv_area = 1.0 / (kPiD * radius2);
    if (kind == KernelKind::Epanechnikov)
        return {2.0 * inv_area * (1.0 - u), 4.0 * inv_area / radius2};
    double one_minus_u = 1.0 - u;
    return {3.0 * inv_area * one_minus_u * one_minus_u, 12.0 * inv_area / radius2 * one_minus_u};
}

}  // namespace appm
