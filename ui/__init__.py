"""The app's UI layer: pure views (figures, raster frames, map style, model views) and the
Streamlit glue (sidebar and caches, session state, navigation, the settings form). Algorithms
live in :mod:`intent_core`; nothing here decides a label or trains a model."""
