"""The lab's own page: viser 1.1.1's client with the lab's title, stylesheet and script added.

viser's ``ViserServer`` serves its client build (one self-contained ``index.html``) from a
directory fixed in its constructor, which starts the server at once. The lab changes what the
browser loads through one small, version-pinned hook (docs/page.md says why this and not a client
built from viser's sources):

* :func:`lab_page` is viser's ``index.html`` with the page titled :data:`TITLE` and the lab's
  stylesheet and script (``app/server/page_assets/lab.css``, ``lab.js``) inlined before ``</head>``, made
  in memory (a read-only install has nowhere to write a copy).
* :class:`PageRoot` stands in for viser's build directory: ``root / "index.html"`` is that page,
  any other name is viser's own file. viser's HTTP handler (``WebsockServer._background_worker``)
  uses a root only as ``root / relpath``, ``.is_file()`` and ``.read_bytes()``.
* :func:`serving_lab_page` is the hook: while it is active on a thread, a ``WebsockServer``
  started on that thread with viser's own build directory serves a :class:`PageRoot` instead
  (``WebsockServer.start`` is wrapped once; other threads' servers are untouched).

:func:`skip_reason` checks that all of this still fits (viser :data:`WRITTEN_FOR`, its build's
``<title>`` and ``</head>``, the handler's use of the root); when it does not, the lab logs one
line and serves viser's own page. ``tests/test_page.py`` fails loudly in that case.
"""

from __future__ import annotations

import contextlib
import functools
import html
import inspect
import logging
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import viser
from viser import infra

__all__ = [
    "TITLE",
    "WRITTEN_FOR",
    "PageRoot",
    "lab_page",
    "serving_lab_page",
    "skip_reason",
    "stock_build_dir",
]

#: The viser release whose client page and HTTP handler this was written against.
WRITTEN_FOR = "1.1.1"
#: The page's title (the browser tab, the accessibility tree's document name).
TITLE = "WMR Trajectory Lab"
#: The lab's script and stylesheet (package data).
ASSETS = Path(__file__).resolve().parent / "page_assets"
#: What the stock page's head holds that :func:`lab_page` replaces or inserts before.
STOCK_TITLE = b"<title>Viser</title>"
HEAD_END = b"</head>"
#: How viser 1.1.1's HTTP handler uses its root: each must appear in its source.
HANDLER_USES = (
    "http_server_root = self._http_server_root",
    'relpath = "/".join(segments) if segments else "index.html"',
    "source_path = http_server_root / relpath",
    "source_path.is_file()",
    "source_path.read_bytes()",
)

log = logging.getLogger(__name__)
_local = threading.local()
_ORIGINAL_START = infra.WebsockServer.start


def stock_build_dir() -> Path:
    """viser's client build directory, as ``ViserServer`` passes it to its ``WebsockServer``."""
    return Path(viser.__file__).resolve().parent / "client" / "build"


def _asset(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


def lab_page(stock: bytes) -> bytes:
    """viser's ``index.html`` (``stock``) titled :data:`TITLE`, with the lab's stylesheet and script.

    Raises ValueError when ``stock`` does not hold exactly one ``<title>Viser</title>`` and one
    ``</head>``. A ``</`` inside the script or stylesheet would end its element early: refused too.
    """
    if stock.count(STOCK_TITLE) != 1 or stock.count(HEAD_END) != 1:
        raise ValueError("viser's index.html has no single <title>Viser</title> and </head>")
    css, js, share = _asset("lab.css"), _asset("lab.js"), _asset("share.js")  # share.js: the share link
    if "</" in css or "</" in js or "</" in share:
        raise ValueError("app/server/page_assets: '</' would end the inlined element early")
    title = f"<title>{html.escape(TITLE)}</title>".encode()
    extra = (
        f'<style id="wmr-lab-style">{css}</style><script id="wmr-lab-script">{js}</script>'
        f'<script id="wmr-share-script">{share}</script>'
    ).encode()
    return stock.replace(STOCK_TITLE, title).replace(HEAD_END, extra + HEAD_END)


class _PageFile:
    """The lab's page, held in memory, as viser's handler reads a file: ``is_file``, ``read_bytes``
    and a hash (its file cache is keyed by path)."""

    def __init__(self, name: str, data: bytes) -> None:
        self.name = name
        self.data = data

    def is_file(self) -> bool:
        return True

    def read_bytes(self) -> bytes:
        return self.data

    def __hash__(self) -> int:
        return hash(("wmr-lab-page", self.name))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _PageFile) and other.name == self.name and other.data == self.data

    def __repr__(self) -> str:
        return f"<the lab's {self.name}, {len(self.data)} bytes>"


class PageRoot:
    """viser's build directory with ``index.html`` replaced by :func:`lab_page` (made once)."""

    def __init__(self, stock: Path | None = None) -> None:
        self.stock = stock if stock is not None else stock_build_dir()
        self.index = _PageFile("index.html", lab_page((self.stock / "index.html").read_bytes()))

    def __truediv__(self, relpath: str) -> Any:
        return self.index if relpath == "index.html" else self.stock / relpath

    def __repr__(self) -> str:
        return f"PageRoot({self.stock})"


def skip_reason(version: str | None = None) -> str | None:
    """Why the lab would serve viser's own page, or None when its page applies.

    ``version`` stands for ``viser.__version__`` (the tests pass another release)."""
    version = viser.__version__ if version is None else version
    if version != WRITTEN_FOR:
        return f"viser {version} is installed; the page was written for viser {WRITTEN_FOR}"
    if infra.WebsockServer.start is not _ORIGINAL_START and not getattr(infra.WebsockServer.start, "_wmr_page", False):
        return "viser's WebsockServer.start is not the one the page hook wraps"
    try:
        source = inspect.getsource(infra.WebsockServer._background_worker)
    except (OSError, TypeError):
        return "viser's HTTP handler source cannot be read"
    missing = [use for use in HANDLER_USES if use not in source]
    if missing:
        return f"viser's HTTP handler no longer uses its root as expected (no {missing[0]!r})"
    try:
        lab_page((stock_build_dir() / "index.html").read_bytes())
    except (OSError, ValueError) as exc:
        return f"viser's client page does not fit: {exc}"
    return None


@functools.cache
def _page_root() -> PageRoot:
    return PageRoot()


def _start(self: Any) -> None:
    """viser's ``WebsockServer.start``; inside :func:`serving_lab_page` on this thread, a server
    of viser's own build directory serves the lab's page."""
    root = getattr(_local, "root", None)
    if root is not None and self._http_server_root is not None:
        if Path(self._http_server_root) == root.stock:
            self._http_server_root = root
    _ORIGINAL_START(self)


_start._wmr_page = True  # type: ignore[attr-defined]


@contextlib.contextmanager
def serving_lab_page() -> Iterator[bool]:
    """Context: a ``ViserServer`` made on this thread serves the lab's page. Yields whether it will
    (False, after one log line, when :func:`skip_reason` finds that the page no longer fits)."""
    reason = skip_reason()
    if reason is not None:
        log.warning("the lab's page is not served (viser's own page is): %s (app/server/page.py)", reason)
        yield False
        return
    infra.WebsockServer.start = _start  # type: ignore[method-assign]  # idempotent; acts only in this context
    _local.root = _page_root()
    try:
        yield True
    finally:
        _local.root = None
