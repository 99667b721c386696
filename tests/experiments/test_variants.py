"""Ablation variants: each is the paper preset with a few settings changed."""

from __future__ import annotations


def test_the_best_variant_is_the_best_preset_as_one_model_per_seed() -> None:
    """A sweep's seeds are its members: each best run is one model, not the preset's ensemble of
    three (which made every run three models and three times as long)."""
    from intent_core.experiments.variants import VARIANTS
    from intent_core.model.presets import PRESETS

    best = next(variant for variant in VARIANTS if variant.name == "best")
    settings = best.settings(PRESETS["paper"].settings)
    assert settings.training.ensemble == 1
    preset = PRESETS["best"].settings
    assert preset.training.ensemble == 3
    assert settings.with_values({"ensemble": 3}) == preset, "every other setting is the preset's"
