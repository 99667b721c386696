"""Streamlit's bundle answered from memory (ui.serving): exact names only, the rest passed on; and
connections that send without Nagle's delay."""

from __future__ import annotations

import asyncio.base_events
import socket
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from ui.serving import IMMUTABLE_MAX_AGE_S, BundleFromMemory, bundle_files, send_without_delay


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


def _accepted_nodelay(listener: socket.socket) -> int:
    """TCP_NODELAY of the transport asyncio makes for one connection accepted on ``listener``."""

    async def accept_one() -> int:
        accepted: asyncio.Future[int] = asyncio.get_running_loop().create_future()

        class Protocol(asyncio.Protocol):
            def connection_made(self, transport: asyncio.BaseTransport) -> None:
                sock = transport.get_extra_info("socket")
                accepted.set_result(sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))
                transport.close()

        server = await asyncio.get_running_loop().create_server(Protocol, sock=listener)
        client = socket.create_connection(listener.getsockname())
        try:
            return await asyncio.wait_for(accepted, timeout=10)
        finally:
            client.close()
            server.close()

    outcome: list[int] = []
    runner = threading.Thread(target=lambda: outcome.append(asyncio.run(accept_one())))  # a loop of its own
    runner.start()
    runner.join(timeout=30)
    return outcome[0]


def _listener_like_streamlits() -> socket.socket:
    """A listening socket made as Streamlit's server makes its own: ``socket.socket(family)``, proto 0."""
    from streamlit.web.server.starlette.starlette_server import _bind_socket

    listener = _bind_socket("127.0.0.1", 0, 8)
    assert listener.proto == 0
    return listener


def test_connections_to_a_socket_bound_as_streamlit_binds_send_without_delay(monkeypatch) -> None:
    monkeypatch.setattr(asyncio.base_events, "_set_nodelay", asyncio.base_events._set_nodelay)  # restored after the test
    with _listener_like_streamlits() as listener:
        assert _accepted_nodelay(listener) == 0  # asyncio's own rule skips a proto-0 socket: Nagle stays on
    assert send_without_delay() is True
    with _listener_like_streamlits() as listener:
        assert _accepted_nodelay(listener) == 1
    plain = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    plain.bind(("127.0.0.1", 0))
    plain.listen(8)
    with plain:
        assert _accepted_nodelay(plain) == 1  # what asyncio did already, unchanged


def test_without_asyncios_hook_the_server_starts_as_before(monkeypatch) -> None:
    monkeypatch.delattr(asyncio.base_events, "_set_nodelay")
    assert send_without_delay() is False
