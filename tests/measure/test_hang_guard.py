"""If this fails, a test that hangs (a lost cancel or finish request leaves a billion-photon pass running) runs
into CI's time limit without a word, instead of failing with the stacks of its threads (tests/pytest.ini)."""
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent


def test_a_hanging_test_is_stopped_with_its_stacks(tmp_path):
    hanging = tmp_path / "test_hangs.py"
    hanging.write_text("import threading\n\ndef test_waits_forever():\n    threading.Event().wait()\n")
    # The suite's own configuration, with the time shortened: the guard must also fire while the main thread
    # waits in a blocking call (as it does in a native pass with the GIL released).
    run = subprocess.run([sys.executable, "-m", "pytest", "-c", str(TESTS / "pytest.ini"), "-o", "timeout=2",
                          "-p", "no:cacheprovider", "--rootdir", str(tmp_path), str(hanging)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode != 0
    assert "Timeout" in run.stdout + run.stderr and "test_waits_forever" in run.stdout + run.stderr, run.stdout
