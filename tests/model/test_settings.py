"""Settings defined once: round trips, seconds, unknown names, and the CLI, ablation and job specs built from them."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from intent_core.cli import build_parser
from intent_core.errors import IntentError
from intent_core.experiments.specs import AblationJobSpec, TrainJobSpec, job_spec_from_dict
from intent_core.experiments.variants import VARIANTS
from intent_core.model.presets import PRESETS
from intent_core.model.settings import CONFIG_PARTS, ModelSettings, TrainConfig, WindowConfig, settings_of


def test_model_settings_round_trip_through_dicts() -> None:
    settings = PRESETS["best"].settings
    assert ModelSettings.from_dict(settings.to_dict()) == settings


@dataclass(frozen=True)
class _WindowWithANewSetting(WindowConfig):
    """What a new window setting will look like: one more field."""

    lead_s: float = 0.5


def test_a_new_window_field_survives_every_rebuild_and_the_config_round_trip() -> None:
    window = _WindowWithANewSetting(encoding="relative", lead_s=1.25)
    changed = window.with_values(window_s=1.2, horizon_s=1.0)
    assert (changed.lead_s, changed.encoding, changed.window_frames, changed.horizon_s) == (1.25, "relative", 30, 1.0)
    resampled = window.at_frame_rate(10.0)
    assert (resampled.lead_s, resampled.window_frames, resampled.stride_frames, resampled.frame_rate_hz) == (1.25, 8, 5, 10.0)
    assert _WindowWithANewSetting.from_dict(window.to_dict()) == window
    assert _WindowWithANewSetting.from_dict({k: v for k, v in window.to_dict().items() if k != "lead_s"}).lead_s == 0.5, (
        "old files: the default"
    )
    with pytest.raises(KeyError):
        WindowConfig.from_dict({"feature_set": "paper", "window_frames": 20, "horizon_s": 2.0})


def test_seconds_set_frames_at_the_window_rate() -> None:
    window = WindowConfig().with_values(window_s=1.0, stride_s=0.2)
    assert (window.window_frames, window.stride_frames) == (25, 5)
    assert WindowConfig(frame_rate_hz=10.0).with_values(window_s=1.0).window_frames == 10


def test_an_unknown_setting_is_named() -> None:
    with pytest.raises(ValueError, match="Unknown setting\\(s\\) wingspan"):
        ModelSettings().with_values({"wingspan": 3})


def test_class_weights_replace_undersampling_and_zero_patience_is_off() -> None:
    training = TrainConfig().with_values(class_weights=True, patience=0)
    assert (training.class_weights, training.balance, training.patience) == (True, False, None)


def test_every_setting_has_its_cli_flag() -> None:
    parser = build_parser()
    train = parser._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    flags = {flag for action in train._actions for flag in action.option_strings}
    for part in CONFIG_PARTS:
        for setting in settings_of(part):
            assert setting.flag in flags, setting.name
    assert {"--no-balance", "--bidirectional", "--lr", "--features", "--window-s"} <= flags
    args = parser.parse_args(["train", "--data", "d", "--train", "1", "--test", "2", "--out", "o", "--no-balance", "--lr", "0.01"])
    assert (args.balance, args.learning_rate, args.epochs) == (False, 0.01, None)


def test_the_best_variant_is_the_best_preset_as_one_model_per_seed() -> None:
    """A sweep's seeds are its members: each best run is one model, not the preset's ensemble of
    three (which made every run three models and three times as long)."""
    best = next(v for v in VARIANTS if v.name == "best")
    assert best.settings().training.ensemble == 1 and PRESETS["best"].settings.training.ensemble == 3
    assert best.settings().with_values({"ensemble": 3}) == PRESETS["best"].settings, "every other setting is the preset's"
    window_25 = next(v for v in VARIANTS if v.name == "window_25")
    assert window_25.settings().window.window_frames == 25


def test_job_specs_round_trip_and_an_incomplete_one_is_one_sentence() -> None:
    train = TrainJobSpec(data_dir="d", train_ids=(1, 2), test_ids=(3,), out_dir="o", settings=PRESETS["best"].settings, preset="best")
    assert job_spec_from_dict(train.to_dict()) == train
    ablation = AblationJobSpec(data_dir="d", train_ids=(1,), test_ids=(2,), out_dir="o", labels_csvs=("l.csv",), workspace="w", epochs=3)
    assert job_spec_from_dict(ablation.to_dict()) == ablation  # labels and workspace survive (they were dropped before)
    with pytest.raises(IntentError, match="The train job spec lacks test_ids, out_dir"):
        job_spec_from_dict({"kind": "train", "data_dir": "d", "train_ids": [1], "window": {}, "architecture": {}, "training": {}})


def test_each_bound_is_the_one_the_form_and_the_flags_show() -> None:
    """A setting's minimum and maximum (what the form and --help show) are what the config takes:
    the bound itself is accepted, one step beyond it refused, for every bounded setting."""
    from intent_core.model.network import ModelConfig
    from intent_core.model.settings import ArchitectureConfig, TrainConfig, settings_of

    checked = 0
    for config_type in (ArchitectureConfig, TrainConfig, WindowConfig):
        for item in settings_of(config_type):
            if item.name in ("window_s", "stride_s") or item.kind not in (int, float):
                continue
            for bound, beyond in ((item.minimum, -1), (item.maximum, 1)):
                if bound is None:
                    continue
                nudge = 1 if item.kind is int else max(abs(bound) * 1e-3, 1e-6)
                if not (item.name == "patience" and bound == 0):  # 0 is "off", stored as None
                    config_type(**{item.name: item.kind(bound)})
                with pytest.raises(ValueError, match=rf"^{item.name} must be "):
                    config_type(**{item.name: item.kind(bound) + beyond * nudge})
                checked += 1
    assert checked >= 14
    with pytest.raises(ValueError, match=r"^units must be 4 to 1024, got 2$"):
        ModelConfig(input_size=5, units=2)  # the network takes the architecture's bounds, not its own
    with pytest.raises(ValueError, match=r"^batch_size must be 2 to 4096, got 1$"):
        TrainConfig(batch_size=1)
