"""Headless Chromium through Selenium, shared by ``make ui-check`` (check.py) and ``make
book-check`` (book_check.py): the browser's flags, starting it with a private profile, and
making sure that nothing it started outlives the check.

Needs ``/usr/bin/chromium`` and ``/usr/bin/chromedriver`` (Debian packages ``chromium`` and
``chromium-driver``; both make targets install them when missing).
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--disable-dev-shm-usage", "--window-size=1500,1900"]


class Failure(Exception):
    """The check failed; the message says where."""


def start_browser(profile: Path, driver_log: Path):
    """Chromium (headless, user data in ``profile``) under chromedriver (its log ``driver_log``);
    the page's console is kept for :func:`console_errors`."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    for exe, pkg in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not exe.is_file():
            raise Failure(f"{exe} missing: install the Debian package {pkg} (make ui-check does)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in CHROMIUM_FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(executable_path=str(CHROMEDRIVER), log_output=str(driver_log))
    driver = webdriver.Chrome(service=service, options=opts)
    driver.set_script_timeout(120)
    return driver


def console_errors(driver) -> list[str]:
    """The console messages of level SEVERE since the last call (errors, failed loads)."""
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def processes_with(marker: str) -> list[int]:
    """Live processes whose command line mentions ``marker`` (this run's private folder)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next((ln for ln in (entry / "status").read_text().splitlines()
                          if ln.startswith("State:")), "")
        except OSError:
            continue
        if marker in cmdline and "zombie" not in state:
            found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "zombie" not in status


def quit_browser(driver, log) -> int | None:
    """Close Chromium and chromedriver; the chromedriver pid, for :func:`leftovers`."""
    if driver is None:
        return None
    proc = getattr(driver.service, "process", None)
    try:
        driver.quit()
    except Exception as exc:  # noqa: BLE001 - keep stopping the rest
        log(f"closing the browser: {exc}")
    return proc.pid if proc else None


def leftovers(marker: str, driver_pid: int | None) -> list[str]:
    """Kill what still runs with ``marker`` in its command line (and chromedriver); return what was
    still alive, which should be nothing."""
    for pid in processes_with(marker):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    time.sleep(0.5)
    left = [f"pid {pid} ({Path(f'/proc/{pid}/cmdline').read_bytes()[:80]!r})"
            for pid in processes_with(marker)]
    if driver_pid is not None and alive(driver_pid):
        os.kill(driver_pid, signal.SIGKILL)
        left.append(f"chromedriver pid {driver_pid}")
    return left


def describe(exc: Exception) -> str:
    """What a check reports for ``exc``: a :class:`Failure`'s message, else type and message."""
    return str(exc) if isinstance(exc, Failure) else f"{type(exc).__name__}: {exc}"


def failure_screenshot(driver, path: Path) -> None:
    """The page as it was when the check failed (nothing when there is no browser to ask)."""
    if driver is None:
        return
    try:
        driver.save_screenshot(str(path))
    except Exception:  # noqa: BLE001 - the failure is reported either way
        pass


def with_leftovers(failure: str | None, left: list[str]) -> str | None:
    """``failure`` (or none) with the processes still running after cleanup added to it."""
    if not left:
        return failure
    return (failure + "; " if failure else "") + "still running after cleanup: " + ", ".join(left)
