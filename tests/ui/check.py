"""``make ui-check``: the notebooks' explorers in JupyterLab, driven by Chromium through Selenium.

Copies of notebooks 00, 02 and 03 are prepared with papermill into ``build/ui/notebooks`` (02
on small grids by ``tests/ui/02_mpi_grid_search.yaml``, 03 cut short by
``tests/ui/03_controller_runs.yaml``; all with ``interactive = True``), a JupyterLab
server from this environment is started headless on a free local port with a random token (fresh
config, settings, runtime and workspace folders; what the notebooks write goes to
``build/ui/output``), and for each notebook Chromium (headless) opens it, runs every cell, checks
that every code cell ran and none errored, finds the explorer, drags one of its sliders, and
checks that the explorer redrew with different figure data (the ``data-digest`` the explorer
writes next to its figure) and without an error. Screenshots of each explorer, before and after
the drag, go to ``build/ui/``.

The server, its kernels, Chromium and chromedriver are stopped whatever happens, and the script
fails if any process it started is still alive afterwards.

Usage: ``python tests/ui/check.py [--timeout SECONDS]`` (``make ui-check`` installs Chromium
first). Needs ``/usr/bin/chromium`` and ``/usr/bin/chromedriver`` (Debian packages
``chromium`` and ``chromium-driver``).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from browser import (Failure, describe, failure_screenshot, leftovers, quit_browser, start_browser,
                     with_leftovers)

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "ui"

#: (notebook, papermill parameter file or None, explorer name, label of the slider to drag)
NOTEBOOKS = [
    ("00_published_models.ipynb", None, "mpi", "peak 1 (bar)"),
    ("02_mpi_grid_search.ipynb", ROOT / "tests" / "ui" / "02_mpi_grid_search.yaml", "grid", "n_p"),
    ("03_controller_runs.ipynb", ROOT / "tests" / "ui" / "03_controller_runs.yaml", "replay",
     "time (s)"),
]

#: JupyterLab settings: no news or update checks (no network), every cell attached to the DOM
SETTINGS = {
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings":
        {"fetchNews": "false", "checkForUpdates": False, "doNotDisturbMode": True},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
}

def log(msg: str, t0: float = time.monotonic()) -> None:
    print(f"ui-check [{time.monotonic() - t0:5.1f} s] {msg}", flush=True)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def prepare(nb_dir: Path) -> None:
    nb_dir.mkdir(parents=True)
    for name, params, _, _ in NOTEBOOKS:
        cmd = [sys.executable, "-m", "papermill", "--prepare-only", "-k", "python3",
               "-p", "interactive", "True", str(ROOT / "notebooks" / name), str(nb_dir / name)]
        if params is not None:
            cmd[4:4] = ["-f", str(params)]
        subprocess.run(cmd, check=True, capture_output=True)


def start_server(tmp: Path, nb_dir: Path, port: int, token: str, log_path: Path):
    env = dict(os.environ, JUPYTER_CONFIG_DIR=str(tmp / "config"),
               JUPYTER_DATA_DIR=str(tmp / "data"), JUPYTER_RUNTIME_DIR=str(tmp / "runtime"),
               JUPYTERLAB_SETTINGS_DIR=str(tmp / "settings"),
               JUPYTERLAB_WORKSPACES_DIR=str(tmp / "workspaces"), IPYTHONDIR=str(tmp / "ipython"),
               SOFTACT_OUTPUT=str(OUT / "output"), PYTHONUNBUFFERED="1")
    env.pop("MPLBACKEND", None)
    for rel, value in SETTINGS.items():
        path = tmp / "settings" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(value))
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.ip=127.0.0.1",
           f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={nb_dir}",
           "--LabApp.expose_app_in_browser=True",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           "--LabApp.news_url=", "--LabApp.extension_manager=readonly",
           "--ServerApp.shutdown_no_activity_timeout=600"]
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    fh = log_path.open("w")
    proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=nb_dir,
                            start_new_session=True)
    fh.close()
    return proc


def api(base: str, token: str, path: str, method: str = "GET", timeout: float = 5.0):
    req = urllib.request.Request(f"{base}{path}", method=method,
                                 headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(req, timeout=timeout) as resp:
        body = resp.read()
    return json.loads(body) if body else None


def wait_for_server(proc, base: str, token: str, log_path: Path, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise Failure(f"JupyterLab exited with {proc.returncode}; its log "
                          f"({log_path}):\n{log_path.read_text()[-3000:]}")
        try:
            api(base, token, "/api/status")
            return
        except OSError:
            time.sleep(0.3)
    raise Failure(f"JupyterLab did not answer on {base} within {timeout:.0f} s; log: {log_path}")


OPEN_JS = """
const [path, done] = [arguments[0], arguments[arguments.length - 1]];
const app = window.jupyterapp;
app.restored.then(() => app.commands.execute('docmanager:open', {path, factory: 'Notebook'}))
  .then(async (w) => {
    await w.context.ready;
    await w.sessionContext.ready;
    app.shell.activateById(w.id);
    window.__softactNotebook = w;
    done('ok');
  }).catch((e) => done('error: ' + e));
"""

RUN_ALL_JS = """
const done = arguments[arguments.length - 1];
const w = window.__softactNotebook;
window.jupyterapp.shell.activateById(w.id);
window.jupyterapp.commands.execute('notebook:run-all-cells').then(() => done('ok'),
                                                                 (e) => done('error: ' + e));
"""

STATUS_JS = """
const w = window.__softactNotebook;
let pending = 0, code = 0;
const errors = [];
w.content.widgets.forEach((cell, i) => {
  if (cell.model.type !== 'code') return;
  code += 1;
  if (cell.model.executionCount === null) pending += 1;
  for (const out of cell.model.outputs.toJSON()) {
    if (out.output_type === 'error') {
      const first = cell.model.sharedModel.getSource().split('\\n')[0];
      errors.push(`cell ${i} (${first}): ${out.ename}: ${out.evalue}`);
    }
  }
});
const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
return {code, pending, errors, kernel: kernel ? kernel.status : 'none'};
"""


def wait_notebook(driver, name: str, timeout: float) -> dict:
    end = time.monotonic() + timeout
    while True:
        st = driver.execute_script(STATUS_JS)
        if st["errors"]:
            raise Failure(f"{name}: a cell errored: " + "; ".join(st["errors"]))
        if st["pending"] == 0 and st["kernel"] == "idle":
            return st
        if time.monotonic() > end:
            raise Failure(f"{name}: {st['pending']} of {st['code']} code cells still not run after "
                          f"{timeout:.0f} s (kernel {st['kernel']})")
        time.sleep(1.0)


def explorer_state(driver, name: str) -> dict:
    return driver.execute_script("""
const box = document.querySelector('.softact-explorer-' + arguments[0]);
if (!box) return null;
const st = box.querySelector('.softact-explorer-state [data-explorer]');
const img = box.querySelector('img.widget-image');
let pixels = '';
if (img && img.complete && img.naturalWidth > 0) {   // a hash of the pixels the page shows
  const canvas = document.createElement('canvas');
  canvas.width = img.naturalWidth;
  canvas.height = img.naturalHeight;
  const ctx = canvas.getContext('2d');
  ctx.drawImage(img, 0, 0);
  const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
  let h = 0;
  for (let i = 0; i < data.length; i++) h = (Math.imul(h, 31) + data[i]) | 0;
  pixels = canvas.width + 'x' + canvas.height + ':' + (h >>> 0).toString(16);
}
return st && {count: +st.dataset.count, digest: st.dataset.digest, text: st.textContent,
              img: pixels};
""", name)


def wait_state(driver, name: str, ok, what: str, timeout: float) -> dict:
    end = time.monotonic() + timeout
    while True:
        st = explorer_state(driver, name)
        if st and ok(st):
            return st
        if time.monotonic() > end:
            raise Failure(f"explorer {name!r}: {what} within {timeout:.0f} s (state: {st})")
        time.sleep(0.5)


def drag_slider(driver, name: str, label: str, dx: int) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    box = driver.find_element(By.CSS_SELECTOR, f".softact-explorer-{name}")
    for slider in box.find_elements(By.CSS_SELECTOR, ".widget-slider"):
        if slider.find_element(By.CSS_SELECTOR, ".widget-label").text.strip() == label:
            break
    else:
        raise Failure(f"explorer {name!r}: no slider labelled {label!r}")
    handle = slider.find_element(By.CSS_SELECTOR, ".noUi-handle")
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'});", handle)
    ActionChains(driver).click_and_hold(handle).pause(0.2).move_by_offset(dx, 0).pause(0.2) \
        .release().perform()


def screenshot(driver, name: str, path: Path) -> None:
    from selenium.webdriver.common.by import By

    box = driver.find_element(By.CSS_SELECTOR, f".softact-explorer-{name}")
    driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", box)
    time.sleep(0.5)
    box.screenshot(str(path))


def check_notebook(driver, base: str, token: str, nb: str, name: str, label: str,
                   timeout: float) -> None:
    t0 = time.monotonic()
    result = driver.execute_async_script(OPEN_JS, nb)
    if result != "ok":
        raise Failure(f"{nb}: could not open it in JupyterLab: {result}")
    result = driver.execute_async_script(RUN_ALL_JS)
    if result != "ok":
        raise Failure(f"{nb}: run all cells failed: {result}")
    st = wait_notebook(driver, nb, timeout)
    log(f"{nb}: all {st['code']} code cells ran without error ({time.monotonic() - t0:.0f} s)")
    before = wait_state(driver, name, lambda s: s["count"] >= 1 and s["digest"] and s["img"],
                        "no figure drawn", 60)
    screenshot(driver, name, OUT / f"{Path(nb).stem}_explorer.png")
    for dx in (-40, 90, -60):        # a drag can land on the value it started from: try again
        drag_slider(driver, name, label, dx)
        try:
            after = wait_state(driver, name, lambda s: s["count"] > before["count"] and
                               s["digest"] != before["digest"], "no redraw after the drag", 30)
            break
        except Failure:
            if dx == -60:
                raise
    if after["text"].startswith("cannot draw"):
        raise Failure(f"explorer {name!r} failed to redraw: {after['text']}")
    after = wait_state(driver, name, lambda s: s["img"] and s["img"] != before["img"],
                       "new figure data but the same image", 30)
    screenshot(driver, name, OUT / f"{Path(nb).stem}_explorer_moved.png")
    st = driver.execute_script(STATUS_JS)
    if st["errors"]:
        raise Failure(f"{nb}: a cell errored: " + "; ".join(st["errors"]))
    log(f"{nb}: dragging {label!r} redrew the explorer (digest {before['digest']} -> "
        f"{after['digest']})\n    before: {before['text']}\n    after:  {after['text']}")


def stop_everything(server, driver, base: str, token: str, tmp: Path) -> list[str]:
    """Stop the browser, the server and its kernels; return what is still alive (should be none)."""
    driver_pid = quit_browser(driver, log)
    if server is not None and server.poll() is None:
        try:
            api(base, token, "/api/shutdown", method="POST")
        except OSError:
            pass
        try:
            server.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGTERM)
            try:
                server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
                server.wait()
    left = leftovers(str(tmp), driver_pid)       # kernels (own sessions) or browser leftovers
    if server is not None and server.poll() is None:
        left.append(f"JupyterLab server pid {server.pid}")
    return left


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=240.0,
                        help="seconds allowed for running one notebook (default 240)")
    args = parser.parse_args(argv)
    start = time.monotonic()
    shutil.rmtree(OUT, ignore_errors=True)
    OUT.mkdir(parents=True)
    nb_dir = OUT / "notebooks"
    prepare(nb_dir)
    tmp = Path(tempfile.mkdtemp(prefix="softact-ui-"))
    port, token = free_port(), secrets.token_hex(16)
    base = f"http://127.0.0.1:{port}"
    server = driver = None
    failure = None
    try:
        server = start_server(tmp, nb_dir, port, token, OUT / "jupyterlab.log")
        wait_for_server(server, base, token, OUT / "jupyterlab.log", 60)
        log(f"JupyterLab up on {base} (pid {server.pid})")
        driver = start_browser(tmp / "profile", OUT / "chromedriver.log")
        driver.get(f"{base}/lab?token={token}")
        end = time.monotonic() + 90
        while not driver.execute_script("return !!window.jupyterapp"):
            if time.monotonic() > end:
                raise Failure("JupyterLab's page did not load within 90 s")
            time.sleep(0.5)
        log(f"Chromium opened JupyterLab ({driver.capabilities.get('browserVersion')})")
        for nb, _, name, label in NOTEBOOKS:
            check_notebook(driver, base, token, nb, name, label, args.timeout)
    except Exception as exc:  # noqa: BLE001 - report, then clean up
        failure = describe(exc)
    finally:
        if failure:
            failure_screenshot(driver, OUT / "failure.png")
        left = stop_everything(server, driver, base, token, tmp)
        shutil.rmtree(tmp, ignore_errors=True)
    failure = with_leftovers(failure, left)
    if failure:
        print(f"ui-check FAILED: {failure}\n  (server log: {OUT / 'jupyterlab.log'}, screenshot: "
              f"{OUT / 'failure.png'})", file=sys.stderr)
        return 1
    shots = sorted(p.name for p in OUT.glob("*.png"))
    log(f"passed in {time.monotonic() - start:.0f} s; nothing left running; screenshots in "
        f"{OUT}: {', '.join(shots)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
