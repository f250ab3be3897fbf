"""Looking at Meshcat pages in a real headless browser (Debian's Chromium).

Used by the tests and by `saurian walk --screenshots`. Playwright drives the
system's Chromium (`/usr/bin/chromium`, never a downloaded browser), with a
fresh profile and no background networking: it only opens the given
localhost or file URL.
"""

import contextlib
import shutil
import tempfile
from pathlib import Path

from saurian_drake.errors import SaurianError

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        raise SaurianError("no Chromium on the PATH (Debian: apt-get install chromium)")
    return path


@contextlib.contextmanager
def browser_page(url: str, width: int = 800, height: int = 600):
    """A page on `url`; yields (page, errors), errors collecting JS errors."""
    try:
        from playwright.sync_api import sync_playwright  # deferred: optional (the test extra)
    except ImportError:
        raise SaurianError("browser checks need playwright (pip install playwright)") from None
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile,
            executable_path=chromium_path(),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": width, "height": height},
        )
        try:
            page = context.new_page()
            errors = []
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.on(
                "console",
                lambda m: errors.append(f"console: {m.text}") if m.type == "error" else None,
            )
            page.goto(url)
            yield page, errors
        finally:
            context.close()


def screenshots(url: str, shots: dict[Path, int]) -> list[str]:
    """Saves a screenshot at each path after its delay (ms from load).

    Returns the JavaScript errors the page logged.
    """
    with browser_page(url) as (page, errors):
        elapsed = 0
        for path, at_ms in sorted(shots.items(), key=lambda kv: kv[1]):
            page.wait_for_timeout(max(0, at_ms - elapsed))
            elapsed = at_ms
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(path))
        return list(errors)
