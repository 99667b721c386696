"""INTENT Studio: Streamlit entry point (navigation; every page draws the shared sidebar).

``streamlit run app.py`` opens the bundled sample; ``streamlit run app.py -- --data DIR`` opens
any folder of inD recordings. Pages only draw: the work is done by ``intent_core``.
"""

from ui.navigation import run_navigation

run_navigation()
