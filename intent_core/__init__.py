"""INTENT Studio core: inD data, roadmaps, labelling, features, model, training, label store.

Nothing in this package imports Streamlit; the app's pages call into it.
"""

from intent_core.memory import purge_freed_pages_at_once

__version__ = "0.1.0"

purge_freed_pages_at_once()  # before anything imports pyarrow (intent_core.memory)
