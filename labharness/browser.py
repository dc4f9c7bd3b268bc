"""Debian's headless Chromium, launched one way for the browser tests and the README screenshot.

playwright's own browser download needs the network, so the tools drive ``/usr/bin/chromium``
(``scripts/test.sh`` installs it) with one list of flags.
"""

from __future__ import annotations

from typing import Any

CHROMIUM = "/usr/bin/chromium"

# Software rendering in a container: no GPU, no sandbox (root), no background traffic.
CHROMIUM_FLAGS: list[str] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]


def launch_chromium(playwright: Any, profile: str, *, executable: str = CHROMIUM, **options: Any) -> Any:
    """A persistent headless Chromium context in ``profile`` with :data:`CHROMIUM_FLAGS`.

    Parameters
    ----------
    playwright
        The object ``playwright.sync_api.sync_playwright()`` enters as.
    profile
        A writable directory for the browser profile (a temporary one).
    executable
        The Chromium binary.
    **options
        Passed on to ``launch_persistent_context`` (``viewport``, ``accept_downloads`` ...).

    Returns
    -------
    playwright.sync_api.BrowserContext
        The running context; close it when done.
    """
    return playwright.chromium.launch_persistent_context(
        profile, executable_path=executable, args=CHROMIUM_FLAGS, headless=True, **options
    )
