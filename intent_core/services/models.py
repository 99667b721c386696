"""What a workspace holds of models and experiments: the saved models and the ablation results."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pandas as pd

from intent_core.errors import IntentError
from intent_core.workspace import Workspace, is_shipped_model

SAVED_MODEL_COLUMNS: tuple[str, ...] = ("model", "where", "test accuracy", "test macro-F1", "epochs", "folder")


def saved_models_table(workspace: Workspace) -> pd.DataFrame:
    """Every model Playback can use (the shipped ones and the workspace's), one row each with
    :data:`SAVED_MODEL_COLUMNS`; a model without metrics or history has blanks there, never None."""
    from intent_core.model.checkpoint import epochs_trained, read_metrics

    rows = []
    for folder in workspace.model_dirs():
        metrics = read_metrics(folder) or {}
        test = metrics.get("test", {})
        rows.append(
            {
                "model": folder.name, "where": "shipped" if is_shipped_model(folder) else "workspace", "test accuracy": test.get("accuracy"),
                "test macro-F1": test.get("macro_f1"), "epochs": epochs_trained(folder, metrics), "folder": str(folder),
            }
        )  # fmt: skip
    return pd.DataFrame(rows, columns=list(SAVED_MODEL_COLUMNS)).astype({"epochs": "Int64"})


@dataclass(frozen=True)
class AblationResults:
    """One results folder of ``ablate``: its finished runs and the ones that failed."""

    folder: Path
    split: Literal["location", "recordings"]
    """``location``: leave one location out (``ablate --split location``); ``recordings``: the
    paper's variants on a recording split."""
    finished: pd.DataFrame
    failed: pd.DataFrame


def read_ablation_results(folder: Path | str) -> AblationResults:
    """The results in ``folder``, either kind; an IntentError naming the file and what was expected
    when it is not a results folder of ``ablate`` or its CSV cannot be read."""
    from intent_core.experiments.ablation import RESULTS_CSV, failed_runs
    from intent_core.experiments.locations import read_location_results

    folder = Path(folder)
    by_location = read_location_results(folder)
    if by_location is not None:
        failed = failed_runs(by_location)
        return AblationResults(folder, "location", by_location.drop(index=failed.index), failed)
    results_path = folder / RESULTS_CSV
    if not results_path.is_file():
        raise IntentError(f"{results_path} does not exist (expected a folder written by `python -m intent_core ablate`).")
    try:
        results = pd.read_csv(results_path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as error:
        raise IntentError(f"{results_path} is not a readable results CSV ({error}).") from None
    if "variant" not in results:
        raise IntentError(f"{results_path} has no variant column (expected a results CSV written by `python -m intent_core ablate`).")
    failed = failed_runs(results)
    return AblationResults(folder, "recordings", results.drop(index=failed.index), failed)
