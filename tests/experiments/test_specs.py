"""Job specs round-trip through spec.json; an incomplete one is one sentence."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from intent_core.errors import IntentError
from intent_core.experiments.specs import AblationJobSpec, TrainJobSpec, job_spec_from_dict
from intent_core.model.settings import ModelSettings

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


def test_a_leave_one_location_out_sweep_spec_round_trips_and_runs_on_this_machine_only() -> None:
    spec = AblationJobSpec(data_dir="/d", train_ids=(1, 2), test_ids=(3,), out_dir="/o", split="location", presets=("best", "transfer"))
    again = job_spec_from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and isinstance(again, AblationJobSpec) and again.presets == ("best", "transfer")
    assert job_spec_from_dict({**spec.to_dict(), "split": None, "presets": None}).split == "recordings"
    with pytest.raises(ValueError, match="split must be one of recordings, location, got 'tracks'"):
        AblationJobSpec(data_dir="/d", train_ids=(1,), test_ids=(2,), out_dir="/o", split="tracks")
    with pytest.raises(ValueError, match="runs on this machine: choose the local engine"):
        AblationJobSpec(data_dir="/d", train_ids=(1,), test_ids=(2,), out_dir="/o", split="location", engine="ray")
