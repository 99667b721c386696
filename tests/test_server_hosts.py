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
