"""Headless Chromium: a screenshot of a page, and what its scripts wrote to the console.

WebGL needs a software rasteriser on a machine without a GPU; these flags give one
(SwiftShader through ANGLE). Without them the page's canvas screenshots blank.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from ..exceptions import ParameterError

#: Chromium's names on Debian and elsewhere, tried in order.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: Software WebGL, no sandbox (containers), console messages on stderr.
CHROMIUM_FLAGS = ("--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--ignore-gpu-blocklist", "--no-sandbox", "--enable-logging=stderr", "--v=0")
#: Simulated time a page gets to load and draw before the screenshot [ms].
LOAD_BUDGET_MS = 5000


def find_chromium() -> str | None:
    """The path of a Chromium executable, or None."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(page: str | Path, png: str | Path, size: tuple[int, int] = (1000, 750),
               timeout_s: float = 120.0) -> list[str]:
    """Load ``page`` in headless Chromium, save a screenshot, return its console errors.

    The errors are the console lines that report an error (an uncaught exception, a
    ``console.error``); an empty list means the page's scripts ran cleanly.

    Raises:
        ParameterError: when no Chromium is installed, or it wrote no screenshot.

    """
    chromium = find_chromium()
    if chromium is None:
        raise ParameterError("--screenshot", str(png), "a machine with Chromium (Debian: "
                                                        "apt-get install chromium)")
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    proc = subprocess.run([chromium, *CHROMIUM_FLAGS, f"--window-size={size[0]},{size[1]}",
                           f"--virtual-time-budget={LOAD_BUDGET_MS}", f"--screenshot={png}",
                           Path(page).resolve().as_uri()],
                          capture_output=True, text=True, timeout=timeout_s)
    if not png.is_file():
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        raise ParameterError("--screenshot", str(png), f"a screenshot Chromium could write "
                                                        f"(it said: {tail[0]})")
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    return [line for line in console if re.search(r"Uncaught|Error|error", line)]
