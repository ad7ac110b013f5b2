"""pytest set-up of the native-engine tests: makes the shared helpers (ppm_testlib) importable."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(params=["PHOTONS", "SAMPLED"])
def direct_light(request):
    """Both direct-light modes: what holds for pure photon mapping must hold with sampled direct light."""
    return request.param
