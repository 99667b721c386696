"""What a turning vehicle's motion tells 2 s and more before its event (#28), at the generated
junctions where every turning driver moves over before the turn and where none does.

Run: ``.venv/bin/python -m benchmarks.bench_cues [--move-shares 1,0] [--out DIR]`` (a few seconds;
the junction folders are ``bench_transfer``'s, generated once).

A window ends at least the horizon (2 s) before its event, the first frame on the exit road. Per
lead time (the window's last frame to the event) and maneuver, over every labelled track of every
generated junction: how far the heading turned over the transfer preset's window (1.6 s), the
speed, and how far left of its traffic's line on the entry road it drives (``jEntryAcrossLine``,
the model's input). Where these do not part the maneuvers, no model can tell them apart that early, and
accuracy within 3 s is bounded by what is left (the speed).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from benchmarks.bench_behaviour import _shares
from benchmarks.bench_transfer import junction_folder
from intent_core.experiments import DataSpec
from intent_core.model.presets import PRESETS
from intent_core.model.settings import WindowConfig
from intent_core.roadmap import wrap_deg_signed
from intent_core.sample.geometry import INTERSECTION_LOCATIONS

LEAD_TIMES_S: Final[tuple[float, ...]] = (2.0, 2.5, 3.0, 4.0)
MANEUVERS: Final[tuple[str, ...]] = ("straight", "left", "right")
ACROSS_LINE: Final[str] = "jEntryAcrossLine"


def cue_rows(spec: DataSpec, recording_ids: list[int], window: WindowConfig) -> pd.DataFrame:
    """One row per (track, lead time): maneuver, lead_s, heading_turn_deg (over the window before
    that frame), speed_mps and across_line_m at the frame ``lead_s`` before the event."""
    tables = []
    for recording, labels in spec.labelled(recording_ids, junction=True):
        rate_hz = recording.meta.frame_rate_hz
        usable = labels[labels["maneuver"].isin(MANEUVERS) & labels["eventFrame"].notna() & (labels["excluded"] == "")]
        tracks = recording.tracks[["trackId", "frame", "heading", "xVelocity", "yVelocity", ACROSS_LINE]]
        by_key = tracks.set_index(["trackId", "frame"])
        window_frames = window.at_frame_rate(rate_hz).window_frames
        for lead_s in LEAD_TIMES_S:
            at = usable["eventFrame"].astype(int).to_numpy() - round(lead_s * rate_hz)
            ends = pd.MultiIndex.from_arrays([usable["trackId"].to_numpy(), at])
            starts = pd.MultiIndex.from_arrays([usable["trackId"].to_numpy(), at - window_frames])
            present = ends.isin(by_key.index) & starts.isin(by_key.index)
            end, start = by_key.loc[ends[present]], by_key.loc[starts[present]]
            tables.append(
                pd.DataFrame(
                    {
                        "maneuver": usable["maneuver"].to_numpy()[present],
                        "lead_s": lead_s,
                        "heading_turn_deg": wrap_deg_signed(end["heading"].to_numpy() - start["heading"].to_numpy()),
                        "speed_mps": np.hypot(end["xVelocity"].to_numpy(), end["yVelocity"].to_numpy()),
                        "across_line_m": end[ACROSS_LINE].to_numpy(),
                    }
                )
            )
    return pd.concat(tables, ignore_index=True)


def _spread(values: pd.Series) -> str:
    low, mid, high = np.percentile(values, [10, 50, 90])
    return f"{mid:6.2f} ({low:6.2f} to {high:6.2f})"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--move-shares", type=_shares, default=[1.0, 0.0])
    parser.add_argument("--out", type=Path, default=Path("data/workspace/bench_transfer"))
    args = parser.parse_args()
    ids = list(range(1, 3 * len(INTERSECTION_LOCATIONS) + 1))
    for share in args.move_shares:
        spec = DataSpec(junction_folder(args.out, share), label_source="auto", workspace=args.out / "workspace")
        rows = cue_rows(spec, ids, PRESETS["transfer"].settings.window)
        print(f"Turning drivers who move over: {share:g}; median (10% to 90%) over the tracks of {len(ids)} recordings")
        print(f"  {'lead':>5s} {'maneuver':9s} {'tracks':>6s}  {'heading turned (deg)':26s} {'speed (m/s)':26s} across the line (m)")
        for (lead_s, maneuver), group in rows.groupby(["lead_s", "maneuver"]):
            print(
                f"  {lead_s:4.1f}s {maneuver:9s} {len(group):6d}  {_spread(group['heading_turn_deg']):26s} "
                f"{_spread(group['speed_mps']):26s} {_spread(group['across_line_m'])}"
            )


if __name__ == "__main__":
    main()
