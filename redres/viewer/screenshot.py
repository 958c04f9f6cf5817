"""A picture of a standalone page, taken by headless Chromium (Debian's ``chromium``).

WebGL runs on Chromium's software renderer (SwiftShader) with the GPU disabled, so no
display and no graphics card are needed. The browser gets a fresh, temporary profile and
no network services; it is ended when the picture is taken.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..exceptions import ViewerError

BROWSERS = ("chromium", "chromium-browser")
TIMEOUT = 120.0  # [s] for the browser to load, render and exit


def find_chromium() -> str:
    """The Chromium executable (``REDRES_CHROMIUM``, else ``chromium`` on PATH).

    Raises:
        ViewerError: No Chromium is installed (says how to install it).
    """
    override = os.environ.get("REDRES_CHROMIUM")
    for candidate in ([override] if override else BROWSERS):
        found = shutil.which(candidate)
        if found:
            return found
    raise ViewerError("no Chromium found to take the screenshot: install Debian's package "
                      "(apt-get install chromium) or set REDRES_CHROMIUM")


def screenshot(page: str | os.PathLike, picture: str | os.PathLike, size: tuple[int, int] = (1000, 700),
               settle: float = 3.0) -> Path:
    """Render ``page`` (an HTML file) to the PNG ``picture``, written atomically; return its path.

    Args:
        size: Window width and height [px].
        settle: Page time given to load and play before the picture [s] (Chromium's virtual time).

    Raises:
        ViewerError: No Chromium, or it failed or wrote no picture (quotes its last error line).
    """
    page, picture = Path(page).resolve(), Path(picture)
    browser = find_chromium()
    with tempfile.TemporaryDirectory() as profile:
        temporary = picture.with_name(f".{picture.stem}.{os.getpid()}.tmp.png")
        command = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                   "--disable-quic", "--no-first-run", "--disable-background-networking",
                   "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
                   f"--window-size={size[0]},{size[1]}", f"--virtual-time-budget={int(settle * 1000)}",
                   "--hide-scrollbars", f"--screenshot={temporary}", page.as_uri()]
        try:
            result = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT,
                                    stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            temporary.unlink(missing_ok=True)
            raise ViewerError(f"{browser} did not render {page} within {TIMEOUT:g} s") from None
        if not temporary.is_file():
            lines = result.stderr.strip().splitlines()
            raise ViewerError(f"{browser} wrote no screenshot of {page} (status {result.returncode}"
                              + (f": {lines[-1]})" if lines else ")"))
        os.replace(temporary, picture)
    return picture
