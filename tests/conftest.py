"""Shared test settings: the hypothesis profiles of the generated-garbage tests, and the
virtual rig on a pseudo-terminal that the pty tests talk to.

``ci`` (the default, used by ``make test``) is deterministic (``derandomize``: the examples
follow from each test's source, so every run and every machine tries the same inputs), keeps
no example database, and bounds every test by an explicit example count; ``deadline=None``
because a loader's first call pays for imports. ``HYPOTHESIS_PROFILE=deep`` tries far more,
randomised, to look for new failures by hand.
"""

import os
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, settings

from softact import paths

settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True, database=None,
                          print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("deep", max_examples=2000, deadline=None, derandomize=False,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="module")
def pty_rig(tmp_path_factory):
    """``softact rig-sim --pty`` in a subprocess for the whole test module: ``(tty path, camera
    log)``; stopped (and its clean exit checked) after the module."""
    camera = tmp_path_factory.mktemp("pty") / "camera_log.csv"
    proc = subprocess.Popen([sys.executable, "-m", "softact", "rig-sim", "--pty", "--seed", "5",
                             "--camera-csv", str(camera), "--duration", "60"],
                            cwd=paths.project_root(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        if not path.startswith("/dev/"):
            pytest.fail(f"rig-sim did not print a device path: {path!r} {proc.stderr.read()}")
        yield path, camera
    finally:
        proc.terminate()
        try:
            assert proc.wait(10) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
