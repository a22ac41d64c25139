"""A PNG of a results page rendered by headless Chromium (``hfv-bench screenshot``).

Chromium runs with a fresh profile in a temporary folder and with everything that would reach
the network switched off (background networking, component updates, sync), so the picture is
the page as it opens offline.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
INSTALL_HINT = (
    "install Chromium: on Debian or Ubuntu `apt-get install -y chromium` (as root), on macOS "
    "`brew install --cask chromium`; or pass --browser PATH to a Chromium or Chrome binary"
)


def find_browser(browser: str | None = None) -> str:
    """The Chromium binary: ``browser`` if given, else the first of ``BROWSERS`` on PATH;
    ValueError saying how to install one otherwise."""
    if browser is not None:
        found = shutil.which(browser)
        if found is None:
            raise ValueError(f"browser {browser!r} is not an executable; {INSTALL_HINT}")
        return found
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    looked = ", ".join(BROWSERS)
    raise ValueError(f"no Chromium found on PATH (looked for {looked}); {INSTALL_HINT}")


def command(browser: str, page: Path, png: Path, profile: Path, width: int, height: int) -> list:
    return [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
        f"--user-data-dir={profile}", f"--screenshot={png}", f"--window-size={width},{height}",
        page.resolve().as_uri(),
    ]  # fmt: skip


def screenshot(
    page: str | Path,
    png: str | Path,
    width: int = 1280,
    height: int = 1800,
    browser: str | None = None,
    timeout: float = 120.0,
) -> Path:
    """Render the HTML file ``page`` to the PNG ``png`` (``width`` x ``height`` px)."""
    page, png = Path(page), Path(png).resolve()
    if not page.is_file():
        raise ValueError(f"page {str(page)!r} is not a file (hfv-bench report writes report.html)")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"--{name} must be an integer >= 1, got {value!r}")
    binary = find_browser(browser)
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="hfv-chromium-") as profile:
        tmp = Path(profile) / "shot.png"
        run = subprocess.run(command(binary, page, tmp, Path(profile) / "profile", width, height),
                             capture_output=True, text=True, timeout=timeout)  # fmt: skip
        if not tmp.is_file():
            tail = "\n".join((run.stderr or "").strip().splitlines()[-5:])
            raise ValueError(f"{binary} wrote no screenshot (exit {run.returncode}): {tail}")
        shutil.move(tmp, png)
    return png
