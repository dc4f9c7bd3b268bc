"""app/server/page.py: the lab's page is viser 1.1.1's page with the lab's title, stylesheet and script,
served through one pinned hook; anything that no longer fits fails here and logs one line."""

from __future__ import annotations

import gzip
import logging
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import viser

from app.server import page
from app.server.page import PageRoot, lab_page, serving_lab_page, skip_reason, stock_build_dir

STOCK = (stock_build_dir() / "index.html").read_bytes()


def fetch(url: str, gzipped: bool = False) -> bytes:
    request = urllib.request.Request(url, headers={"Accept-Encoding": "gzip"} if gzipped else {})
    with urllib.request.urlopen(request, timeout=10) as response:
        body = response.read()
        return gzip.decompress(body) if response.headers.get("Content-Encoding") == "gzip" else body


# -- the version gate ------------------------------------------------------------------------
def test_the_pinned_viser_is_the_one_the_page_was_written_for():
    """Bumping viser's pin fails here first: docs/page.md and docs/upgrading-viser.md say what to check."""
    tomllib = pytest.importorskip("tomllib")
    deps = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    pins = [d for d in deps["dependencies"] if d.replace(" ", "").startswith("viser==")]
    assert pins == [f"viser=={page.WRITTEN_FOR}"]
    assert viser.__version__ == page.WRITTEN_FOR
    assert skip_reason() is None


def test_viser_serves_its_client_the_way_the_hook_expects():
    """What the hook relies on, read from viser itself: one page with one title and head, a
    handler that uses its root only as ``root / relpath``, ``is_file()``, ``read_bytes()``."""
    assert STOCK.count(b"<title>Viser</title>") == 1 and STOCK.count(b"</head>") == 1
    assert sorted(p.name for p in stock_build_dir().iterdir()) == ["index.html"]
    assert page.skip_reason() is None


def test_another_viser_or_a_changed_page_skips_it_with_a_reason(monkeypatch):
    assert "written for viser 1.1.1" in (skip_reason("1.2.0") or "")
    with pytest.raises(ValueError, match="single <title>Viser</title>"):
        lab_page(STOCK.replace(b"<title>Viser</title>", b"<title>Viser 2</title>"))
    monkeypatch.setattr(page, "HANDLER_USES", (*page.HANDLER_USES, "source_path.open()"))
    assert "no longer uses its root" in (skip_reason() or "")


def test_a_skipped_page_logs_one_line_and_serves_viser_own(monkeypatch, caplog):
    monkeypatch.setattr(viser, "__version__", "9.9.9")
    with caplog.at_level(logging.WARNING, logger="app.server.page"), serving_lab_page() as applied:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        assert applied is False
        assert [r.getMessage() for r in caplog.records] == [
            "the lab's page is not served (viser's own page is): viser 9.9.9 is installed; "
            "the page was written for viser 1.1.1 (app/server/page.py)"
        ]
        assert fetch(f"http://127.0.0.1:{server.get_port()}/") == STOCK
    finally:
        server.stop()


# -- the page ----------------------------------------------------------------------------------
def test_the_page_is_viser_page_titled_with_the_lab_script_and_style():
    html = lab_page(STOCK)
    assert b"<title>WMR Trajectory Lab</title>" in html and b"<title>Viser</title>" not in html
    head = html[: html.index(b"</head>")]
    assert b'<style id="wmr-lab-style">' in head and b'<script id="wmr-lab-script">' in head
    # everything else is viser's page, byte for byte
    assert html.replace(head, b"") == STOCK[STOCK.index(b"</head>") :]
    assert (page.ASSETS / "lab.js").read_text() in html.decode()


def test_the_root_serves_the_page_from_memory_and_viser_files_from_its_build():
    root = PageRoot()
    index = root / "index.html"
    assert index.is_file() and index.read_bytes() == lab_page(STOCK)
    assert {index: 1}[root / "index.html"] == 1  # viser's file cache is keyed by it
    assert root / "missing.js" == stock_build_dir() / "missing.js"


def test_a_server_started_in_the_context_serves_the_lab_page_and_others_do_not():
    with serving_lab_page() as applied:
        lab = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    other: list[viser.ViserServer] = []
    try:
        # a server made on another thread while the context is active is viser's own
        with serving_lab_page():
            thread = threading.Thread(
                target=lambda: other.append(viser.ViserServer(host="127.0.0.1", port=0, verbose=False))
            )
            thread.start()
            thread.join(30)
        plain = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)  # after the context
        other.append(plain)
        assert applied is True
        url = f"http://127.0.0.1:{lab.get_port()}"
        for body in (fetch(url + "/"), fetch(url + "/?lab=abc"), fetch(url + "/index.html", gzipped=True)):
            assert body == lab_page(STOCK)
        with pytest.raises(urllib.error.HTTPError, match="404"):
            fetch(url + "/../pyproject.toml")
        for server in other:
            assert fetch(f"http://127.0.0.1:{server.get_port()}/") == STOCK
    finally:
        lab.stop()
        for server in other:
            server.stop()


def test_the_lab_server_serves_its_page(short_lab):
    body = fetch(short_lab.url)
    assert b"<title>WMR Trajectory Lab</title>" in body and b"wmr-lab-script" in body
