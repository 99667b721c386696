"""The automatic labels cached on disk, by recording and roadmap content (#31).

A new app server opening a recording it labelled before reads the labels back instead of running
RLA, GTL and VFA again (about a second at 4M rows). An entry is one Arrow IPC file per
(recording files, roadmap bytes, cache version): the per-track labels table, and the per-row road
codes with the road names in the file's metadata. A damaged or mismatched entry is labelled
again and rewritten; nothing else reads these files.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.feather as feather

from intent_core.data import Recording, RecordingSource
from intent_core.data.cache import fingerprint
from intent_core.fileio import atomic_write
from intent_core.labelling.pipeline import LabelResult, label_recording
from intent_core.labelling.rla import RoadLabels
from intent_core.roadmap import Roadmap

LABELS_CACHE_VERSION: Final[int] = 1
"""Raised whenever the pipeline would label the same input otherwise: old entries are then unused."""
_METADATA_KEY: Final[bytes] = b"intent.labels"


def labels_cache_path(cache_dir: Path, source: RecordingSource, roadmap_path: Path) -> Path:
    """The entry of one recording (its files' sizes and times) with one roadmap (its bytes)."""
    identity = json.dumps(
        [
            fingerprint(source, LABELS_CACHE_VERSION),
            source.dataset,
            str(source.folder),
            source.key,
            hashlib.sha256(roadmap_path.read_bytes()).hexdigest(),
        ]
    )
    digest = hashlib.sha256(identity.encode("utf-8")).hexdigest()[:24]
    return cache_dir / source.dataset / "labels" / f"{digest}.arrow"


def label_recording_cached(recording: Recording, source: RecordingSource, roadmap_path: Path, cache_dir: Path | None) -> LabelResult:
    """The recording's automatic labels with the roadmap at ``roadmap_path``: read from
    ``cache_dir`` where an entry is there and fits the recording, else labelled and written."""
    if cache_dir is None:
        return label_recording(recording, Roadmap.load(roadmap_path))
    path = labels_cache_path(cache_dir, source, roadmap_path)
    cached = _read(path, recording)
    if cached is not None:
        return cached
    result = label_recording(recording, Roadmap.load(roadmap_path))
    # A cache that cannot be written costs the next server the labelling, nothing more.
    with contextlib.suppress(OSError):
        atomic_write(path, lambda name: feather.write_feather(_table(result), name, compression="lz4"))
    return result


def _table(result: LabelResult) -> pa.Table:
    """One table of N rows (the recording's): road codes, the unique road; the labels table in
    the metadata as an Arrow IPC stream, with the road names."""
    road = result.roads.road.astype("category")
    labels_sink = pa.BufferOutputStream()
    labels_table = pa.Table.from_pandas(result.labels, preserve_index=False)
    with pa.ipc.new_stream(labels_sink, labels_table.schema) as writer:
        writer.write_table(labels_table)
    metadata = {
        "categories": [str(name) for name in road.cat.categories],
        "road_ids": list(result.roads.road_ids),
        "labels": labels_sink.getvalue().to_pybytes().hex(),
    }
    return pa.table(
        {"road": road.cat.codes.to_numpy(dtype=np.int32), "unique_road": np.asarray(result.roads.unique_road, dtype=np.int16)},
        metadata={_METADATA_KEY: json.dumps(metadata).encode("utf-8")},
    )


def _read(path: Path, recording: Recording) -> LabelResult | None:
    if not path.is_file():
        return None
    try:
        table = feather.read_table(path, memory_map=False)
        metadata = json.loads(table.schema.metadata[_METADATA_KEY])
        if table.num_rows != len(recording.tracks):
            return None
        codes = table.column("road").to_numpy()
        categories = [str(name) for name in metadata["categories"]]
        road = pd.Series(pd.Categorical.from_codes(codes, categories=categories), index=recording.tracks.index, name="road")
        labels = pa.ipc.open_stream(bytes.fromhex(metadata["labels"])).read_all().to_pandas()
        for column in ("eventFrame", "autoEventFrame"):
            labels[column] = labels[column].astype("Int64")
        roads = RoadLabels(
            road=road, unique_road=table.column("unique_road").to_numpy().astype(np.int16), road_ids=tuple(metadata["road_ids"])
        )
    except (OSError, ValueError, KeyError, TypeError, pa.ArrowException):
        return None  # damaged or from another version: labelled again
    return LabelResult(recording=recording, roads=roads, labels=labels)
