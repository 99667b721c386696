"""Job specs round-trip through spec.json, and the notes on what a model is applied to."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from intent_core.errors import IntentError
from intent_core.experiments import model_data_notes
from intent_core.experiments.specs import AblationJobSpec, TrainJobSpec, job_spec_from_dict
from intent_core.model.settings import ModelSettings, WindowConfig

SOURCE: dict[str, Any] = {
    "data_dir": "/data/inD", "train_ids": (1, 2), "test_ids": (3,), "roadmaps": ("/maps/location_1.roadmap.json",),
    "labels_csvs": ("/labels/01.csv", "/labels/02.csv"), "workspace": "/ws", "dataset": "ind",
}  # fmt: skip


def test_an_ablation_spec_round_trips_through_json_with_every_field() -> None:
    spec = AblationJobSpec(**SOURCE, out_dir="/out", epochs=7, seeds=3, only=("base", "tanh"), patience=4, jobs=2)
    data = json.loads(json.dumps(spec.to_dict()))
    assert data["kind"] == "ablate" and data["roadmaps"] == ["/maps/location_1.roadmap.json"] and data["jobs"] == 2
    assert job_spec_from_dict(data) == spec


def test_a_train_spec_round_trips_and_paths_become_text() -> None:
    spec = TrainJobSpec(**SOURCE, out_dir="/out/m", settings=ModelSettings().with_values({"epochs": 3}), preset="paper")
    data = spec.to_dict()
    assert data["kind"] == "train" and data["labels_csvs"] == ["/labels/01.csv", "/labels/02.csv"]
    assert job_spec_from_dict(json.loads(json.dumps(data))) == spec
    with_path = TrainJobSpec(**{**SOURCE, "workspace": Path("/ws")}, out_dir="/out/m").to_dict()  # type: ignore[arg-type]
    assert with_path["workspace"] == "/ws" and isinstance(with_path["workspace"], str)


def test_an_incomplete_spec_is_one_sentence_naming_what_lacks() -> None:
    with pytest.raises(IntentError) as error:
        job_spec_from_dict({"kind": "ablate", "data_dir": "/d", "train_ids": [1]})
    assert str(error.value) == "The ablate job spec lacks test_ids, out_dir, epochs (it holds data_dir, kind, train_ids)."
    with pytest.raises(IntentError, match=r"Unknown job kind 'x' \(expected one of train, ablate\)\."):
        job_spec_from_dict({"kind": "x"})


@dataclass
class _Recording:
    recording_id: int
    location_id: int
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Model:
    info: dict[str, Any]
    window: WindowConfig = field(default_factory=WindowConfig)


def test_model_notes_name_training_recordings_unseen_locations_and_resampling(tmp_path: Path) -> None:
    data = {"frame_rate_hz": 25.0, "data_dir": str(tmp_path), "train_recordings": [1, 2], "locations": {"1": 101, "2": 101}}
    model = _Model({"data": data})
    recordings = [_Recording(2, 101), _Recording(5, 102, ["Recorded at 30 Hz, resampled to the model's 25 Hz.", "other"])]
    assert model_data_notes(model, tmp_path, recordings) == [  # type: ignore[arg-type]
        "Recording 02 was used to train this model: its scores are not a held-out test.",
        "Location 102 was never seen in training: expect lower accuracy than on a known junction.",
        "Recorded at 30 Hz, resampled to the model's 25 Hz.",
    ]
    # Another folder's recording 02 is another recording; a known location is no news.
    elsewhere = tmp_path / "other"
    assert model_data_notes(model, elsewhere, [_Recording(2, 101)]) == []  # type: ignore[arg-type]
    assert model_data_notes(_Model({"data": {**data, "locations": {}}}), elsewhere, [_Recording(2, 102)]) == []  # type: ignore[arg-type]
    # A model that reads the junction from the roadmap is made for new junctions: the note says what it hangs on.
    reads_roadmap = _Model({"data": data}, WindowConfig(feature_set="junction", encoding="junction"))
    assert model_data_notes(reads_roadmap, elsewhere, [_Recording(5, 102)]) == [  # type: ignore[arg-type]
        "Location 102 was never seen in training: this model reads the junction from the roadmap, so its arrows are only as good "
        "as the roads drawn there (every arm's entry and exit road)."
    ]


def test_a_markdown_table_shows_missing_values_as_a_dash_and_numbers_to_four_places() -> None:
    import pandas as pd

    from intent_core.experiments.paper_tables import _markdown

    # An object column keeps None as None (a str column would turn it into NaN).
    table = pd.DataFrame(
        {"base": [0.91514, float("nan")], "tanh": pd.Series([None, "n/a"], dtype=object, index=["Test Accuracy", "Test Loss"])}
    )
    assert table.loc["Test Accuracy", "tanh"] is None
    assert _markdown(table, "metric") == [
        "| metric | base | tanh |",
        "|---|---|---|",
        "| Test Accuracy | 0.9151 | – |",
        "| Test Loss | – | n/a |",
    ]


def test_a_leave_one_location_out_sweep_spec_round_trips_and_runs_on_this_machine_only() -> None:
    spec = AblationJobSpec(data_dir="/d", train_ids=(1, 2), test_ids=(3,), out_dir="/o", split="location", presets=("best", "transfer"))
    again = job_spec_from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and isinstance(again, AblationJobSpec) and again.presets == ("best", "transfer")
    assert job_spec_from_dict({**spec.to_dict(), "split": None, "presets": None}).split == "recordings"
    with pytest.raises(ValueError, match="split must be one of recordings, location, got 'tracks'"):
        AblationJobSpec(data_dir="/d", train_ids=(1,), test_ids=(2,), out_dir="/o", split="tracks")
    with pytest.raises(ValueError, match="runs on this machine: choose the local engine"):
        AblationJobSpec(data_dir="/d", train_ids=(1,), test_ids=(2,), out_dir="/o", split="location", engine="ray")
