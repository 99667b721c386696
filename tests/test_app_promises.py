"""README promises of the Roads, Review and Models pages that AppTest can drive (the browser tests
take uploads, downloads, keys and table selections)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest

from intent_core.data import load_recording
from intent_core.labelling import label_recording
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.workspace import REPO_ROOT, SAMPLE_DATA_DIR
from tests.fakes.app_pages import APP, caption_with, open_page, player_data
from tests.fakes.waiting import wait_until
from ui.state import escape_markdown


def test_a_workspace_roadmap_wins_over_the_data_folders(tmp_path: Path, monkeypatch) -> None:
    workspace = tmp_path / "ws"
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    shipped = json.loads((SAMPLE_DATA_DIR / roadmap_filename(101)).read_text())
    shipped["roads"] = shipped["roads"][:5]
    (workspace / "roadmaps").mkdir(parents=True)
    mine = workspace / "roadmaps" / roadmap_filename(101)
    mine.write_text(json.dumps(shipped))
    app = open_page("pages/roads.py")
    assert caption_with(app, "Location 101").startswith(f"Location 101 · 5 regions · saved in `{mine}`")


def test_roads_duplicate_transition_override_and_a_backup_on_the_second_save(tmp_path: Path, monkeypatch) -> None:
    workspace = tmp_path / "ws"
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    app = open_page("pages/roads.py")
    target = workspace / "roadmaps" / "ind" / roadmap_filename(101)

    # The first save has nothing to back up: the data folder's roadmap stays where it is.
    app.button(key="rd_save").click().run()
    assert target.is_file() and not target.with_name(target.name + ".bak").exists()
    first_saved = target.read_text()

    chosen = app.selectbox(key="rd_region").value
    app.button(key="rd_duplicate").click().run()
    work = app.session_state["rd_work_101"]
    copies = [road for road in work["roads"] if road["id"] == f"{chosen}_2"]
    original = next(road for road in work["roads"] if road["id"] == chosen)
    assert len(work["roads"]) == 9 and len(copies) == 1
    assert copies[0]["polygon"] == original["polygon"] and copies[0]["heading"] == original["heading"]
    app.selectbox(key="rd_region").set_value(f"{chosen}_2").run()
    app.button(key="rd_delete").click().run()
    assert len(app.session_state["rd_work_101"]["roads"]) == 8

    # An override turns the busiest entry/exit pair into u-turns, live.
    recording = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    labels = label_recording(recording, Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(101))).labels
    kept = labels[(labels["excluded"] == "") & (labels["entryRoad"] != "") & (labels["exitRoad"] != "")]
    (entry, exit_), tracks = next(iter(kept.groupby(["entryRoad", "exitRoad"]).size().sort_values(ascending=False).items()))
    assert "u_turn" not in set(kept["maneuver"])
    app.selectbox(key="rd_t_entry").set_value(entry)
    app.selectbox(key="rd_t_exit").set_value(exit_)
    app.selectbox(key="rd_t_maneuver").set_value("u_turn")
    app.button(key="rd_t_set").click().run()
    assert not app.exception
    assert {"from": entry, "to": exit_, "maneuver": "u_turn"} in app.session_state["rd_work_101"]["transitions"]
    counts = next(m.value for m in app.markdown if "unknown rows of moving vehicles" in m.value)
    assert f"u_turn {tracks}" in counts, counts
    assert any(f"{tracks} tracks labelled differently than with the saved roadmap" in c.value for c in app.caption)

    # The second save keeps the first in .bak, and holds the override.
    app.button(key="rd_save").click().run()
    assert any(escape_markdown(".bak") in success.value for success in app.success)
    assert target.with_name(target.name + ".bak").read_text() == first_saved
    saved = Roadmap.load(target)
    assert saved.maneuver(entry, exit_) == "u_turn"


def _queue_size(app: AppTest) -> int:
    heading = next(m.value for m in app.markdown if m.value.startswith("### Track"))
    return int(heading.split(" of ")[1].split("\n")[0])


@pytest.mark.slow
def test_review_model_filters_table_and_mispredictions(tmp_path: Path, monkeypatch) -> None:
    from intent_core.cli import main
    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.inference import review_predictions
    from intent_core.store import LabelStore

    # A weak model (2 epochs, trained at the T-junction only) disagrees on part of the crossing's
    # tracks and is unsure of some: the shipped one is right about nearly every track it trained on.
    weak = str(tmp_path / "ws" / "models" / "weak")
    train = ["train", "--data", str(SAMPLE_DATA_DIR), "--train", "4", "--test", "6", "--out", weak, "--labels", "auto"]
    assert main([*train, "--epochs", "2", "--layers", "1", "--units", "8", "--workspace", str(tmp_path / "ws")]) == 0
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    everyone = _queue_size(app)

    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    recording = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    predicted = review_predictions(IntentModel.load(Path(weak)), recording, store.labels(1))
    table = store.table(1)
    reviewable = table[table["excluded"] == ""].merge(predicted.per_track, left_on="track_id", right_on="trackId")
    disagreeing = int((reviewable["predicted"] != reviewable["maneuver"]).sum())
    unsure = int((reviewable["confidence"] <= 0.6).sum())
    assert 0 < disagreeing < everyone and 0 < unsure < everyone

    app.selectbox(key="rv_model").set_value(weak).run()
    assert not app.exception and _queue_size(app) == everyone
    app.toggle(key="rv_disagree").set_value(True).run()
    assert _queue_size(app) == disagreeing
    app.toggle(key="rv_disagree").set_value(False).run()
    app.slider(key="rv_confidence").set_value(0.6).run()
    assert _queue_size(app) == unsure

    # The Table tab holds every track of the recording, with a decision made on the Review tab.
    first = int(next(m.value for m in app.markdown if m.value.startswith("### Track")).split()[2])
    app.button(key="rv_accept").click().run()
    shown = next(frame.value for frame in app.dataframe if "auto_maneuver" in frame.value.columns)
    assert sorted(shown["track_id"]) == sorted(table["track_id"])
    assert shown.set_index("track_id").loc[first, "status"] == "accepted"

    # Mispredictions: the accuracy over the windows and the table of the wrong ones.
    app.selectbox(key="rv_mis_model").set_value(weak).run()
    assert not app.exception
    windows, probabilities = predicted.windows, predicted.probabilities
    accuracy = float(np.mean(probabilities.argmax(axis=1) == windows.label))
    assert app.metric[0].value == f"{accuracy:.1%}"
    wrong = next(frame.value for frame in app.dataframe if "endFrame" in frame.value.columns)
    assert len(wrong) == int(np.sum(probabilities.argmax(axis=1) != windows.label))
    assert isinstance(wrong, pd.DataFrame)


def test_playback_class_filter_and_hiding_excluded_agents_change_what_the_player_gets(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = AppTest.from_file(APP, default_timeout=180).run()
    app.selectbox(key="pb_model").set_value("none").run()

    def rows_at_first_frame() -> pd.DataFrame:
        window = player_data(app)["window"]
        end = window["offsets"][1]
        return pd.DataFrame(
            {
                "track": window["track"][:end],
                "type": [window["types"][i] for i in window["type"][:end]],
                "excluded": window["excluded"][:end],
            }
        )

    tracks = pd.read_csv(SAMPLE_DATA_DIR / "01_tracks.csv", usecols=["trackId", "frame"])
    classes = pd.read_csv(SAMPLE_DATA_DIR / "01_tracksMeta.csv", usecols=["trackId", "class"]).set_index("trackId")["class"]
    at_zero = tracks.loc[tracks["frame"] == 0, "trackId"]
    everyone = rows_at_first_frame()
    assert sorted(everyone["track"]) == sorted(at_zero)

    app.pills(key="pb_classes").set_value(["car"]).run()
    cars = rows_at_first_frame()
    assert set(cars["type"]) == {"car"} and sorted(cars["track"]) == sorted(t for t in at_zero if classes[t] == "car")

    labels = label_recording(
        load_recording(SAMPLE_DATA_DIR, 1, use_cache=False), Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(101))
    ).labels
    excluded = set(labels.loc[labels["excluded"] != "", "trackId"])
    assert excluded & set(cars["track"]), "a parked car at frame 0 to hide"
    app.toggle(key="pb_excluded").set_value(False).run()
    shown = rows_at_first_frame()
    assert not app.exception
    assert sorted(shown["track"]) == sorted(t for t in at_zero if classes[t] == "car" and t not in excluded)


def _models_page(tmp_path: Path, monkeypatch) -> AppTest:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    return open_page("pages/models.py")


def test_models_evaluate_tab_scores_the_chosen_model_on_the_chosen_recording(
    small_dataset_dir: Path, tiny_model_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    import shutil

    from intent_core.experiments.runs import DataSpec, windows_of
    from intent_core.model.checkpoint import IntentModel

    model_dir = tmp_path / "ws" / "models" / "tiny"
    shutil.copytree(tiny_model_dir, model_dir)
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = AppTest.from_file(APP, default_timeout=180)
    app.session_state["_kept_data_dir"] = str(small_dataset_dir)
    app.run().switch_page("pages/models.py").run()
    app.selectbox(key="eval_model").set_value(str(model_dir))
    app.multiselect(key="eval_ids").set_value([8])
    next(button for button in app.button if button.label == "Evaluate").click().run()
    assert not app.exception and not app.error

    model = IntentModel.load(model_dir)
    windows = windows_of(DataSpec(small_dataset_dir, workspace=tmp_path / "other").labelled([8]), model.window)
    accuracy = float(np.mean(model.predict_raw(windows.features).argmax(axis=1) == windows.label))
    assert any(caption.value == f"{len(windows)} windows from recordings 08" for caption in app.caption)
    table = next(frame.value for frame in app.dataframe if "macro_f1" in frame.value.columns)
    assert table.loc["model", "accuracy"] == pytest.approx(accuracy, abs=1e-9)
    assert table.loc["model", "n"] == len(windows)
    assert {"baseline: majority", "baseline: kinematic", "baseline: trees"} <= set(table.index)


def test_models_ablation_tab_shows_a_results_folder_and_names_a_wrong_one(tmp_path: Path, monkeypatch) -> None:
    folder = REPO_ROOT / "docs" / "results" / "sample-ablation-e50"
    results = pd.read_csv(folder / "results.csv")
    app = _models_page(tmp_path, monkeypatch)
    app.text_input(key="ablation_folder_typed").set_value(str(folder)).run()
    assert not app.exception and not app.error
    # Our experiment-2 table and the paper's setup against the best preset: means over the seeds.
    ours = next(frame.value for frame in app.dataframe if "base model" in frame.value.columns and "Test Accuracy" in frame.value.index)
    means = results.groupby("variant")["test_accuracy"].mean()
    assert ours.loc["Test Accuracy", "base model"] == pytest.approx(means["base"])
    versus = next(frame.value for frame in app.dataframe if "test_accuracy" in frame.value.columns)
    assert versus.loc["best preset", "test_accuracy"] == pytest.approx(means["best"])
    assert app.selectbox(key="ablation_run").options == ["base_curves.png", "best_curves.png"]
    assert len(app.get("image")) == 1, "the chosen run's training curves"

    # A folder whose runs kept their history: the curves are a chart (zoom, hover) on whole epochs.
    fresh = tmp_path / "fresh"
    for run, accuracies in (("base_s0", [0.5, 0.7, 0.8]), ("tanh_s0", [0.4, 0.6])):
        (fresh / "runs" / run).mkdir(parents=True)
        history = [{"epoch": i + 1, "train_loss": 1.0 - a, "val_loss": 1.1 - a, "train_accuracy": a, "val_accuracy": a - 0.05}
                   for i, a in enumerate(accuracies)]  # fmt: skip
        (fresh / "runs" / run / "history.json").write_text(json.dumps(history))
        (fresh / "runs" / run / "curves.png").write_bytes(b"")  # the picture beside it is not shown
    results.to_csv(fresh / "results.csv", index=False)
    app.text_input(key="ablation_folder_typed").set_value(str(fresh)).run()
    assert not app.exception and not app.error
    assert app.selectbox(key="ablation_run").options == ["base_s0", "tanh_s0"]
    app.selectbox(key="ablation_run").set_value(str(fresh / "runs" / "tanh_s0" / "history.json")).run()
    (chart,) = [element for element in app.main if element.type == "plotly_chart"]
    figure = json.loads(chart.proto.spec)
    val_accuracy = next(trace for trace in figure["data"] if trace["name"] == "val accuracy")
    assert val_accuracy["x"] == [1, 2] and val_accuracy["y"] == pytest.approx([0.35, 0.55])
    assert figure["layout"]["xaxis"]["tickformat"] == "d" and figure["layout"]["yaxis2"]["range"] == [0, 1.02]

    app.text_input(key="ablation_folder_typed").set_value(str(tmp_path / "nowhere")).run()
    assert [error.value for error in app.error] == [
        escape_markdown(
            f"{tmp_path / 'nowhere' / 'results.csv'} does not exist (expected a folder written by `python -m intent_core ablate`)."
        )
    ]


@pytest.mark.slow
def test_models_cancel_stops_a_running_training_job(tmp_path: Path, monkeypatch) -> None:
    from intent_core.jobs import JobManager

    app = _models_page(tmp_path, monkeypatch)
    app.text_input(key="train_name").set_value("to-cancel")
    app.number_input(key="train_epochs").set_value(200)
    app.button(key="train_submit").click().run()
    assert not app.exception and not app.error
    manager = JobManager(tmp_path / "ws")
    job = manager.jobs()[0]
    wait_until(lambda: manager.get(job.job_id).state == "running", 120, "the training job to run")
    app.run()
    app.button(key="models_cancel").click().run()
    wait_until(lambda: manager.get(job.job_id).finished, 120, "the cancelled job to stop")
    assert manager.get(job.job_id).state == "cancelled"
    app.run()
    assert any(warning.value == "train cancelled." for warning in app.warning)
    # What was trained until the cancel is kept (best epoch so far), marked as cancelled.
    saved = tmp_path / "ws" / "models" / "to-cancel"
    assert json.loads((saved / "metrics.json").read_text())["cancelled"] is True
    assert len(json.loads((saved / "history.json").read_text())) < 200


def test_models_ablation_on_ray_names_an_unreachable_cluster_and_its_job_carries_the_engine(tmp_path: Path, monkeypatch) -> None:
    import socket

    from intent_core.jobs import JobManager

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{probe.getsockname()[1]}"  # closed once the probe is
    sentence = f"Cannot reach the Ray cluster at {address} (connection refused): is `ray start --head` running there, and is the port open?"
    app = _models_page(tmp_path, monkeypatch)
    assert app.text_input(key="ablation_address").disabled, "no address for the local engine"
    app.radio(key="ablation_engine").set_value("ray").run()
    app.text_input(key="ablation_address").set_value(address).run()
    app.button(key="ablation_cluster_check").click().run()
    assert not app.exception
    assert [error.value for error in app.error] == [escape_markdown(sentence)]
    app.text_input(key="ablation_address").set_value("").run()
    assert not app.error, "the answer was for the other address"

    app.text_input(key="ablation_address").set_value(address).run()
    app.number_input(key="ablation_epochs").set_value(1)
    app.button(key="ablation_submit").click().run()
    assert not app.exception
    manager = JobManager(tmp_path / "ws")
    job = manager.jobs()[0]
    spec = json.loads((job.folder / "spec.json").read_text())
    assert (spec["kind"], spec["engine"], spec["address"], spec["ship_data"]) == ("ablate", "ray", address, False)
    wait_until(lambda: manager.get(job.job_id).finished, 120, "the ablation job to end")
    assert (manager.get(job.job_id).state, manager.get(job.job_id).error) == ("failed", sentence)


def test_models_ablation_tab_shows_a_leave_one_location_out_folder_as_mean_and_sd(tmp_path: Path, monkeypatch) -> None:
    folder = REPO_ROOT / "docs" / "results" / "sample-locations"
    results = pd.read_csv(folder / "locations.csv", keep_default_na=False)
    app = _models_page(tmp_path, monkeypatch)
    app.text_input(key="ablation_folder_typed").set_value(str(folder)).run()
    assert not app.exception and not app.error
    # The first table is the accuracy over all windows (the second, within 3 s of the event).
    overall = next(frame.value for frame in app.dataframe if "model" in frame.value.columns)
    transfer_102 = results[(results["preset"] == "transfer") & (results["held_out"] == 102)]["lstm_accuracy"].astype(float)
    shown = overall[(overall["preset"] == "transfer") & (overall["held-out location"] == 102)].iloc[0]
    assert shown["model"] == f"{transfer_102.mean():.3f} ± {transfer_102.std(ddof=0):.3f}"
    assert shown["its networks alone"] == "–", "a table written before the models had trees has no such column"
    assert shown["runs"] == len(transfer_102) == 3
    assert {"trees (inD columns)", "trees (the network's inputs)", "kinematic rule"} <= set(overall.columns)
