// The Python extension module adaptive_ppm_native._core (nanobind): the
// scene, the renderer, and the test-only submodule `testing`.
#include "common.h"

NB_MODULE(_core, m) {
    m.doc() = "Adaptive progressive photon mapping on Embree (native engine).";
    appm::bindings::bind_scene(m);
    appm::bindings::bind_renderer(m);
    nanobind::module_ testing = m.def_submodule("testing");
    appm::bindings::bind_testing(testing);
}
