"""How fast the app's server answers on a kept-alive connection, as a browser asks for Streamlit's scripts.

Run: ``.venv/bin/python -m benchmarks.bench_serving [--requests 60]``.

Starts the app on the bundled sample and asks for ``--requests`` of Streamlit's own scripts, as a
browser does on a first visit: all on one kept-alive connection, and (the baseline) each on a
new connection. With Nagle's algorithm on the server's sockets an answer on a kept-alive
connection waits for the client's delayed acknowledgement, about 40 ms; a new connection's first
answer does not (#31, ``ui.serving.send_without_delay``). Prints the median milliseconds per
answer in both cases and their ratio (goal: the kept-alive answer no slower than a new connection's).
"""

from __future__ import annotations

import argparse
import http.client
import statistics
import tempfile
import time
from pathlib import Path


def _timed(port: int, paths: list[str], kept_alive: bool) -> list[float]:
    seconds = []
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    for path in paths:
        if not kept_alive:
            connection.close()
            connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        started = time.perf_counter()
        connection.request("GET", path)
        response = connection.getresponse()
        response.read()
        seconds.append(time.perf_counter() - started)
        if response.status != 200:
            raise RuntimeError(f"{path}: HTTP {response.status}")
    connection.close()
    return seconds


def main() -> None:
    from streamlit import file_util

    from tests.browser.conftest import start_streamlit, stop
    from ui.serving import bundle_files

    parser = argparse.ArgumentParser()
    parser.add_argument("--requests", type=int, default=60)
    args = parser.parse_args()
    paths = sorted(path for path in bundle_files(Path(file_util.get_static_dir())) if path.endswith(".js"))[: args.requests]
    with tempfile.TemporaryDirectory() as scratch:
        process, url = start_streamlit(Path(scratch), ["--data", "data/sample"])
        try:
            port = int(url.rsplit(":", 1)[1])
            _timed(port, paths, kept_alive=True)  # every file read into the server's memory once
            kept = _timed(port, paths, kept_alive=True)
            fresh = _timed(port, paths, kept_alive=False)
        finally:
            stop(process)
    kept_ms, fresh_ms = 1000 * statistics.median(kept), 1000 * statistics.median(fresh)
    print(f"{len(paths)} of Streamlit's scripts, median per answer:")
    print(f"  each on a new connection (baseline)   {fresh_ms:6.2f} ms")
    print(f"  all on one kept-alive connection      {kept_ms:6.2f} ms  ({kept_ms / fresh_ms:.2f}x the baseline; goal <= 1)")


if __name__ == "__main__":
    main()
