"""How the app's server answers Streamlit's own scripts, styles and fonts (``app.py``'s middleware).

A browser's first visit fetches about 110 of them from the server: some 60 for the page shell,
then about 45 more for the widgets and the player while the first script run goes on. Streamlit
answers each through its static-files handler (a stat and a read on a worker thread, its
middleware): 2.3 ms of the server's time each on 2 cores, about 250 ms in all, shared with the
first page's run (#31). The files are Streamlit's content-hashed bundle: a name always holds the
same bytes, and Streamlit tells the browser so (``immutable``). So they are answered here from
memory, each read once.

Every connection also sends at once (:func:`send_without_delay`): without it, each answer on a
kept-alive connection waited 40 ms.
"""

from __future__ import annotations

import asyncio.base_events
import mimetypes
import socket
from collections.abc import Awaitable, Callable, MutableMapping
from pathlib import Path
from typing import Any, Final

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

IMMUTABLE_MAX_AGE_S: Final[int] = 365 * 24 * 60 * 60
"""What Streamlit's own handler says of its bundle (``public, immutable``, a year)."""
PASSED_ON_HEADERS: Final[frozenset[bytes]] = frozenset({b"range", b"if-none-match", b"if-modified-since", b"if-range"})
"""A request with one of these (a part of a file, a revalidation) goes to Streamlit, which answers them."""


def bundle_files(static_dir: Path, base_url_path: str = "") -> dict[str, Path]:
    """Every file of Streamlit's bundle by the URL path it is asked for (``/static/js/x.js``, under
    ``server.baseUrlPath`` when set). Only these exact paths are answered: no name from a request
    ever reaches the file system."""
    bundle = static_dir / "static"
    base = base_url_path.strip("/")
    prefix = f"/{base}/static/" if base else "/static/"
    return {prefix + path.relative_to(bundle).as_posix(): path for path in bundle.rglob("*") if path.is_file()}


def _content_type(path: Path) -> bytes:
    """The type Streamlit's handler (Starlette's) gives the file: a charset for text only."""
    kind = mimetypes.guess_type(path.name)[0] or "text/plain"
    if kind.startswith("text/"):
        kind += "; charset=utf-8"
    return kind.encode("latin-1")


class BundleFromMemory:
    """ASGI middleware: a GET or HEAD of a file of Streamlit's bundle is answered from memory;
    every other request (the page itself, its socket, a range, an unknown name) goes on to
    Streamlit unchanged."""

    def __init__(self, app: ASGIApp, static_dir: Path | None = None, base_url_path: str | None = None) -> None:
        self.app = app
        if static_dir is None or base_url_path is None:
            from streamlit import config, file_util

            static_dir = static_dir or Path(file_util.get_static_dir())
            base_url_path = base_url_path if base_url_path is not None else str(config.get_option("server.baseUrlPath") or "")
        self._files = bundle_files(static_dir, base_url_path)
        self._answers: dict[str, tuple[bytes, list[tuple[bytes, bytes]]]] = {}

    def _answer(self, url_path: str) -> tuple[bytes, list[tuple[bytes, bytes]]] | None:
        """The file's bytes and headers, read the first time it is asked for (None if it cannot be read)."""
        answer = self._answers.get(url_path)
        if answer is None:
            path = self._files[url_path]
            try:
                body = path.read_bytes()
            except OSError:
                return None  # Streamlit's handler gives its own answer
            headers = [
                (b"content-type", _content_type(path)),
                (b"content-length", str(len(body)).encode("latin-1")),
                (b"cache-control", f"public, immutable, max-age={IMMUTABLE_MAX_AGE_S}".encode("latin-1")),
            ]
            answer = self._answers[url_path] = (body, headers)
        return answer

    def _answerable(self, scope: Scope) -> bool:
        return (
            scope["type"] == "http"
            and scope.get("method") in {"GET", "HEAD"}
            and scope.get("path") in self._files
            and not any(name.lower() in PASSED_ON_HEADERS for name, _ in scope.get("headers", ()))
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Answer a bundle file from memory, or pass the request on."""
        answer = self._answer(scope["path"]) if self._answerable(scope) else None
        if answer is None:
            await self.app(scope, receive, send)
            return
        body, headers = answer
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        await send({"type": "http.response.body", "body": body if scope["method"] == "GET" else b""})


def _set_nodelay_any_tcp(sock: socket.socket) -> None:
    """asyncio's ``_set_nodelay`` without its ``proto == IPPROTO_TCP`` condition: a TCP socket
    made with proto 0 (``socket.socket(family)``, what Streamlit binds) is as much TCP."""
    if sock.family in {socket.AF_INET, socket.AF_INET6} and sock.type == socket.SOCK_STREAM:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def send_without_delay() -> bool:
    """Make every TCP connection the server accepts from now on send without Nagle's delay; False
    where this Python's asyncio has no hook for it (the server then runs as before).

    asyncio turns Nagle's algorithm off for each new connection, but only for a socket whose
    ``proto`` is IPPROTO_TCP, and Streamlit binds its listening socket with proto 0, so the
    connections it accepts keep Nagle on. An answer is two writes (its headers, then its body):
    the body waits for the browser to acknowledge the headers, and the browser delays that
    acknowledgement by 40 ms. Measured on the app's server: 46 of Streamlit's scripts on one
    kept-alive connection took 40 ms each, and 0.4 ms each with this (#31,
    ``benchmarks/bench_serving``). A session's socket is such a connection too."""
    if not callable(getattr(asyncio.base_events, "_set_nodelay", None)):
        return False
    asyncio.base_events._set_nodelay = _set_nodelay_any_tcp  # type: ignore[attr-defined]
    return True
