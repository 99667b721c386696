"""Models: train, evaluate and compare intention models, and run the paper's ablation."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import streamlit as st

from intent_core.ablation import VARIANT_NAMES
from intent_core.errors import IntentError
from intent_core.experiments import DataSpec, evaluate_model
from intent_core.features import ENCODINGS, FEATURE_SETS
from intent_core.intent_model import read_metrics
from intent_core.jobs import STATE_DONE, STATE_RUNNING, JobBusyError, JobManager
from intent_core.metrics import baselines_of
from intent_core.model_settings import ACTIVATIONS, MONITORS
from intent_core.presets import DEFAULT_PRESET, PRESETS
from intent_core.training import TrainConfig
from intent_core.windows import SPLITS, WindowConfig
from studio import context
from studio.model_views import (
    best_against_base_table,
    confusion_figure,
    earliness_figure,
    history_figure,
    metrics_table,
    paper_layout_tables,
    per_class_table,
)
from studio.navigation import ensure_app_navigation

ensure_app_navigation()
st.title("Models")
ctx = context.sidebar()
manager = JobManager(ctx.workspace)
models_root = ctx.workspace / context.MODELS_SUBDIR
recording_ids = [int(r) for r in ctx.recordings["recordingId"]] if not ctx.recordings.empty else []


def _default_split() -> tuple[list[int], list[int]]:
    """The data folder's splits.json when it has one (the bundled sample does), else last = test."""
    import json

    path = ctx.data_dir / "splits.json"
    if path.is_file():
        try:
            splits = json.loads(path.read_text())
            return [i for i in splits["train"] if i in recording_ids], [i for i in splits["test"] if i in recording_ids]
        except (ValueError, KeyError, TypeError):
            pass
    return recording_ids[:-1], recording_ids[-1:]


def _apply_preset() -> None:
    """Fill the training form with the chosen preset's values (the form's widgets are keyed)."""
    preset = PRESETS[st.session_state.get("train_preset", DEFAULT_PRESET)]
    window, training, architecture = preset.window, preset.training, preset.architecture
    st.session_state.update(
        train_features=window.feature_set, train_epochs=training.epochs, train_layers=int(architecture.get("layers", 3)),
        train_units=int(architecture.get("units", 128)), train_activation=architecture.get("activation", "relu"),
        train_lr=training.learning_rate, train_dropout=float(architecture.get("dropout", 0.0)), train_l2=float(architecture.get("l2", 0.0)),
        train_window_s=round(window.window_s, 2), train_stride_s=round(window.stride_s, 2), train_horizon_s=window.horizon_s,
        train_split=training.split, train_encoding=window.encoding, train_monitor=training.monitor, train_patience=training.patience or 0,
        train_seed=training.seed, train_bidirectional=bool(architecture.get("bidirectional_first", False)),
        train_class_weights=training.class_weights,
    )  # fmt: skip


@st.fragment(run_every=1.0)
def job_panel() -> None:
    """The running or last job: progress, live curves, cancel. Polls the job's status file."""
    jobs = manager.jobs()
    if not jobs:
        return
    job = jobs[0]
    st.subheader(f"Job: {job.name}")
    if job.state == STATE_RUNNING or not job.finished:
        st.progress(min(job.progress, 1.0), text=f"{job.kind} · {job.message or job.state}")
        if st.button("Cancel", key="models_cancel", type="secondary"):
            manager.cancel(job.job_id)
            st.toast("Cancelling: training stops after the current batch.")
    elif job.state == STATE_DONE:
        st.success(f"{job.kind} finished.")
        finished = read_metrics(job.result["model_dir"]) if job.kind == "train" and job.result and job.result.get("model_dir") else None
        if finished and finished.get("test"):
            blocks = {"model (test)": finished["test"], **{f"baseline: {k}": v for k, v in baselines_of(finished).items()}}
            st.dataframe(metrics_table(blocks), width="stretch")
    elif job.error:
        st.error(f"{job.kind} {job.state}: {job.error}")
    else:
        st.warning(f"{job.kind} {job.state}.")
    if job.kind == "train" and job.history:
        st.plotly_chart(history_figure(job.history), key="models_live_curves")
    elif job.kind == "ablate" and job.history:
        st.dataframe(pd.DataFrame(job.history), hide_index=True)


train_tab, evaluate_tab, ablation_tab, saved_tab = st.tabs(["Train", "Evaluate", "Ablation", "Saved models"])

with train_tab:
    if not recording_ids:
        st.info("No recordings in the data folder.")
    else:
        default_train, default_test = _default_split()
        preset_name = st.selectbox(
            "Preset", list(PRESETS), key="train_preset", on_change=_apply_preset,
            format_func=lambda name: f"{name}: {PRESETS[name].summary}",
            help="Fills every field below; change any of them before starting.",
        )  # fmt: skip
        if "train_epochs" not in st.session_state:
            _apply_preset()
        with st.form("train_form"):
            left, right = st.columns(2)
            train_ids = left.multiselect("Training recordings", recording_ids, default=default_train, format_func=lambda i: f"{i:02d}")
            test_ids = right.multiselect("Held-out test recordings", recording_ids, default=default_test, format_func=lambda i: f"{i:02d}")
            name = st.text_input(
                "Model name",
                value="my-model",
                key="train_name",
                help="Letters, digits, '-' and '_'; saved under the workspace's models folder.",
            )
            columns = st.columns(4)
            feature_set = columns[0].selectbox("Feature set", list(FEATURE_SETS), key="train_features")
            epochs = columns[1].number_input("Epochs", 1, 500, key="train_epochs")
            layers = columns[2].number_input("LSTM layers", 1, 8, key="train_layers")
            units = columns[3].number_input("Units", 4, 512, step=4, key="train_units")
            columns = st.columns(4)
            activation = columns[0].selectbox("Activation", ACTIVATIONS, key="train_activation")
            learning_rate = columns[1].number_input("Learning rate", 1e-5, 1.0, format="%.4f", key="train_lr")
            dropout = columns[2].number_input("Dropout", 0.0, 0.9, step=0.05, key="train_dropout")
            l2 = columns[3].number_input("L2", 0.0, 1.0, format="%.5f", key="train_l2")
            columns = st.columns(4)
            window_s = columns[0].number_input("Window (s)", 0.04, 10.0, step=0.04, format="%.2f", key="train_window_s")
            stride_s = columns[1].number_input("Stride (s)", 0.04, 10.0, step=0.04, format="%.2f", key="train_stride_s")
            horizon = columns[2].number_input("Horizon (s)", 0.0, 10.0, step=0.5, key="train_horizon_s")
            split = columns[3].selectbox(
                "Train/val split",
                SPLITS,
                key="train_split",
                help="'track' keeps each track on one side; 'random-window' is the paper's leaky split.",
            )
            columns = st.columns(4)
            encoding = columns[0].selectbox(
                "Encoding",
                ENCODINGS,
                key="train_encoding",
                help="raw: the columns as they are (paper); relative: heading as sin/cos and the motion relative to the window's last frame.",
            )
            monitor = columns[1].selectbox("Early stopping on", MONITORS, key="train_monitor")
            patience = columns[2].number_input("Early stopping patience (0 = off)", 0, 100, key="train_patience")
            seed = columns[3].number_input("Seed", 0, 10_000, key="train_seed")
            columns = st.columns(3)
            bidirectional = columns[0].checkbox("Bidirectional first layer", key="train_bidirectional")
            class_weights = columns[1].checkbox("Class weights instead of undersampling", key="train_class_weights")
            submitted = st.form_submit_button("Start training", type="primary")
        if submitted:
            problems = []
            if not train_ids or not test_ids:
                problems.append("Pick at least one training and one test recording.")
            if set(train_ids) & set(test_ids):
                problems.append(
                    f"Recordings {sorted(set(train_ids) & set(test_ids))} are on both sides: a test recording must be held out."
                )
            if not re.fullmatch(r"[A-Za-z0-9_-]+", name or ""):
                problems.append(f"Model name {name!r} may only hold letters, digits, '-' and '_'.")
            elif (models_root / name).exists():
                problems.append(f"A model named {name!r} exists already in {models_root}: choose another name.")
            for problem in problems:
                st.error(problem)
            if not problems:
                try:
                    window = WindowConfig.from_seconds(
                        float(window_s), float(stride_s), float(horizon), feature_set=feature_set, encoding=encoding
                    )
                    training = TrainConfig(
                        epochs=int(epochs), learning_rate=float(learning_rate), seed=int(seed), split=split, patience=int(patience) or None,
                        monitor=monitor, class_weights=bool(class_weights), balance=not class_weights,
                    )  # fmt: skip
                    spec = {
                        "data_dir": str(ctx.data_dir),
                        "train_ids": sorted(train_ids),
                        "test_ids": sorted(test_ids),
                        "window": window.to_dict(),
                        "training": training.to_dict(),
                        "workspace": str(ctx.workspace),
                        "architecture": {
                            "layers": int(layers),
                            "units": int(units),
                            "activation": activation,
                            "bidirectional_first": bidirectional,
                            "dropout": float(dropout),
                            "l2": float(l2),
                        },
                        "out_dir": str(models_root / name),
                        "preset": preset_name,
                    }
                    manager.start("train", spec, name=name)
                    st.toast(f"Training {name} started.")
                except JobBusyError as error:
                    st.error(str(error))
                except ValueError as error:
                    st.error(f"Invalid setting: {error}.")
    job_panel()

with evaluate_tab:
    models = context.model_dirs()
    if not models:
        st.info("No saved model yet: train one in the Train tab.")
    elif not recording_ids:
        st.info("No recordings in the data folder.")
    else:
        chosen = st.selectbox("Model", [str(m) for m in models], format_func=lambda p: Path(p).name, key="eval_model")
        _, default_test = _default_split()
        eval_ids = st.multiselect(
            "Evaluate on recordings", recording_ids, default=default_test, format_func=lambda i: f"{i:02d}", key="eval_ids"
        )
        if st.button("Evaluate", type="primary", disabled=not eval_ids):
            try:
                with st.spinner("Labelling, cutting windows and predicting…"):
                    model = context.load_model_cached(Path(chosen))
                    st.session_state["eval_result"] = (
                        chosen,
                        tuple(eval_ids),
                        evaluate_model(model, DataSpec(ctx.data_dir, workspace=ctx.workspace), eval_ids),
                    )
            except IntentError as error:
                st.error(str(error))
        result = st.session_state.get("eval_result")
        if result and result[0] == chosen:
            _, ids, metrics = result
            test = metrics["test"]
            st.caption(f"{test['n']} windows from recordings {', '.join(f'{i:02d}' for i in ids)}")
            for note in test.get("notes", []):
                st.warning(note)
            baselines = baselines_of(metrics)
            st.dataframe(metrics_table({"model": test, **{f"baseline: {k}": v for k, v in baselines.items()}}), width="stretch")
            left, right = st.columns(2)
            left.markdown("**Per class**")
            left.dataframe(per_class_table(test), width="stretch")
            right.markdown("**Confusion matrix**")
            right.plotly_chart(confusion_figure(test), key="eval_confusion")
            st.markdown("**Earliness: accuracy by time to the event**")
            st.plotly_chart(
                earliness_figure({"model": test["earliness"], **{k: v["earliness"] for k, v in baselines.items()}}), key="eval_earliness"
            )
            if not baselines:
                st.caption("Baselines need the model's training recordings, which were not found.")

with ablation_tab:
    st.markdown(
        "Run the paper's experiments 1 and 2 on the same data and seeds, or load a results folder made by `python -m intent_core ablate`."
    )
    with st.form("ablation_form"):
        default_train, default_test = _default_split() if recording_ids else ([], [])
        left, right = st.columns(2)
        ab_train = left.multiselect("Training recordings", recording_ids, default=default_train, format_func=lambda i: f"{i:02d}")
        ab_test = right.multiselect("Test recordings", recording_ids, default=default_test, format_func=lambda i: f"{i:02d}")
        columns = st.columns(3)
        ab_epochs = columns[0].number_input("Epochs", 1, 500, 20, key="ablation_epochs")
        ab_seeds = columns[1].number_input("Seeds", 1, 10, 1)
        ab_only = columns[2].multiselect("Variants (empty = all)", VARIANT_NAMES)
        run_ablation = st.form_submit_button("Run ablation")
    if run_ablation:
        if not ab_train or not ab_test or set(ab_train) & set(ab_test):
            st.error("Pick training and test recordings, with no recording on both sides.")
        else:
            out = ctx.workspace / "ablations" / pd.Timestamp.now().strftime("%Y%m%d-%H%M%S")
            try:
                manager.start(
                    "ablate",
                    {
                        "data_dir": str(ctx.data_dir),
                        "train_ids": sorted(ab_train),
                        "test_ids": sorted(ab_test),
                        "epochs": int(ab_epochs),
                        "seeds": int(ab_seeds),
                        "only": ab_only or None,
                        "out_dir": str(out),
                    },
                    name=f"ablation {out.name}",
                )
                st.session_state["ablation_dir"] = str(out)
                st.toast("Ablation started: see its progress in the Train tab.")
            except JobBusyError as error:
                st.error(str(error))
    folders = sorted((p.parent for p in (ctx.workspace / "ablations").glob("*/results.csv")), reverse=True)
    shipped = sorted(p.parent for p in (Path(__file__).resolve().parents[1] / "docs" / "results").glob("*/results.csv"))
    options = [str(p) for p in folders + shipped]
    folder = st.selectbox("Results folder", options, key="ablation_folder_pick") if options else None
    typed = st.text_input("…or a path to a results folder", key="ablation_folder_typed", placeholder="/path/to/results")
    folder = typed or folder
    if folder:
        results_path = Path(folder) / "results.csv"
        if not results_path.is_file():
            st.error(f"{results_path} does not exist (expected a folder written by `python -m intent_core ablate`).")
        else:
            try:
                results = pd.read_csv(results_path)
            except (pd.errors.ParserError, UnicodeDecodeError) as error:
                st.error(f"{results_path} is not a readable results CSV ({error}).")
                results = None
            if results is not None and "variant" in results:
                for experiment, caption in (("1", "Experiment 1: feature sets"), ("2", "Experiment 2: model variants")):
                    ours, published = paper_layout_tables(results, experiment)
                    if ours.empty:
                        continue
                    st.markdown(f"**{caption}**: ours")
                    st.dataframe(ours.style.format("{:.4f}", na_rep="–"), width="stretch")
                    st.markdown("published in the paper (real inD, random window split):")
                    st.dataframe(published.style.format("{:.4f}", na_rep="–"), width="stretch")
                split_rows = results[results["variant"].isin(["base", "random_window_split"])]
                if split_rows["variant"].nunique() == 2:
                    st.markdown("**Validation split: by track (ours) against random windows (the paper's)**")
                    table = split_rows.groupby("variant")[["val_accuracy", "test_accuracy"]].mean()
                    table["gap"] = table["val_accuracy"] - table["test_accuracy"]
                    st.dataframe(table.rename(index={"base": "by track", "random_window_split": "random windows"}), width="stretch")
                    st.caption(
                        "A random window split lets overlapping windows of one track land on both sides, so its validation score flatters the model."
                    )
                versus = best_against_base_table(results)
                if not versus.empty:
                    st.markdown("**The paper's setup against the best preset** (mean over seeds; baselines on each model's windows)")
                    st.dataframe(versus.style.format("{:.4f}", na_rep="–"), width="stretch")
                curves = sorted(Path(folder).glob("runs/*/curves.png")) or sorted(Path(folder).glob("*curves.png"))
                if curves:
                    st.markdown("**Training curves**")
                    picked = st.selectbox(
                        "Run", [str(p) for p in curves], format_func=lambda p: Path(p).parent.name if "runs" in p else Path(p).name
                    )
                    st.image(picked)

with saved_tab:
    rows = []
    for folder in context.model_dirs():
        metrics = read_metrics(folder) or {}
        test = metrics.get("test", {})
        rows.append(
            {
                "model": folder.name,
                "where": "shipped" if "data/models" in str(folder) else "workspace",
                "test accuracy": test.get("accuracy"),
                "test macro-F1": test.get("macro_f1"),
                "epochs": metrics.get("epochs_run"),
                "folder": str(folder),
            }
        )
    if rows:
        st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")
        st.caption("Every model listed here can be chosen on the Playback page.")
    else:
        st.info("No saved model yet.")
