"""INTENT Studio: Streamlit entry point (navigation; every page draws the shared sidebar).

``streamlit run app.py`` opens the bundled sample; ``streamlit run app.py -- --data DIR`` opens
any folder of inD recordings. Pages only draw: the work is done by ``intent_core``.
"""

from __future__ import annotations

import streamlit as st
import torch

# The browser shares these cores during playback: one thread keeps inference from starving it.
torch.set_num_threads(1)

st.set_page_config(page_title="INTENT Studio", layout="wide")
navigation = st.navigation(
    [
        st.Page("pages/playback.py", title="Playback", default=True),
        st.Page("pages/models.py", title="Models"),
        st.Page("pages/recordings.py", title="Recordings"),
    ]
)
navigation.run()
