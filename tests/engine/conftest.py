"""pytest set-up of the native-engine tests: makes the shared helpers (ppm_testlib) importable."""
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
