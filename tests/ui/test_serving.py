"""Streamlit's bundle answered from memory (ui.serving): exact names only, the rest passed on."""

from __future__ import annotations

import asyncio
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from ui.serving import IMMUTABLE_MAX_AGE_S, BundleFromMemory, bundle_files


@pytest.fixture
def static_dir(tmp_path: Path) -> Path:
    (tmp_path / "static" / "js").mkdir(parents=True)
    (tmp_path / "static" / "media").mkdir()
    (tmp_path / "index.html").write_text("<html></html>")
    (tmp_path / "static" / "js" / "index.abc123.js").write_text("console.log('x');")
    (tmp_path / "static" / "media" / "font.def456.woff2").write_bytes(b"\x00\x01font")
    return tmp_path


def _middleware(static_dir: Path, base: str = ""):
    passed: list[str] = []

    async def downstream(scope, receive, send) -> None:
        passed.append(scope["path"])
        await send({"type": "http.response.start", "status": 404, "headers": []})
        await send({"type": "http.response.body", "body": b"streamlit"})

    return BundleFromMemory(downstream, static_dir, base), passed


def _call(app, path: str, method: str = "GET", headers: list[tuple[bytes, bytes]] | None = None) -> list[dict]:
    sent: list[dict] = []

    async def receive():
        return {"type": "http.request", "body": b""}

    async def send(message) -> None:
        sent.append(message)

    scope = {"type": "http", "method": method, "path": path, "headers": headers or []}
    # A thread of its own: a browser test in the same worker may hold a running event loop.
    with ThreadPoolExecutor(max_workers=1) as pool:
        pool.submit(asyncio.run, app(scope, receive, send)).result()
    return sent


def test_the_bundle_files_are_keyed_by_their_url_paths(static_dir: Path) -> None:
    assert set(bundle_files(static_dir)) == {"/static/js/index.abc123.js", "/static/media/font.def456.woff2"}
    assert set(bundle_files(static_dir, "/tool/")) == {"/tool/static/js/index.abc123.js", "/tool/static/media/font.def456.woff2"}


def test_a_bundle_file_is_answered_from_memory_read_once(static_dir: Path) -> None:
    app, passed = _middleware(static_dir)
    start, body = _call(app, "/static/js/index.abc123.js")
    headers = dict(start["headers"])
    assert start["status"] == 200 and body["body"] == b"console.log('x');" and passed == []
    assert headers[b"content-type"] in {b"text/javascript; charset=utf-8", b"application/javascript"}
    assert headers[b"content-length"] == b"17"
    assert headers[b"cache-control"] == f"public, immutable, max-age={IMMUTABLE_MAX_AGE_S}".encode()
    (static_dir / "static" / "js" / "index.abc123.js").write_text("changed")
    assert _call(app, "/static/js/index.abc123.js")[1]["body"] == b"console.log('x');", "a hashed name holds the same bytes: read once"
    head_start, head_body = _call(app, "/static/media/font.def456.woff2", method="HEAD")
    assert head_start["status"] == 200 and head_body["body"] == b"" and dict(head_start["headers"])[b"content-length"] == b"6"


@pytest.mark.parametrize(
    ("path", "method", "headers"),
    [
        ("/", "GET", []),
        ("/index.html", "GET", []),
        ("/static/js/other.js", "GET", []),
        ("/static/js/../../index.html", "GET", []),
        ("/static/js/index.abc123.js", "POST", []),
        ("/static/js/index.abc123.js", "GET", [(b"range", b"bytes=0-3")]),
        ("/static/js/index.abc123.js", "GET", [(b"If-None-Match", b'"x"')]),
    ],
)
def test_everything_else_goes_on_to_streamlit(static_dir: Path, path: str, method: str, headers) -> None:
    app, passed = _middleware(static_dir)
    sent = _call(app, path, method, headers)
    assert passed == [path] and sent[1]["body"] == b"streamlit"


def test_a_file_that_cannot_be_read_goes_on_to_streamlit(static_dir: Path) -> None:
    app, passed = _middleware(static_dir)
    (static_dir / "static" / "js" / "index.abc123.js").unlink()
    assert _call(app, "/static/js/index.abc123.js")[1]["body"] == b"streamlit" and passed == ["/static/js/index.abc123.js"]
