"""The service floor: the work the command line and the pages both do, in one place.

``cli.py`` parses arguments and calls one of these per command; a page draws what they return.
Nothing here prints or draws: each function returns what was done, and raises an
:class:`~intent_core.errors.IntentError` (one sentence) for what the user must fix.

- :mod:`~intent_core.services.labels`: labelling recordings into the store, and the labels'
  export and import.
- :mod:`~intent_core.services.models`: the saved models and ablation results a workspace holds.
"""
