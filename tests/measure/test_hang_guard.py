"""If this fails, a test that hangs (a lost cancel or finish request leaves a billion-photon pass running) runs
into CI's time limit without a word, instead of failing with the stacks of its threads (tests/pytest.ini)."""
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent

# A pass of a billion photons, run in the test's own (main) thread: it waits in native code with the GIL
# released, where a signal handler never runs; only pytest-timeout's thread method stops it.
HANGING = '''
import adaptive_ppm_native as native
from adaptive_ppm_native import scenes


def test_waits_in_a_native_pass():
    spec = scenes.cornell_box()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(16, 16),
                               native.Settings(photons_per_pass=10**9, threads=1))
    renderer.run_pass()
'''


def test_a_hanging_test_is_stopped_with_its_stacks(tmp_path):
    hanging = tmp_path / "test_hangs.py"
    hanging.write_text(HANGING)
    # The suite's own configuration, with the time shortened.
    run = subprocess.run([sys.executable, "-m", "pytest", "-c", str(TESTS / "pytest.ini"), "-o", "timeout=3",
                          "-p", "no:cacheprovider", "--rootdir", str(tmp_path), str(hanging)],
                         capture_output=True, text=True, timeout=600)
    output = run.stdout + run.stderr
    assert run.returncode != 0
    assert "Timeout" in output and "test_waits_in_a_native_pass" in output, output
