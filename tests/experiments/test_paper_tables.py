"""The paper-layout tables of an ablation, with the baselines, and their Markdown."""

from __future__ import annotations

import pandas as pd
import pytest


def _results() -> pd.DataFrame:
    rows = []
    for variant, experiment, accuracy, trees in (("base", "2", 0.5, 0.7), ("best", "ours", 0.75, 0.72), ("tanh", "2", 0.6, 0.71)):
        for seed, shift in ((0, -0.01), (1, 0.01)):
            rows.append({
                "variant": variant, "experiment": experiment, "seed": seed, "test_accuracy": accuracy + shift, "test_macro_f1": accuracy,
                "test_precision": accuracy, "test_recall": accuracy, "test_loss": 1.0, "trees_accuracy": trees + shift,
                "trees_macro_f1": trees, "kinematic_accuracy": 0.3, "majority_accuracy": 0.35, "epochs": 20,
            })  # fmt: skip
    return pd.DataFrame(rows)


def test_ablation_tables_carry_the_baselines_and_best_against_base() -> None:
    from intent_core.experiments.paper_tables import best_against_base_table, paper_layout_tables, results_markdown

    results = _results()
    ours, published = paper_layout_tables(results, "2")
    assert ours.loc["Trees baseline accuracy", "base model"] == pytest.approx(0.7)
    # The paper gives tanh in words only: a number the table shows as "–", never None (#29).
    assert published["tanh"].isna().all() and published["tanh"].dtype == float
    assert published.loc["Test Accuracy", "base model"] == pytest.approx(0.9151)
    assert ours.loc["Test Accuracy", "tanh"] == pytest.approx(0.6)
    versus = best_against_base_table(results)
    assert list(versus.index) == ["paper preset", "best preset"]
    assert versus.loc["best preset", "test_accuracy"] == pytest.approx(0.75) and versus.loc[
        "paper preset", "trees_accuracy"
    ] == pytest.approx(0.7)
    assert best_against_base_table(results[results["variant"] != "best"]).empty
    markdown = results_markdown(results, epochs=50, seeds=2)
    assert "| Trees baseline accuracy | 0.7000 ± 0.0141 | 0.7100 ± 0.0141 |" in markdown
    assert "| best preset | 0.7500 ± 0.0141 | 0.7500 | 0.7200 ± 0.0141 | 0.3000 | 20.0000 |" in markdown.replace(" ± 0.0000", "")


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
