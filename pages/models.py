"""Models: train, evaluate and compare intention models, and run the paper's ablation.

Each tab is one ``*_ui`` function; the rules (names, splits, settings) are the core's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Final

import pandas as pd
import streamlit as st

from intent_core.engine import ENGINE_RAY, ENGINES, EngineConfig, describe_cluster, format_duration
from intent_core.errors import IntentError
from intent_core.experiments import DataSpec, check_model_name, check_split, default_split, evaluate_model
from intent_core.experiments.locations import DEFAULT_PRESETS as DEFAULT_LOCATION_PRESETS
from intent_core.experiments.locations import SCORE_TITLES, display_table, location_groups
from intent_core.experiments.paper_tables import EXPERIMENTS, SPLIT_NOTE, best_against_base_table, paper_layout_tables, split_table
from intent_core.experiments.runs import LABELS_AUTO, LABELS_STORE
from intent_core.experiments.specs import ABLATION_SPLITS, SPLIT_LOCATION, SPLIT_RECORDINGS, AblationJobSpec, TrainJobSpec
from intent_core.experiments.variants import VARIANT_NAMES
from intent_core.jobs import STATE_DONE, STATE_RUNNING, JobBusyError, JobManager
from intent_core.model.checkpoint import CURVES_FILE, HISTORY_FILE, read_metrics
from intent_core.model.metrics import baselines_of
from intent_core.model.presets import DEFAULT_PRESET, PRESETS
from intent_core.services.models import AblationResults, read_ablation_results, saved_models_table
from intent_core.store import reviewed_decision_counts
from ui import context, state
from ui.model_views import confusion_figure, earliness_figure, history_figure, metrics_table, per_class_table
from ui.navigation import ensure_app_navigation
from ui.settings_form import fill_form, form_filled, settings_form_ui
from ui.state import escape_markdown

TRAIN_PREFIX = "train"


def _recording_label(recording_id: int) -> str:
    return f"{recording_id:02d}"


def _apply_preset() -> None:
    """Fill the training form with the chosen preset's values (the form's widgets are keyed)."""
    state.keep("train_preset")
    fill_form(TRAIN_PREFIX, PRESETS[st.session_state["train_preset"]].settings)


def _source_fields(
    ctx: context.StudioContext, train_ids: list[int], test_ids: list[int], label_source: str = LABELS_STORE
) -> dict[str, object]:
    return {
        "data_dir": str(ctx.data_dir), "train_ids": tuple(sorted(train_ids)), "test_ids": tuple(sorted(test_ids)),
        "workspace": str(ctx.workspace.root), "dataset": ctx.dataset, "label_source": label_source,
    }  # fmt: skip


LABEL_SOURCE_TITLES: Final[dict[str, str]] = {
    LABELS_STORE: "Reviewed first (the label store's decisions, automatic labels for the rest)",
    LABELS_AUTO: "Automatic labels only",
}


WATCHED_JOB: Final[str] = "models_watched_job"


def job_panel_ui(manager: JobManager) -> None:
    """The running or last job: progress, live curves, cancel. Polls the job's status file."""
    jobs = manager.jobs()
    if not jobs:
        return
    job = jobs[0]
    # A job this session saw running has just finished: the whole page reruns once, so the lists
    # it feeds (Results folder, Saved models, the model pickers) show what it made without a reload.
    if job.state == STATE_RUNNING or not job.finished:
        st.session_state[WATCHED_JOB] = job.job_id
    elif st.session_state.get(WATCHED_JOB) == job.job_id:
        del st.session_state[WATCHED_JOB]
        st.rerun(scope="app")
    st.subheader(f"Job: {escape_markdown(job.name)}")
    if job.state == STATE_RUNNING or not job.finished:
        running_s = job.running_for_s()
        running = f" · {format_duration(running_s)} so far" if running_s is not None else ""
        st.progress(min(job.progress, 1.0), text=f"{job.kind} · {job.message or job.state}{running}")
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
        st.error(f"{job.kind} {job.state}: {escape_markdown(job.error)}")
    else:
        st.warning(f"{job.kind} {job.state}.")
    if job.kind == "train" and job.history:
        st.plotly_chart(history_figure(job.history), key="models_live_curves")
    elif job.kind == "ablate" and job.history:
        st.dataframe(pd.DataFrame(job.history), hide_index=True)


def train_form_ui(ctx: context.StudioContext, recording_ids: list[int]) -> TrainJobSpec | None:
    """The training form; the job spec when it is submitted and valid (problems shown), else None.
    No st.form: every field is kept as it changes (``ui.state.keep``), so a visit to another page
    and back finds the form as it was left, not its defaults."""
    default_train, default_test = default_split(ctx.data_dir, recording_ids)
    state.restore("train_preset", DEFAULT_PRESET)
    preset_name = st.selectbox(
        "Preset", list(PRESETS), key="train_preset", on_change=_apply_preset,
        format_func=lambda name: f"{name}: {PRESETS[name].summary}", help="Fills every field below; change any of them before starting.",
    )  # fmt: skip
    if not form_filled(TRAIN_PREFIX):
        _apply_preset()
    for key, default in (("train_ids", default_train), ("test_ids", default_test)):
        # Recordings another data folder had are not offered here: kept, they would be refused.
        state.restore(key, default)
        state.set_kept(key, [rid for rid in st.session_state[key] if rid in recording_ids])
    state.restore("train_name", "my-model")
    state.restore("train_label_source", LABELS_STORE)
    left, right = st.columns(2)
    kept = {"on_change": state.keep, "format_func": _recording_label}
    train_ids = left.multiselect("Training recordings", recording_ids, key="train_ids", args=("train_ids",), **kept)
    test_ids = right.multiselect("Held-out test recordings", recording_ids, key="test_ids", args=("test_ids",), **kept)
    name = st.text_input(
        "Model name",
        key="train_name",
        on_change=state.keep,
        args=("train_name",),
        help="Letters, digits, '-' and '_'; saved under the workspace's models folder.",
    )
    label_source = st.radio(
        "Labels", list(LABEL_SOURCE_TITLES), format_func=LABEL_SOURCE_TITLES.__getitem__, key="train_label_source", horizontal=True,
        on_change=state.keep, args=("train_label_source",),
        help="Training and the test scores use the annotators' decisions where the label store has them; the model records how many.",
    )  # fmt: skip
    try:
        decisions = reviewed_decision_counts(ctx.workspace.store_path, ctx.dataset_name)
        st.caption(
            "The label store holds reviewed decisions on recordings "
            + (", ".join(f"{rid:02d} ({n})" for rid, n in sorted(decisions.items())) or "none yet")
            + ": Review decides them."
        )
    except IntentError as error:
        st.caption(f"⚠ {escape_markdown(error)} Training with the reviewed labels will stop on it; choose the automatic labels.")
    values = settings_form_ui(TRAIN_PREFIX)
    submitted = st.button("Start training", type="primary", key="train_submit")
    if not submitted:
        return None
    try:
        check_split(train_ids, test_ids)
        out_dir = check_model_name(name, ctx.workspace)
        settings = PRESETS[preset_name].settings.with_values(values)
    except IntentError as error:
        st.error(escape_markdown(error))
        return None
    except ValueError as error:
        st.error(f"Invalid setting: {escape_markdown(error)}.")
        return None
    return TrainJobSpec(
        **_source_fields(ctx, train_ids, test_ids, label_source),
        out_dir=str(out_dir),
        settings=settings,
        preset=preset_name,  # type: ignore[arg-type]
    )


def evaluate_ui(ctx: context.StudioContext, recording_ids: list[int]) -> None:
    """Evaluate a saved model on chosen recordings: metrics, per class, confusion, earliness."""
    models = ctx.workspace.model_dirs()
    context.watch_models(ctx.workspace, models)
    if not models:
        st.info("No saved model yet: train one in the Train tab.")
        return
    if not recording_ids:
        st.info("No recordings in the data folder.")
        return
    chosen = st.selectbox("Model", [str(m) for m in models], format_func=lambda p: Path(p).name, key="eval_model")
    _, default_test = default_split(ctx.data_dir, recording_ids)
    eval_ids = st.multiselect("Evaluate on recordings", recording_ids, default=default_test, format_func=_recording_label, key="eval_ids")
    if st.button("Evaluate", type="primary", disabled=not eval_ids):
        try:
            with st.spinner("Labelling, cutting windows and predicting…"):
                model = context.load_model_cached(Path(chosen))
                spec = DataSpec(ctx.data_dir, workspace=ctx.workspace, dataset=ctx.dataset)
                st.session_state[state.EVALUATION] = (chosen, tuple(eval_ids), evaluate_model(model, spec, eval_ids, folder=Path(chosen)))
        except IntentError as error:
            st.error(escape_markdown(error))
    result = st.session_state.get(state.EVALUATION)
    if not result or result[0] != chosen:
        return
    _, ids, metrics = result
    test = metrics["test"]
    st.caption(f"{test['n']} windows from recordings {', '.join(map(_recording_label, ids))}")
    for note in test.get("notes", []):
        st.warning(escape_markdown(note))
    baselines = baselines_of(metrics)
    st.dataframe(metrics_table({"model": test, **{f"baseline: {k}": v for k, v in baselines.items()}}), width="stretch")
    left, right = st.columns(2)
    left.markdown("**Per class**")
    left.dataframe(per_class_table(test), width="stretch")
    right.markdown("**Confusion matrix**")
    right.plotly_chart(confusion_figure(test), key="eval_confusion")
    st.markdown("**Earliness: accuracy by time to the event**")
    curves = {"model": test["earliness"], **{k: v["earliness"] for k, v in baselines.items()}}
    st.plotly_chart(earliness_figure(curves), key="eval_earliness")
    if not baselines:
        st.caption("Baselines need the model's training recordings, which were not found.")


def engine_ui() -> EngineConfig:
    """Where the ablation runs: here, or on Ray (a local instance or a cluster's address), with the
    cluster's resources on request."""
    left, middle, right = st.columns([1, 2, 1])
    name = left.radio(
        "Engine", ENGINES, horizontal=True, key="ablation_engine",
        help="local: processes on this machine. ray: one Ray task per run, on a local Ray instance or the cluster below.",
    )  # fmt: skip
    address = middle.text_input(
        "Ray address", key="ablation_address", placeholder="empty: a local Ray instance · HOST:6379 · ray://HOST:10001 · auto",
        disabled=name != ENGINE_RAY,
    ).strip() or None  # fmt: skip
    ship = right.checkbox(
        "Ship the data", key="ablation_ship_data", disabled=name != ENGINE_RAY,
        help="Send the recordings through Ray's object store, for nodes that do not see this data folder at the same path.",
    )  # fmt: skip
    if name != ENGINE_RAY:
        return EngineConfig()
    if st.button("Check the cluster", key="ablation_cluster_check", help="Connect and show the nodes, CPUs, GPUs and memory"):
        try:
            st.session_state["ablation_cluster"] = {**describe_cluster(address), "asked": address}
        except IntentError as error:
            st.session_state["ablation_cluster"] = {"error": str(error), "asked": address}
    cluster = st.session_state.get("ablation_cluster")
    if cluster and cluster.get("asked") != address:
        cluster = None  # asked of another address: not this one's answer
    if cluster and "error" in cluster:
        st.error(escape_markdown(cluster["error"]))
    elif cluster:
        columns = st.columns(4)
        for column, (label, key) in zip(
            columns, (("Nodes", "nodes"), ("CPUs", "cpus"), ("GPUs", "gpus"), ("Memory (GiB)", "memory_gib")), strict=True
        ):
            column.metric(label, f"{cluster[key]:g}")
        st.caption(f"Ray at {cluster['address']}: one run per CPU at a time.")
    return EngineConfig(ENGINE_RAY, address, bool(ship))


def ablation_form_ui(ctx: context.StudioContext, recording_ids: list[int]) -> AblationJobSpec | None:
    """The ablation form; the job spec when it is submitted and valid, else None."""
    split = st.radio(
        "Split", ABLATION_SPLITS, horizontal=True, key="ablation_split",
        format_func=lambda name: "the paper's variants on these recordings" if name == SPLIT_RECORDINGS else "leave one location out",
        help="Leave one location out trains each preset on every location but one and tests it on that one, each location in turn "
        "(the recordings below, training and test together): how well a model does at a junction it never saw.",
    )  # fmt: skip
    by_location = split == SPLIT_LOCATION
    engine = EngineConfig("local") if by_location else engine_ui()
    with st.form("ablation_form"):
        default_train, default_test = default_split(ctx.data_dir, recording_ids) if recording_ids else ([], [])
        left, right = st.columns(2)
        train_ids = left.multiselect("Training recordings", recording_ids, default=default_train, format_func=_recording_label)
        test_ids = right.multiselect("Test recordings", recording_ids, default=default_test, format_func=_recording_label)
        columns = st.columns(3)
        epochs = columns[0].number_input("Epochs", 1, 500, 20, key="ablation_epochs")
        seeds = columns[1].number_input("Seeds", 1, 10, 3 if by_location else 1, key=f"ablation_seeds_{split}")
        if by_location:
            only = columns[2].multiselect("Presets", list(PRESETS), default=list(DEFAULT_LOCATION_PRESETS), key="ablation_presets")
        else:
            only = columns[2].multiselect("Variants (empty = all)", VARIANT_NAMES, key="ablation_only")
        submitted = st.form_submit_button("Run ablation", key="ablation_submit")
    if not submitted:
        return None
    try:
        if by_location:
            location_groups(DataSpec(ctx.data_dir, workspace=ctx.workspace, dataset=ctx.dataset), [*train_ids, *test_ids])
            if not only:
                raise IntentError("Pick at least one preset to compare.")
        else:
            check_split(train_ids, test_ids)
    except IntentError as error:
        st.error(escape_markdown(error))
        return None
    out_dir = ctx.workspace.new_ablation_dir()
    return AblationJobSpec(
        **_source_fields(ctx, train_ids, test_ids), out_dir=str(out_dir), epochs=int(epochs), seeds=int(seeds),  # type: ignore[arg-type]
        only=None if by_location else tuple(only) or None, engine=engine.name, address=engine.address, ship_data=engine.ship_data,
        split=split, presets=tuple(only) if by_location else None,
    )  # fmt: skip


def _failed_runs_warning(results: AblationResults) -> None:
    if len(results.failed) == 0:
        return
    if results.split == "location":
        named = [
            f"location {row.held_out} {row.preset} seed {row.seed}: {escape_markdown(row.error)}" for row in results.failed.itertuples()
        ]
    else:
        named = [f"{row.variant} seed {row.seed}: {escape_markdown(row.error)}" for row in results.failed.itertuples()]
    st.warning(f"{len(results.failed)} run(s) failed and are left out of the tables: " + "; ".join(named))


def location_results_ui(results: AblationResults) -> None:
    """A leave-one-location-out folder: per held-out location and preset, the network and the
    baselines on the same windows, as mean ± sd over seeds."""
    _failed_runs_warning(results)
    if results.finished.empty:
        st.info("No finished run yet.")
        return
    for score, title in SCORE_TITLES.items():
        st.markdown(f"**Leave one location out: {title}** (mean ± sd over seeds; baselines fitted on each run's training windows)")
        st.dataframe(display_table(results.finished, score), hide_index=True, width="stretch")


def results_ui(ctx: context.StudioContext) -> None:
    """An ablation results folder: the paper's tables with its numbers, the split comparison,
    best against base and the training curves."""
    options = [str(p) for p in ctx.workspace.ablation_dirs()]
    folder = st.selectbox("Results folder", options, key="ablation_folder_pick") if options else None
    typed = st.text_input("…or a path to a results folder", key="ablation_folder_typed", placeholder="/path/to/results")
    folder = typed or folder
    if not folder:
        return
    try:
        loaded = read_ablation_results(folder)
    except IntentError as error:
        st.error(escape_markdown(error))
        return
    if loaded.split == "location":
        location_results_ui(loaded)
        return
    _failed_runs_warning(loaded)
    results = loaded.finished
    for experiment, caption, _ in EXPERIMENTS:
        ours, published = paper_layout_tables(results, experiment)
        if ours.empty:
            continue
        st.markdown(f"**{caption}**: ours")
        st.dataframe(ours.style.format("{:.4f}", na_rep="–"), width="stretch")
        st.markdown("published in the paper (real inD, random window split):")
        st.dataframe(published.style.format("{:.4f}", na_rep="–"), width="stretch")
    split = split_table(results)
    if not split.empty:
        st.markdown("**Validation split: by track (ours) against random windows (the paper's)**")
        st.dataframe(split.style.format("{:.4f}", na_rep="–"), width="stretch")
        st.caption(SPLIT_NOTE)
    versus = best_against_base_table(results)
    if not versus.empty:
        st.markdown("**The paper's setup against the best preset** (mean over seeds; baselines on each model's windows)")
        st.dataframe(versus.style.format("{:.4f}", na_rep="–"), width="stretch")
    training_curves_ui(Path(folder))


def training_curves_ui(folder: Path) -> None:
    """One run's loss and accuracy per epoch, drawn from its history (zoom, hover, whole epochs);
    a folder written before runs kept their history shows its pictures."""
    histories = sorted(folder.glob(f"runs/*/{HISTORY_FILE}"))
    curves = histories or sorted(folder.glob(f"runs/*/{CURVES_FILE}")) or sorted(folder.glob(f"*{CURVES_FILE}"))
    if not curves:
        return
    st.markdown("**Training curves**")
    picked = Path(
        st.selectbox(
            "Run", [str(p) for p in curves], format_func=lambda p: Path(p).parent.name if "runs" in p else Path(p).name, key="ablation_run"
        )
    )
    if picked.name != HISTORY_FILE:
        st.image(str(picked))
        return
    try:
        history = json.loads(picked.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        st.warning(
            f"{escape_markdown(picked)} cannot be read ({escape_markdown(error)}): expected the run's epochs as JSON, written by `ablate`."
        )
        return
    st.plotly_chart(history_figure(history), key="ablation_curves")


def saved_models_ui(ctx: context.StudioContext) -> None:
    """Every model Playback can use, with its test scores."""
    table = saved_models_table(ctx.workspace)
    if table.empty:
        st.info("No saved model yet.")
        return
    st.dataframe(table, hide_index=True, width="stretch")
    st.caption("Every model listed here can be chosen on the Playback page.")


def start_job(manager: JobManager, spec: TrainJobSpec | AblationJobSpec, name: str, started: str) -> None:
    """Start a background job and say so; a busy worker or a bad setting is one message."""
    try:
        manager.start(spec.kind, spec, name=name)
        st.toast(started)
    except (JobBusyError, ValueError) as error:
        st.error(escape_markdown(error))


ensure_app_navigation()
st.title("Models")
ctx = context.sidebar()
manager = JobManager(ctx.workspace)
recording_ids = [int(r) for r in ctx.recordings["recordingId"]] if not ctx.recordings.empty else []
job_fragment = st.fragment(run_every=1.0)(job_panel_ui)

# The running or last job above the tabs: an ablation's progress shows whichever tab is open.
job_fragment(manager)
train_tab, evaluate_tab, ablation_tab, saved_tab = st.tabs(["Train", "Evaluate", "Ablation", "Saved models"])
with train_tab:
    if not recording_ids:
        st.info("No recordings in the data folder.")
    else:
        train_spec = train_form_ui(ctx, recording_ids)
        if train_spec is not None:
            start_job(manager, train_spec, Path(train_spec.out_dir).name, f"Training {Path(train_spec.out_dir).name} started.")
with evaluate_tab:
    evaluate_ui(ctx, recording_ids)
with ablation_tab:
    st.markdown(
        "Run the paper's experiments 1 and 2 on the same data and seeds, or load a results folder made by `python -m intent_core ablate`."
    )
    ablation_spec = ablation_form_ui(ctx, recording_ids)
    if ablation_spec is not None:
        start_job(
            manager, ablation_spec, f"ablation {Path(ablation_spec.out_dir).name}", "Ablation started: its progress shows above the tabs."
        )
    results_ui(ctx)
with saved_tab:
    saved_models_ui(ctx)
