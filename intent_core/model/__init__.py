"""The intention model, one concept per module (this package's ``__init__`` imports no torch).

- :mod:`settings`: every setting (window, architecture, training) with its help and bounds; no torch.
- :mod:`features`: the feature sets, input encodings and the maneuver classes; no torch.
- :mod:`windows`: training windows cut from labelled recordings, split, balance, standardise.
- :mod:`network`: the LSTM itself.
- :mod:`training`: the training loop.
- :mod:`checkpoint`: a model folder on disk (``IntentModel``), its files and their errors.
- :mod:`inference`: predictions for playback, review and evaluation.
- :mod:`metrics`: metrics and the baselines a model is compared against.
- :mod:`presets`: named recipes (``paper``, ``best``).
"""
