import sys, math
sys.path.insert(0, '.')
import test_error_estimate as t
for passes in (4, 5, 6, 8):
    t.PASSES = passes
    for name, scene, dl in (("area photons", t.area_light_plane(), "PHOTONS"), ("point photons", t.point_light_plane(), "PHOTONS"), ("area sampled", t.area_light_plane(), "SAMPLED")):
        emp, est = t.seed_variances(scene, dl)
        r, se = t.ratio_and_standard_error(est, emp)
        print(passes, name, round(r,3), round(se,3), flush=True)
