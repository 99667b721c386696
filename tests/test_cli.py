"""The README's command-line promises that no other test checks, run in-process through ``main``.

Each result is checked against files read with pandas or safetensors directly, not through the
code under test.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from safetensors.numpy import load_file

from intent_core.cli import main
from intent_core.constants import MANEUVER_LEFT, MANEUVER_RIGHT, MANEUVER_STRAIGHT
from intent_core.errors import IntentError
from tests.fakes.tiny_model import TINY_MODEL


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_sample_writes_one_short_recording_in_the_ind_format_that_validates(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sample"
    status, stdout, _ = _run(
        capsys, "sample", "--out", str(out), "--duration-s", "8", "--locations", "102", "--recordings-per-location", "1"
    )
    assert status == 0 and f"sample written to {out}" in stdout
    keys = sorted({path.name[:2] for path in out.glob("*_tracks.csv")})
    assert len(keys) == 1
    key = keys[0]
    for part in ("background.png", "recordingMeta.csv", "tracks.csv", "tracksMeta.csv"):
        assert (out / f"{key}_{part}").is_file(), part
    meta = pd.read_csv(out / f"{key}_recordingMeta.csv").iloc[0]
    tracks = pd.read_csv(out / f"{key}_tracks.csv")
    assert meta["locationId"] == 102 and meta["frameRate"] == 25 and meta["duration"] == pytest.approx(8.0)
    assert tracks["frame"].min() >= 0 and tracks["frame"].max() == 8 * 25 - 1
    assert set(tracks["trackId"]) == set(pd.read_csv(out / f"{key}_tracksMeta.csv")["trackId"])

    status, stdout, _ = _run(capsys, "validate", str(out), "--no-cache")
    assert status == 0 and stdout.splitlines()[-1] == f"all 1 recordings in {out} are valid (inD format, detected)"

    status, _, stderr = _run(capsys, "sample", "--out", str(tmp_path / "other"), "--locations", "999")
    assert status == 1 and stderr == "error: Unknown sample location 999 (known: 101, 102, 103, 104, 105, 106, 107, 108, 109, 110).\n"
    assert not (tmp_path / "other").exists()


def test_export_all_writes_every_recording_of_the_folder(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "all.csv"
    store = tmp_path / "labels.sqlite"
    status, stdout, _ = _run(capsys, "export", "--data", str(small_dataset_dir), "--all", "--out", str(out), "--store", str(store))
    assert status == 0
    labels = pd.read_csv(out, keep_default_na=False)
    per_recording = labels.groupby("recordingId")["trackId"].apply(sorted).to_dict()
    expected = {int(key): sorted(pd.read_csv(small_dataset_dir / f"{key}_tracksMeta.csv")["trackId"]) for key in ("07", "08")}
    assert per_recording == expected
    assert f"exported {len(labels)} tracks of 2 recording(s), 0 with a human decision" in stdout


def test_a_review_round_from_the_command_line_create_agreement_and_the_per_decision_export(
    small_dataset_dir: Path, tmp_path: Path, capsys
) -> None:
    from sklearn.metrics import cohen_kappa_score

    from intent_core.rounds import ReviewRounds
    from intent_core.store import LabelStore

    store_path = tmp_path / "labels.sqlite"
    args = ("--data", str(small_dataset_dir), "--store", str(store_path))
    status, stdout, stderr = _run(
        capsys, "round", "create", "r1", *args, "--recordings", "7,8", "--annotators", "ana,bo", "--tracks", "8", "--double-share", "0.5"
    )
    assert status == 0, stderr
    assert "created round 'r1': 8 tracks of 2 recording(s), 4 reviewed twice, annotators ana, bo" in stdout
    status, _, stderr = _run(capsys, "round", "create", "r1", *args, "--recordings", "7", "--annotators", "ana,bo")
    assert (
        status == 1
        and stderr.strip() == f"error: A review round named 'r1' is already in the label store {store_path}: choose another name."
    )
    rounds = ReviewRounds(LabelStore(store_path))
    tracks = rounds.tracks("r1")
    ana, bo = [], []
    for index, row in enumerate(tracks[tracks["double"]].itertuples(index=False)):
        for person, maneuver in (("ana", ["left", "right"][index % 2]), ("bo", "left")):
            rounds.decide("r1", int(row.recording_id), int(row.track_id), person, maneuver=maneuver)
        ana.append(["left", "right"][index % 2])
        bo.append("left")
    status, stdout, _ = _run(capsys, "agreement", "--round", "r1", "--store", str(store_path), "--json")
    report = json.loads(stdout)
    assert status == 0 and report["double_decided"] == 4 and report["disagreements"] == 2
    assert report["pairs"][0]["kappa"] == pytest.approx(cohen_kappa_score(ana, bo))
    assert report["pairs"][0]["percent_agreement"] == pytest.approx(50.0)
    status, stdout, _ = _run(capsys, "agreement", "--round", "r1", "--store", str(store_path))
    assert status == 0 and "ana vs bo" in stdout and "2 disagreement(s)" in stdout
    out, decisions = tmp_path / "labels.csv", tmp_path / "decisions.csv"
    status, stdout, stderr = _run(capsys, "export", *args, "--all", "--out", str(out), "--decisions-out", str(decisions))
    assert status == 0, stderr
    table = pd.read_csv(decisions, keep_default_na=False)
    assert len(table) == 8 and set(table["annotator"]) == {"ana", "bo"} and set(table["round"]) == {"r1"}
    assert "wrote 8 review-round decision(s)" in stdout
    status, _, stderr = _run(capsys, "agreement", "--round", "nope", "--store", str(store_path))
    assert status == 1 and stderr.strip() == f"error: There is no review round named 'nope' in the label store {store_path} for ind."


def test_an_unknown_recording_is_one_sentence_naming_the_ones_there(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    status, stdout, stderr = _run(capsys, "label", "--data", str(small_dataset_dir), "--recording", "99", "--out", str(tmp_path / "l.csv"))
    assert status == 1 and stdout == ""
    assert stderr.count("\n") == 1 and "99" in stderr and "07" in stderr and "08" in stderr
    assert "unexpected" not in stderr and "Traceback" not in stderr
    assert not (tmp_path / "l.csv").exists()


def _labels_csv(capsys, data: Path, recording: int, out: Path) -> pd.DataFrame:
    status, _, stderr = _run(capsys, "label", "--data", str(data), "--recording", str(recording), "--out", str(out))
    assert status == 0, stderr
    return pd.read_csv(out, keep_default_na=False, dtype={"note": str})


def test_train_from_corrected_labels_uses_them_for_the_test_scores(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    """The loop the app exists for: correct labels, export them, train on them."""
    train_csv, test_csv = tmp_path / "07.csv", tmp_path / "08.csv"
    _labels_csv(capsys, small_dataset_dir, 7, train_csv)
    corrected = _labels_csv(capsys, small_dataset_dir, 8, test_csv)
    kept = corrected["maneuver"].isin([MANEUVER_STRAIGHT, MANEUVER_LEFT, MANEUVER_RIGHT]) & (corrected["excluded"] == "")
    assert (corrected.loc[kept, "maneuver"] != MANEUVER_RIGHT).any(), "the automatic labels are not all right turns"
    corrected.loc[kept, "maneuver"] = MANEUVER_RIGHT
    corrected.loc[kept, ["status", "annotator", "updatedAt"]] = ["corrected", "ana", "2026-12-15T12:00:00+00:00"]
    corrected.to_csv(test_csv, index=False)

    out = tmp_path / "model"
    argv = ["train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(out), *TINY_MODEL]
    status, _, stderr = _run(capsys, *argv, "--labels", str(train_csv), "--labels", str(test_csv))
    assert status == 0, stderr
    confusion = np.array(json.loads((out / "metrics.json").read_text())["test"]["confusion"])
    right = [MANEUVER_STRAIGHT, MANEUVER_LEFT, MANEUVER_RIGHT].index(MANEUVER_RIGHT)
    assert confusion.sum() > 0 and confusion.sum() == confusion[right].sum(), "every test window carries the corrected label"
    sources = json.loads((out / "config.json").read_text())["data"]["label_source"]
    assert sources == [{"path": str(p), "sha256": hashlib.sha256(p.read_bytes()).hexdigest()} for p in (train_csv, test_csv)]


def _kernel_square_sum(model_dir: Path) -> float:
    weights = load_file(str(model_dir / "weights.safetensors"))
    return float(sum(np.square(value).sum() for name, value in weights.items() if "weight" in name and "norms" not in name))


def test_l2_shrinks_the_kernels_against_the_same_run_without_it(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    base = [
        "train",
        "--data",
        str(small_dataset_dir),
        "--train",
        "7",
        "--test",
        "8",
        *TINY_MODEL,
        "--epochs",
        "20",
        "--lr",
        "0.03",
        "--seed",
        "3",
    ]
    status, _, stderr = _run(capsys, *base, "--out", str(tmp_path / "plain"))
    assert status == 0, stderr
    status, _, stderr = _run(capsys, *base, "--out", str(tmp_path / "l2"), "--l2", "0.5")
    assert status == 0, stderr
    assert json.loads((tmp_path / "l2" / "config.json").read_text())["architecture"]["l2"] == 0.5
    assert _kernel_square_sum(tmp_path / "l2") < 0.5 * _kernel_square_sum(tmp_path / "plain")
    status, _, stderr = _run(capsys, *base, "--out", str(tmp_path / "bad"), "--l2", "-1")
    assert status == 1 and "l2" in stderr and "-1" in stderr and "unexpected" not in stderr


def test_ablate_with_two_seeds_runs_each_and_reports_mean_and_std(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "ablation"
    argv = ["ablate", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(out)]
    status, _, stderr = _run(capsys, *argv, "--only", "base", "--seeds", "2", "--epochs", "1", "--jobs", "1")
    assert status == 0, stderr
    results = pd.read_csv(out / "results.csv")
    assert results[["variant", "seed"]].values.tolist() == [["base", 0], ["base", 1]]
    runs = [json.loads((out / "runs" / f"base_s{seed}" / "metrics.json").read_text()) for seed in (0, 1)]
    accuracies = [run["test"]["accuracy"] for run in runs]
    assert results["test_accuracy"].tolist() == pytest.approx(accuracies)
    # Every column of a results row is its run's own number.
    for column, (block, key) in {
        "test_recall": ("test", "recall"), "test_loss": ("test", "loss"), "val_accuracy": ("val", "accuracy"),
        "val_macro_f1": ("val", "macro_f1"), "train_accuracy": ("train", "accuracy"), "test_windows": ("test", "n"),
    }.items():  # fmt: skip
        assert results[column].tolist() == pytest.approx([run[block][key] for run in runs]), column
    assert results["epochs"].tolist() == [run["epochs_run"] for run in runs] == [1, 1]
    configs = [json.loads((out / "runs" / f"base_s{seed}" / "config.json").read_text()) for seed in (0, 1)]
    assert [config["training"]["seed"] for config in configs] == [0, 1]
    mean, std = np.mean(accuracies), np.std(accuracies, ddof=1)
    assert f"{mean:.4f} ± {std:.4f}" in (out / "results.md").read_text()
    assert json.loads((out / "ablation.json").read_text())["seeds"] == 2

    # The folder holds results now: refused, unless forced (then its runs are replaced).
    status, _, stderr = _run(capsys, *argv, "--only", "base", "--epochs", "1", "--jobs", "1")
    assert status == 1 and stderr == (
        f"error: {out} is not empty: choose a new folder for the ablation results, or pass --force to replace it.\n"
    )
    status, _, stderr = _run(capsys, *argv, "--only", "base", "--epochs", "1", "--jobs", "1", "--force")
    assert status == 0, stderr
    assert pd.read_csv(out / "results.csv")["seed"].tolist() == [0]


def test_a_crash_is_one_line_unless_intent_debug_asks_for_the_traceback(monkeypatch, capsys, tmp_path: Path) -> None:
    import intent_core.cli as cli

    def crash(args) -> int:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(cli, "_cmd_validate", crash)
    monkeypatch.delenv("INTENT_DEBUG", raising=False)
    status, _, stderr = _run(capsys, "validate", str(tmp_path))
    assert status == 1 and stderr == "error: unexpected RuntimeError: disk on fire (set INTENT_DEBUG=1 to see the traceback)\n"
    monkeypatch.setenv("INTENT_DEBUG", "1")
    with pytest.raises(RuntimeError, match="disk on fire"):
        main(["validate", str(tmp_path)])


def test_a_switch_flags_help_says_what_the_flag_does(capsys) -> None:
    """--no-balance turns undersampling off, --bidirectional turns the layer on: their help leads
    with that, then says what the setting is (#29)."""
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--no-balance switch off: undersample the majority class of the training windows" in text
    assert "--bidirectional switch on: bidirectional first layer" in text


def test_a_per_cent_sign_in_a_presets_summary_is_shown_as_written(capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    """argparse formats help with %: the transfer preset's "30% of each training target" made
    `train --help` fail with a TypeError."""
    from dataclasses import replace as replaced

    from intent_core.model.presets import PRESETS

    monkeypatch.setitem(PRESETS, "odd", replaced(PRESETS["paper"], name="odd", summary="50% of something, 100%% sure"))
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "odd: 50% of something, 100%% sure" in text


def test_an_output_name_too_long_or_a_folder_for_a_file_is_refused_before_any_work(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    """#32: a 242-255 byte model name failed after the whole training (the staging name passed
    255 bytes); a folder given as --out of a CSV printed "unexpected IsADirectoryError"."""
    import time

    started = time.perf_counter()
    long_name = "m" * 230
    argv = ["train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", *TINY_MODEL, "--labels", "auto"]
    status, _, stderr = _run(capsys, *argv, "--out", str(tmp_path / long_name))
    assert status == 1 and "is 230 bytes long: at most 200 bytes" in stderr and "unexpected" not in stderr
    assert not (tmp_path / long_name).exists()
    assert time.perf_counter() - started < 5, "refused before the recordings were even read"
    status, _, stderr = _run(capsys, "label", "--data", str(small_dataset_dir), "--recording", "7", "--out", str(tmp_path))
    assert status == 1 and stderr.strip() == f"error: {tmp_path} is a folder: expected the path of the labels CSV file to write."
    out = tmp_path / "l.csv"
    status, _, stderr = _run(
        capsys, "label", "--data", str(small_dataset_dir), "--recording", "7", "--out", str(out), "--frames-out", str(tmp_path)
    )
    assert status == 1 and "is a folder: expected the path of the per-frame CSV file" in stderr and not out.exists()
    status, _, stderr = _run(capsys, "export", "--data", str(small_dataset_dir), "--recording", "7", "--out", str(tmp_path / ("e" * 201)))
    assert status == 1 and "is 201 bytes long" in stderr


def test_a_model_name_too_long_is_refused_with_the_limit(tmp_path: Path) -> None:
    from intent_core.experiments import check_model_name
    from intent_core.workspace import Workspace

    with pytest.raises(IntentError, match="is 256 bytes long: at most 200 bytes"):
        check_model_name("n" * 256, Workspace(tmp_path))
    assert check_model_name("n" * 200, Workspace(tmp_path)) == Workspace(tmp_path).model_dir("n" * 200)


def test_two_datasets_of_one_workspace_keep_their_own_labels_in_one_store(
    sample_dir: Path, round_dir: Path, tmp_path: Path, capsys
) -> None:
    """inD's and rounD's recordings share numbers (both have an 01): one store holds both, each under its dataset."""
    from intent_core.store import LabelStore

    workspace = tmp_path / "ws"
    for data in (sample_dir, round_dir):
        out = tmp_path / f"{data.name}.csv"
        status, _, stderr = _run(
            capsys, "export", "--data", str(data), "--recording", "01", "--out", str(out), "--workspace", str(workspace)
        )
        assert status == 0, stderr
    store_path = workspace / "labels.sqlite"
    assert LabelStore(store_path).datasets() == ["ind", "round"]
    ind, rounds = LabelStore(store_path, "ind").labels(), LabelStore(store_path, "round").labels()
    assert set(ind["recordingId"]) == set(rounds["recordingId"]) == {1}
    assert sorted(ind["trackId"]) == sorted(pd.read_csv(sample_dir / "01_tracksMeta.csv")["trackId"])
    assert sorted(rounds["trackId"]) == sorted(pd.read_csv(round_dir / "01_tracksMeta.csv")["trackId"])
    assert set(rounds["class"]) != set(ind["class"]), "rounD's own class names: its rows, not inD's"
    status, _, stderr = _run(capsys, "round", "list", "--workspace", str(workspace))
    assert status == 1 and "holds the labels of 2 datasets (ind, round): name the one to use (--dataset" in stderr
    status, stdout, _ = _run(capsys, "round", "list", "--workspace", str(workspace), "--dataset", "round")
    assert status == 0 and "no review rounds" in stdout


def test_binned_inputs_train_save_and_evaluate_from_the_command_line(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    """#28: `--input-bins` needs `--normalisation quantile` (one sentence before any work); with it the
    saved model holds the bins in both its normalisation and its architecture, and evaluates."""
    from intent_core.model.checkpoint import IntentModel

    argv = ["train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", *TINY_MODEL, "--input-bins", "4"]
    assert main([*argv, "--out", str(tmp_path / "refused")]) == 1
    err = capsys.readouterr().err
    assert "Invalid training setting: input_bins needs the quantile normalisation (--normalisation quantile), got standard." in err
    assert "Traceback" not in err and not (tmp_path / "refused").exists()
    assert main([*argv, "--normalisation", "quantile", "--out", str(tmp_path / "binned")]) == 0
    model = IntentModel.load(tmp_path / "binned")
    assert model.standardiser.bins == 4 and model.architecture.input_bins == 4
    assert model.architecture.input_size == 5 * (1 + 4) and model.network.layers[0].weight_ih.shape[1] == 25
    capsys.readouterr()
    assert main(["evaluate", "--model", str(tmp_path / "binned"), "--data", str(small_dataset_dir), "--test", "8", "--no-write"]) == 0
    assert "accuracy" in capsys.readouterr().out


def test_sample_turn_move_share_moves_only_turning_tracks_and_refuses_a_share_past_1(tmp_path: Path, capsys) -> None:
    """#28: the same recording with no turning driver moving over: the same tracks and frames, only
    turning vehicles' positions differ; a share outside 0 to 1 is refused in one sentence."""
    common = ("--duration-s", "40", "--locations", "101", "--recordings-per-location", "1")
    assert _run(capsys, "sample", "--out", str(tmp_path / "usual"), *common)[0] == 0
    assert _run(capsys, "sample", "--out", str(tmp_path / "flat"), *common, "--turn-move-share", "0")[0] == 0
    usual, flat = (pd.read_csv(tmp_path / name / "01_tracks.csv") for name in ("usual", "flat"))
    truth = pd.read_csv(tmp_path / "usual" / "01_truth.csv", keep_default_na=False).set_index("trackId")
    assert usual[["trackId", "frame"]].equals(flat[["trackId", "frame"]])
    moved = (np.hypot(usual["xCenter"] - flat["xCenter"], usual["yCenter"] - flat["yCenter"]) > 0.05).groupby(usual["trackId"]).any()
    maneuver = truth.loc[moved.index, "maneuver"]
    assert moved[maneuver.isin(["left", "right"])].any()
    assert not moved[~maneuver.isin(["left", "right"])].any()

    with pytest.raises(SystemExit):
        main(["sample", "--out", str(tmp_path / "bad"), "--turn-move-share", "1.5"])
    assert "expected a share from 0 to 1, found '1.5'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
