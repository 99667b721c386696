"""The app's server answers to its own names only (#32, DNS rebinding): a page elsewhere whose name
resolves to this machine gets no WebSocket, so it can drive nothing (decisions, jobs, folders)."""

from __future__ import annotations

import base64
import os
import socket
from pathlib import Path
from urllib.parse import urlparse

import pytest

from tests.browser.conftest import start_streamlit, stop


def _upgrade_status(url: str, host: str, origin: str) -> int:
    """The HTTP status Streamlit's server answers to a WebSocket handshake with these headers."""
    parsed = urlparse(url)
    key = base64.b64encode(os.urandom(16)).decode()
    request = (
        "GET /_stcore/stream HTTP/1.1\r\n"
        f"Host: {host}\r\n"
        f"Origin: {origin}\r\n"
        "Upgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    with socket.create_connection((parsed.hostname, parsed.port), timeout=30) as connection:
        connection.sendall(request.encode())
        status_line = connection.recv(4096).split(b"\r\n", 1)[0].decode()
    return int(status_line.split()[1])


@pytest.fixture(scope="module")
def server_url(tmp_path_factory: pytest.TempPathFactory):
    process, url = start_streamlit(Path(tmp_path_factory.mktemp("hosts")))
    try:
        yield url
    finally:
        stop(process)


def test_a_foreign_host_gets_no_websocket(server_url: str) -> None:
    port = urlparse(server_url).port
    assert _upgrade_status(server_url, f"evil.example:{port}", f"http://evil.example:{port}") == 403
    assert _upgrade_status(server_url, "evil.example", "http://evil.example") == 403


@pytest.mark.parametrize("name", ["127.0.0.1", "localhost"])
def test_the_apps_own_names_get_it(server_url: str, name: str) -> None:
    port = urlparse(server_url).port
    assert _upgrade_status(server_url, f"{name}:{port}", f"http://{name}:{port}") == 101


def test_streamlits_scripts_come_from_memory_as_streamlit_would_answer_them(server_url: str) -> None:
    """#31: the bundle's files are answered from memory (ui.serving) with the bytes and headers of
    Streamlit's own handler, which still answers a revalidation; the page itself is Streamlit's."""
    import re
    import urllib.request

    def get(path: str, headers: dict[str, str] | None = None):
        with urllib.request.urlopen(urllib.request.Request(f"{server_url}{path}", headers=headers or {}), timeout=30) as response:
            return response.read(), {name.lower(): value for name, value in response.headers.items()}

    index, index_headers = get("/")
    assert index_headers["cache-control"] == "no-cache"
    scripts = re.findall(rb'src="\.?(/static/js/[^"]+\.js)"', index)
    assert scripts, "the page names its main script"
    ours, our_headers = get(scripts[0].decode())
    theirs, their_headers = get(scripts[0].decode(), {"If-None-Match": '"not-this-one"'})
    assert ours == theirs and len(ours) > 10_000
    assert "etag" in their_headers and "etag" not in our_headers, "the second answer is Streamlit's own"
    for name in ("content-type", "cache-control", "content-length"):
        assert our_headers[name] == their_headers[name], name
