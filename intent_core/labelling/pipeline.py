"""The whole labelling step for one recording: RLA, GTL and VFA, as labels and per-frame tables."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE, STATUS_AUTO
from intent_core.data.recording import Recording
from intent_core.errors import IntentError
from intent_core.labelling.gtl import NO_EVENT_FRAME, ground_truth
from intent_core.labelling.labels_csv import IDENTITY_COLUMNS, LABEL_COLUMNS
from intent_core.labelling.rla import RoadLabels, label_roads
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.roadmap import Roadmap


class RoadmapMismatchError(IntentError, ValueError):
    """The roadmap belongs to another location than the recording."""


@dataclass
class LabelResult:
    """Labels of one recording. ``labels``: one row per track (LABEL_COLUMNS, status auto, then
    IDENTITY_COLUMNS: what the recording is known by)."""

    recording: Recording
    roads: RoadLabels
    labels: pd.DataFrame

    @cached_property
    def frames(self) -> pd.DataFrame:
        """The paper's "filtered csv" with the automatic labels."""
        return frames_table(self.recording, self.roads, self.labels)

    def summary(self) -> dict[str, int]:
        """Counts per maneuver among kept tracks, and per exclusion reason."""
        return label_counts(self.labels)


def label_counts(labels: pd.DataFrame) -> dict[str, int]:
    """A labels table's counts: ``maneuver.<name>`` among kept tracks, ``excluded.<reason>``,
    ``tracks`` and ``kept``."""
    kept = labels[labels["excluded"] == EXCLUDED_NONE]
    counts = {f"maneuver.{name}": int(n) for name, n in kept["maneuver"].value_counts().items()}
    excluded = labels[labels["excluded"] != EXCLUDED_NONE]
    counts.update({f"excluded.{name}": int(n) for name, n in excluded["excluded"].value_counts().items()})
    counts["tracks"] = len(labels)
    counts["kept"] = len(kept)
    return counts


def frames_table(recording: Recording, roads: RoadLabels, labels: pd.DataFrame) -> pd.DataFrame:
    """Every tracks row plus road, maneuver, eventFrame and excluded, taken from ``labels`` (the
    automatic ones or corrected ones from the label store)."""
    per_track = labels.set_index("trackId")
    track = recording.tracks["trackId"]
    frames = recording.tracks.copy()
    frames["road"] = roads.road.astype(str).to_numpy()
    frames["maneuver"] = track.map(per_track["maneuver"]).to_numpy()
    frames["eventFrame"] = track.map(per_track["eventFrame"]).astype("Int64").to_numpy()
    frames["excluded"] = track.map(per_track["excluded"]).to_numpy()
    return frames


def label_recording(recording: Recording, roadmap: Roadmap, *, check_location: bool = True) -> LabelResult:
    """Run RLA over every row, then GTL and VFA per track; all values are the pipeline's (status auto)."""
    if check_location and roadmap.location_id != recording.location_id:
        raise RoadmapMismatchError(
            f"The roadmap is for location {roadmap.location_id}, but recording {recording.recording_id:02d} "
            f"is at location {recording.location_id} (expected a roadmap of location {recording.location_id})."
        )
    tracks, meta = recording.tracks, recording.tracks_meta
    roads = label_roads(tracks, roadmap)
    track_ids = meta["trackId"].to_numpy()
    gtl = ground_truth(tracks, roads, roadmap, track_ids=track_ids)
    excluded = exclusion_reasons(tracks, meta).reindex(track_ids).to_numpy()
    is_excluded = excluded != EXCLUDED_NONE
    maneuver = np.where(is_excluded, "", gtl["maneuver"].to_numpy(dtype=object))
    event = pd.array(
        np.where(is_excluded | (gtl["eventFrame"].to_numpy() == NO_EVENT_FRAME), -1, gtl["eventFrame"].to_numpy()), dtype="Int64"
    )
    event[event == -1] = pd.NA
    labels = pd.DataFrame(
        {
            "recordingId": np.full(len(track_ids), recording.recording_id, dtype=np.int64),
            "trackId": track_ids,
            "class": meta["class"].astype(str).to_numpy(dtype=object),
            "excluded": excluded.astype(object),
            "entryRoad": np.where(is_excluded, "", gtl["entryRoad"].to_numpy(dtype=object)),
            "exitRoad": np.where(is_excluded, "", gtl["exitRoad"].to_numpy(dtype=object)),
            "maneuver": maneuver,
            "eventFrame": event,
            "autoManeuver": maneuver,
            "autoEventFrame": event.copy(),
            "status": STATUS_AUTO,
            "annotator": "",
            "updatedAt": "",
            "note": "",
            "dataset": recording.dataset,
            "recordingName": recording.key,
        }
    )
    return LabelResult(recording=recording, roads=roads, labels=labels[[*LABEL_COLUMNS, *IDENTITY_COLUMNS]])
