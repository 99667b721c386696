"""The ablation's variants: the paper's experiments 1 and 2, the split comparison and ours.

Each variant is the paper preset with some settings changed, by their names in
:mod:`intent_core.model.settings` (so a variant cannot name a setting that does not exist).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

from intent_core.model.presets import PRESETS
from intent_core.model.settings import SPLIT_RANDOM_WINDOW, ModelSettings


@dataclass(frozen=True)
class Variant:
    """One row of the ablation: a name, its experiment, its title in the tables, its changes."""

    name: str
    experiment: str
    title: str
    overrides: dict[str, Any]

    def settings(self, base: ModelSettings | None = None) -> ModelSettings:
        """The variant's whole settings: ``base`` (the paper preset) with its overrides."""
        return (base or PRESETS["paper"].settings).with_values(dict(self.overrides))


EXPERIMENT_FEATURES: Final[str] = "1"


def _best_single_model() -> dict[str, object]:
    """The best preset's settings where they differ from the paper's, but one model per seed: a
    sweep's seeds are its members, and the shipped model averages the best runs of three seeds
    (the preset's own ensemble would make each run three models of three seeds)."""
    differences = PRESETS["best"].settings.differences(PRESETS["paper"].settings)
    return {name: value for name, value in differences.items() if name != "ensemble"}


EXPERIMENT_VARIANTS: Final[str] = "2"
EXPERIMENT_SPLIT: Final[str] = "split"
EXPERIMENT_OURS: Final[str] = "ours"

VARIANTS: Final[tuple[Variant, ...]] = (
    Variant("features_5", EXPERIMENT_FEATURES, "5-feature model", {"feature_set": "5"}),
    Variant("features_7", EXPERIMENT_FEATURES, "7-feature model", {"feature_set": "7"}),
    Variant("features_11", EXPERIMENT_FEATURES, "11-feature model", {"feature_set": "11"}),
    Variant("features_13", EXPERIMENT_FEATURES, "13-feature model", {"feature_set": "13"}),
    Variant("base", EXPERIMENT_VARIANTS, "base model", {}),
    Variant("regularisation", EXPERIMENT_VARIANTS, "regularisation", {"dropout": 0.1, "l2": 1e-4}),
    Variant("bidirectional", EXPERIMENT_VARIANTS, "bidirectional", {"bidirectional_first": True}),
    Variant("sigmoid", EXPERIMENT_VARIANTS, "sigmoid", {"activation": "sigmoid"}),
    Variant("tanh", EXPERIMENT_VARIANTS, "tanh", {"activation": "tanh"}),
    Variant("window_25", EXPERIMENT_VARIANTS, "25 window", {"window_s": 1.0}),
    Variant("layers_2", EXPERIMENT_VARIANTS, "2 hidden layers", {"layers": 2}),
    Variant("layers_4", EXPERIMENT_VARIANTS, "4 hidden layers", {"layers": 4}),
    Variant("lr_0.01", EXPERIMENT_VARIANTS, "0.01 learning rate", {"learning_rate": 0.01}),
    Variant("horizon_1.5", EXPERIMENT_VARIANTS, "1.5s prediction window", {"horizon_s": 1.5}),
    Variant("random_window_split", EXPERIMENT_SPLIT, "paper's random window split", {"split": SPLIT_RANDOM_WINDOW}),
    Variant("best", EXPERIMENT_OURS, "best preset", _best_single_model()),
)
VARIANT_NAMES: Final[tuple[str, ...]] = tuple(v.name for v in VARIANTS)
VARIANT_TITLES: Final[dict[str, str]] = {v.name: v.title for v in VARIANTS}
SAME_AS: Final[dict[str, str]] = {"features_11": "base"}
"""features_11 is the base model (paper: "the 11 feature model as our base model"): run once."""


def select_variants(only: Sequence[str] | None) -> list[Variant]:
    """The variants named in ``only`` (all of them for none); ValueError naming unknown ones."""
    if not only:
        return list(VARIANTS)
    unknown = [name for name in only if name not in VARIANT_NAMES]
    if unknown:
        raise ValueError(f"Unknown variant(s) {', '.join(unknown)} (known: {', '.join(VARIANT_NAMES)}).")
    return [variant for variant in VARIANTS if variant.name in only]


def variants_of(experiment: str, present: Sequence[str]) -> list[str]:
    """The names of an experiment's variants that ``present`` holds, in table order."""
    chosen = set(present)
    return [v.name for v in VARIANTS if v.experiment == experiment and v.name in chosen]
