"""INTENT Studio core: inD data, roadmaps, labelling, features, model, training, label store.

Nothing in this package imports Streamlit; the app's pages call into it.
"""

__version__ = "0.1.0"
