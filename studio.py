"""INTENT Studio's script: the navigation, then the page the URL asks for (every page draws the
shared sidebar). Streamlit runs it for every session; ``app.py`` serves it (``streamlit run app.py``)."""

from ui.navigation import run_navigation

run_navigation()
