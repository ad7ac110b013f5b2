// Density-estimation kernels that fall to zero continuously at the radius, so
// that their gradient is usable (shared/ALGORITHM.md section 2). With
// u = |d|^2 / R^2 and d = photon - point:
//   Epanechnikov K = 2/(pi R^2) (1 - u),    grad_x K = 4/(pi R^4) d
//   biweight     K = 3/(pi R^2) (1 - u)^2,  grad_x K = 12/(pi R^4) (1 - u) d
// (the gradient is with respect to the measurement point x, so it points
// towards where the photons are denser).
//
// Kernel bias (shared/ALGORITHM.md section 10): E[estimate] = L + (mu_2/2)
// Laplacian(L) R^2 + O(R^4), mu_2 the kernel's second moment along one axis
// over R^2 (Epanechnikov 1/6, biweight 1/8). Laplacian(L) is estimated from the
// same photons by the biweight's Laplacian, whose kernel and gradient both
// vanish at R (so integration by parts holds):
//   Laplacian_x K_bw = 24/(pi R^4) (2u - 1).
// Each photon's share of the bias is therefore (mu_2/2) 24 (2u - 1)/(pi R^2):
// 2 (2u - 1)/(pi R^2) for Epanechnikov, 1.5 (2u - 1)/(pi R^2) for biweight.
#pragma once

#include "vec3.h"

namespace appm {

enum class KernelKind { Epanechnikov, Biweight };

struct KernelWeight {
    double value;            // K_R(d)
    double gradient_factor;  // grad_x K_R(d) = gradient_factor * d
    double bias;             // this photon's share of the estimate's kernel bias (above)
};

inline KernelWeight evaluate_kernel(KernelKind kind, double distance2, double radius2) {
    double u = distance2 / radius2;
    if (!(u < 1.0)) return {0.0, 0.0, 0.0};
    double inv_area = 1.0 / (kPiD * radius2);
    double laplacian = inv_area * (2.0 * u - 1.0);  // R^2 Laplacian K_bw / 24
    if (kind == KernelKind::Epanechnikov)
        return {2.0 * inv_area * (1.0 - u), 4.0 * inv_area / radius2, 2.0 * laplacian};
    double one_minus_u = 1.0 - u;
    return {3.0 * inv_area * one_minus_u * one_minus_u, 12.0 * inv_area / radius2 * one_minus_u, 1.5 * laplacian};
}

}  // namespace appm
