"""Pure helpers of the Review page."""

from __future__ import annotations

import numpy as np
import pandas as pd

from intent_core.model.inference import mispredicted_windows, track_predictions
from intent_core.model.windows import WindowSet
from ui.review import filter_queue, first_undecided, road_runs, table_edits


def _table() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "track_id": [1, 2, 3, 4, 5],
            "class": ["car", "car", "pedestrian", "truck_bus", "car"],
            "excluded": ["", "", "pedestrian", "", "stationary"],
            "maneuver": ["left", "straight", "", "right", ""],
            "status": ["auto", "accepted", "auto", "auto", "auto"],
            "needs_review": [0, 1, 0, 0, 0],
            "note": ["", "", "", "", ""],
            "version": [0, 3, 0, 1, 0],
        }
    )


def test_filter_queue_by_status_class_flag_and_model() -> None:
    table = _table()
    everything = {
        "statuses": ["auto", "accepted"],
        "maneuvers": ["left", "straight", "right"],
        "classes": ["car", "truck_bus", "pedestrian"],
    }
    assert filter_queue(table, **everything) == [1, 2, 4]
    assert filter_queue(table, **everything, include_excluded=True) == [1, 2, 3, 4, 5]
    assert filter_queue(table, **{**everything, "statuses": ["auto"]}) == [1, 4]
    assert filter_queue(table, **everything, flagged_only=True) == [2]
    predictions = pd.DataFrame({"trackId": [1, 2, 4], "predicted": ["left", "left", "right"], "confidence": [0.9, 0.5, 0.4]})
    assert filter_queue(table, **everything, predictions=predictions, disagree_only=True) == [2]
    assert filter_queue(table, **everything, predictions=predictions, max_confidence=0.5) == [2, 4]


def test_road_runs_and_table_edits() -> None:
    roads = np.array(["a", "a", "a|b", "unknown", "b", "b"])
    assert road_runs(roads, np.arange(10, 16)) == [("a", 10, 11), ("a|b", 12, 12), ("unknown", 13, 13), ("b", 14, 15)]
    original = _table()
    edited = original.copy()
    edited.loc[1, "maneuver"] = "u_turn"
    edited.loc[3, ["status", "note"]] = ["rejected", "bad track"]
    assert table_edits(original, edited) == [
        {"track_id": 2, "version": 3, "maneuver": "u_turn"},
        {"track_id": 4, "version": 1, "status": "rejected", "note": "bad track"},
    ]


def test_predictions_per_track_and_mispredicted_windows() -> None:
    probabilities = np.array([[0.7, 0.2, 0.1], [0.1, 0.8, 0.1], [0.2, 0.2, 0.6], [0.5, 0.4, 0.1]])
    per_track = track_predictions(probabilities, np.array([1, 1, 2, 2]), np.array([10, 30, 50, 20]))
    assert per_track.to_dict("list") == {"trackId": [1, 2], "predicted": ["left", "right"], "confidence": [0.8, 0.6]}
    zeros = np.zeros(4, dtype=np.int64)
    windows = WindowSet(np.zeros((4, 2, 1), np.float32), np.array([0, 0, 2, 1]), zeros, np.array([1, 1, 2, 2]), np.array([10, 30, 50, 20]),
                        np.array([3.0, 2.2, 2.5, 4.0]), zeros, ("x",))  # fmt: skip
    wrong = mispredicted_windows(windows, probabilities)
    assert wrong[["trackId", "endFrame", "label", "predicted"]].values.tolist() == [
        [1, 30, "straight", "left"],
        [2, 20, "left", "straight"],
    ]
    assert wrong["confidence"].tolist() == [0.8, 0.5]


def test_first_undecided_is_the_first_automatic_or_flagged_track_of_the_queue() -> None:
    table = pd.DataFrame({"track_id": [1, 2, 3, 4], "status": ["accepted", "corrected", "accepted", "auto"], "needs_review": [0, 0, 1, 0]})
    assert first_undecided([1, 2, 3, 4], table) == 2, "flagged: the automatic label changed under a decision"
    assert first_undecided([4, 1], table) == 0
    assert first_undecided([1, 2], table) == 0, "everything decided: from the start"
