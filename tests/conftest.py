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
import textwrap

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
                             "--camera-csv", str(camera), "--duration", "3600"],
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
            assert proc.wait(60) == 0
        finally:
            if proc.poll() is None:
                proc.kill()


_HELD_GRID = '''\
import sys
from softact.identify import grid

_write, _rows = grid._Writer.write, [0]


def _write_then_hold(self, row):
    """Write and flush the row; after row {n} say so on stdout and wait until killed."""
    _write(self, row)
    _rows[0] += 1
    if _rows[0] == {n}:
        print("held after row {n}", flush=True)
        sys.stdin.readline()


grid._Writer.write = _write_then_hold
'''


@pytest.fixture
def held_grid(tmp_path):
    """``held_grid(n, code)``: a script that runs ``code`` (under ``if __name__ ==
    "__main__"``) with every grid search held after its ``n``-th row of ``results.csv``: the
    row is written and flushed, ``held after row n`` printed, then the process waits on its
    stdin, so a test kills it at a known row whatever the machine's speed."""
    def make(n: int, code: str):
        script = tmp_path / "held_grid.py"
        body = textwrap.indent(textwrap.dedent(code).strip(), "    ") + "\n"
        script.write_text(_HELD_GRID.format(n=n) + '\n\nif __name__ == "__main__":\n' + body)
        return script
    return make


@pytest.fixture
def served(tmp_path_factory):
    """Serve virtual rigs on pseudo-terminals from threads of this process, with access to the
    rig's ground truth and the faults injected. ``served(rig, unplug_at_s=None, **kw)`` starts
    a :class:`~softact.rig.transport.PtyServer` (``kw`` goes to it) and returns it once its boot
    ``HELLO`` is out (a host opening mid-line would see half of it). ``server.unplug()`` stops
    serving and removes the tty (done after the test at the latest); with ``unplug_at_s`` the
    server unplugs itself at that rig time and then sets ``server.unplugged``, an event."""
    import threading
    import time

    from softact.rig.transport import PtyServer

    running = []

    def start(rig, unplug_at_s: float | None = None, **kw):
        server = PtyServer(rig, **kw)
        stop, server.unplugged = threading.Event(), threading.Event()
        # hosts open the rig by a name of its own, as udev's /dev/serial/by-id/ names a USB
        # device: removed before the tty, so a host that reconnects after the unplug never
        # opens the /dev/pts number the kernel has meanwhile given another test's rig
        link = tmp_path_factory.mktemp("rig") / "ttyRIG0"
        link.symlink_to(server.path)
        server.path = str(link)

        def serve():
            server.serve(stop, 120.0 if unplug_at_s is None else unplug_at_s)
            link.unlink()
            server.close()
            server.unplugged_at = time.monotonic()
            server.unplugged.set()

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        assert server.wait_for(lambda s: s.booted, 30), "the virtual rig did not boot"

        def unplug():
            stop.set()
            thread.join(30)

        server.unplug = unplug
        running.append(server)
        return server

    yield start
    for server in running:
        server.unplug()
