"""pytest set-up of the native-engine tests: makes the shared helpers (ppm_testlib) importable."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(params=["PHOTONS", "SAMPLED", "FINAL_GATHER"])
def direct_light(request):
    """The light-transport modes: what holds for pure photon mapping must hold with sampled direct
    light, and with final gathering beside it ("FINAL_GATHER": ppm_testlib.settings makes it
    direct_light 'SAMPLED', indirect_light 'FINAL_GATHER')."""
    return request.param
