"""What one Playback stretch costs the server to send: JSON lists against typed Arrow columns (#31).

Run: ``.venv/bin/python -m benchmarks.bench_stretch [--repeats 7] [--busy 1]``.

For sample recording 01 (about 7 agents a frame) and a tiled copy of it (18 copies at once, about
130 agents a frame, like a busy junction), it packs the stretch the player asks for at frame 300
(5 s back, 6 s ahead: 276 frames) and turns it into what Streamlit puts on the wire, the way the
component's data is serialised:

- **JSON lists** (the baseline, how stretches travelled before): every row column as a list of
  rounded numbers, ``json.dumps``;
- **Arrow** (now): the row columns as one table of typed columns (``ui.player.stretch_rows``),
  through Streamlit's own ``serialize_mixed_data``.

It prints the median time of each (ms, over ``--repeats``), the bytes, and the ratios. The packing
itself (the same for both) is printed beside them. ``--busy N`` keeps N other processes spinning.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks._tiled import tiled_recording
from benchmarks.bench_playback_speeds import beside_busy
from intent_core.data import load_recording
from intent_core.playback import PlaybackScene
from intent_core.workspace import SAMPLE_DATA_DIR
from ui.player import ROW_COLUMNS, PlayerSpec, PlayerStart, pack_window, window_frames

JSON_DECIMALS = {"x": 2, "y": 2, "heading": 1, "length": 2, "width": 2, "speed": 1, "confidence": 2}
"""The rounding the JSON stretches used (fewer characters a number)."""
FRAME = 300


def _spec(window: dict[str, Any], num_frames: int) -> PlayerSpec:
    return PlayerSpec(
        player_id="bench", extent_m=(0.0, 100.0, -100.0, 0.0), background=None, background_key="bench", frame_rate_hz=25.0,
        num_frames=num_frames, window=window, trail_frames=125, show_ids=True, selected=None,
        start=PlayerStart(token=1, frame=FRAME, playing=False, speed=1.0), keys="playback", speeds=(1.0,), max_height_share=0.6,
    )  # fmt: skip


def as_json_lists(window: dict[str, Any], num_frames: int) -> bytes:
    """The baseline: the stretch with every row column as a JSON list, as it travelled before."""
    data = _spec(window, num_frames).data()
    data.pop("rows")
    data["window"] = dict(data["window"])
    for name in ROW_COLUMNS:
        values = np.asarray(window[name])
        data["window"][name] = np.round(values.astype(float), JSON_DECIMALS[name]).tolist() if name in JSON_DECIMALS else values.tolist()
    return json.dumps(data).encode()


def as_arrow(window: dict[str, Any], num_frames: int) -> bytes:
    """Now: the JSON part and the typed row columns as Arrow, as Streamlit serialises them."""
    from streamlit.components.v2.bidi_component.serialization import serialize_mixed_data
    from streamlit.proto.BidiComponent_pb2 import BidiComponent

    proto = BidiComponent()
    serialize_mixed_data(_spec(window, num_frames).data(), proto)
    return proto.mixed.SerializeToString()


def _median_ms(work: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        work()
        times.append(1000 * (time.perf_counter() - started))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--busy", type=int, default=0)
    args = parser.parse_args()
    base = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    recordings = {"sample 01": base, "18 copies of 01": tiled_recording(18 * len(base.tracks))}
    with beside_busy(args.busy):
        print(f"stretch at frame {FRAME} (5 s back, 6 s ahead), median of {args.repeats}, {args.busy} busy process(es)")
        for name, recording in recordings.items():
            scene = PlaybackScene(recording)
            frames = window_frames(FRAME, 1.0, recording.meta.frame_rate_hz, scene.num_frames)
            window = pack_window(scene, frames)
            rows = len(window["track"])
            pack_ms = _median_ms(lambda scene=scene, frames=frames: pack_window(scene, frames), args.repeats)
            json_ms = _median_ms(lambda window=window, n=scene.num_frames: as_json_lists(window, n), args.repeats)
            arrow_ms = _median_ms(lambda window=window, n=scene.num_frames: as_arrow(window, n), args.repeats)
            json_bytes, arrow_bytes = len(as_json_lists(window, scene.num_frames)), len(as_arrow(window, scene.num_frames))
            print(
                f"{name}: {len(frames)} frames, {rows} rows; packing {pack_ms:.1f} ms; "
                f"JSON lists {json_ms:.1f} ms {json_bytes / 1e3:.0f} kB; Arrow {arrow_ms:.1f} ms {arrow_bytes / 1e3:.0f} kB "
                f"(time x{arrow_ms / json_ms:.2f}, bytes x{arrow_bytes / json_bytes:.2f} of JSON's)",
                flush=True,
            )


if __name__ == "__main__":
    main()
