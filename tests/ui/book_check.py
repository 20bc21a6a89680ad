"""``make book-check``: every page of the built book opened in headless Chromium.

The book (built by ``book/build.py``; ``make book-check`` builds it from the notebooks run with
the CI parameters) is served from a local HTTP server on a free port, and Chromium, through the
Selenium set-up of ``make ui-check`` (``tests/ui/browser.py``), opens every HTML page. Each page
must load without a console error, with every image loaded (``naturalWidth > 0``); every link
into the book must name a file of the book and, with a ``#fragment``, an element of that page.
Screenshots of the landing page, of notebook 03's page at its first figure and of the
reproduction report go to the output folder.

The browser and the server are stopped whatever happens, and the check fails if any process it
started is still alive afterwards.

Usage: ``python tests/ui/book_check.py BOOK [--out build/book-check]``.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import unquote, urlsplit

from browser import (Failure, console_errors, describe, failure_screenshot, leftovers, quit_browser,
                     start_browser, with_leftovers)

ROOT = Path(__file__).resolve().parents[2]

#: the pages photographed: (page, file name, CSS selector scrolled to the top or None)
SCREENSHOTS = [("index.html", "landing.png", None),
               ("notebooks/03_controller_runs.html", "notebook_03.png", ".cell_output img"),
               ("REPRODUCTION.html", "report.png", None)]

#: wait for the page (and MathJax, when the page has formulas), then load every image (lazy ones
#: too) and return what the page holds
PAGE_JS = """
const done = arguments[arguments.length - 1];
(async () => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) await MathJax.startup.promise;
  const images = [...document.images];
  for (const img of images) {
    img.loading = 'eager';
    try { await img.decode(); } catch (e) { /* reported below: naturalWidth 0 */ }
  }
  done({
    images: images.map(i => ({src: i.currentSrc || i.src, width: i.naturalWidth})),
    links: [...document.querySelectorAll('a[href]')].map(a => a.href),
    ids: [...document.querySelectorAll('[id], a[name]')].map(e => e.id || e.name),
  });
})().catch(e => done({error: String(e)}));
"""


def log(msg: str, t0: float = time.monotonic()) -> None:
    print(f"book-check [{time.monotonic() - t0:5.1f} s] {msg}", flush=True)


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the book's folder without logging every request."""

    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


def serve(book: Path) -> http.server.ThreadingHTTPServer:
    """The book on ``http://127.0.0.1:PORT/`` (a free port), served from a thread."""
    handler = functools.partial(QuietHandler, directory=str(book))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def pages(book: Path) -> list[str]:
    """Every HTML page of the book, relative to it (Sphinx's assets under ``_static/`` aside)."""
    return sorted(p.relative_to(book).as_posix() for p in book.rglob("*.html")
                  if p.relative_to(book).parts[0] != "_static")


def link_problems(links: dict[str, list[str]], ids: dict[str, set[str]], book: Path,
                  base: str) -> list[str]:
    """The internal links (from page -> URLs) that name no file of ``book``, or a fragment that
    is no element id of the page they point to (``ids``: the ids of each visited page)."""
    problems = []
    for page, urls in links.items():
        for url in urls:
            if not url.startswith(base):
                continue
            parts = urlsplit(url)
            rel = unquote(parts.path[len(urlsplit(base).path):])
            if rel == "" or rel.endswith("/"):
                rel += "index.html"
            if not (book / rel).is_file():
                problems.append(f"{page}: link to {rel}, which is not in the book")
            elif parts.fragment and rel.endswith(".html") and unquote(parts.fragment) not in ids.get(rel, set()):
                problems.append(f"{page}: link to {rel}#{parts.fragment}, no such id there")
    return problems


def check_page(driver, base: str, page: str) -> dict:
    """Open ``page``; fail on a console error or an image that did not load."""
    driver.get(base + page)
    state = driver.execute_async_script(PAGE_JS)
    if "error" in state:
        raise Failure(f"{page}: {state['error']}")
    errors = console_errors(driver)
    if errors:
        raise Failure(f"{page}: console errors: " + "; ".join(errors))
    broken = [img["src"] for img in state["images"] if img["width"] <= 0]
    if broken:
        raise Failure(f"{page}: images not loaded: " + ", ".join(broken))
    return state


def screenshot(driver, base: str, page: str, path: Path, selector: str | None) -> None:
    from selenium.webdriver.common.by import By

    driver.get(base + page)
    driver.execute_async_script(PAGE_JS)
    if selector:
        found = driver.find_elements(By.CSS_SELECTOR, selector)
        if not found:
            raise Failure(f"{page}: nothing matches {selector!r} to photograph")
        driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", found[0])
        time.sleep(0.3)
    driver.save_screenshot(str(path))


def check(book: Path, out: Path, tmp: Path) -> str:
    """Open every page and take the screenshots; a summary line, or :class:`Failure`."""
    server = serve(book)
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    driver = failure = None
    try:
        driver = start_browser(tmp / "profile", out / "chromedriver.log")
        log(f"serving {book} on {base}; Chromium {driver.capabilities.get('browserVersion')}")
        links, ids, n_images = {}, {}, 0
        for page in pages(book):
            state = check_page(driver, base, page)
            links[page], ids[page] = state["links"], set(state["ids"])
            n_images += len(state["images"])
        problems = link_problems(links, ids, book, base)
        if problems:
            raise Failure(f"{len(problems)} broken internal links: " + "; ".join(problems[:20]))
        for page, name, selector in SCREENSHOTS:
            screenshot(driver, base, page, out / name, selector)
        n_links = sum(u.startswith(base) for urls in links.values() for u in urls)
        summary = (f"{len(links)} pages without a console error, {n_images} images loaded, "
                   f"{n_links} internal links resolved; screenshots "
                   f"{', '.join(str(out / name) for _, name, _ in SCREENSHOTS)}")
    except Exception as exc:  # noqa: BLE001 - report, then clean up
        failure = describe(exc)
    finally:
        if failure:
            failure_screenshot(driver, out / "failure.png")
        driver_pid = quit_browser(driver, log)
        server.shutdown()
        server.server_close()
        left = leftovers(str(tmp), driver_pid)
    failure = with_leftovers(failure, left)
    if failure:
        raise Failure(failure)
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("book", type=Path, help="the book's HTML folder (with index.html)")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "book-check",
                        help="screenshots and the chromedriver log (default build/book-check)")
    args = parser.parse_args(argv)
    start = time.monotonic()
    book, out = args.book.resolve(), args.out.resolve()
    if not (book / "index.html").is_file():
        print(f"book-check FAILED: no {book / 'index.html'} (book/build.py writes it)",
              file=sys.stderr)
        return 1
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="softact-book-"))
    try:
        summary = check(book, out, tmp)
    except Failure as exc:
        print(f"book-check FAILED: {exc}\n  (screenshot: {out / 'failure.png'})", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log(f"passed in {time.monotonic() - start:.0f} s: {summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
