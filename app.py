"""INTENT Studio: ``streamlit run app.py`` opens the bundled sample; ``streamlit run app.py -- --data
DIR`` opens any folder of inD recordings.

The app itself is ``studio.py`` (the navigation and its pages; pages only draw, the work is done by
``intent_core``). Here it is served as a Streamlit ``App`` whose start imports what every page
needs (:mod:`ui.startup`): a new server's first page no longer waits for pandas, numpy and the
app's modules (#31); and Streamlit's own scripts are answered from memory (:mod:`ui.serving`).
"""

import streamlit as st
from starlette.middleware import Middleware

from ui.serving import BundleFromMemory
from ui.startup import lifespan

app = st.App("studio.py", lifespan=lifespan, middleware=[Middleware(BundleFromMemory)])
