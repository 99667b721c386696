"""The Models page figures: epoch ticks."""

from __future__ import annotations


def test_epoch_ticks_are_whole_numbers() -> None:
    from ui.model_views import epoch_tick_step, history_figure

    assert [epoch_tick_step(n) for n in (1, 5, 10, 11, 50)] == [1, 1, 1, 2, 5]
    figure = history_figure([{"epoch": 1, "train_loss": 1.0}, {"epoch": 2, "train_loss": 0.8}])
    assert figure["layout"]["xaxis"]["tickformat"] == "d" and figure["layout"]["xaxis"]["dtick"] == 1
