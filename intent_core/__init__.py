"""INTENT Studio core: inD data, roadmaps, labelling, features, model, training, label store.

Nothing in this package imports Streamlit; the app's pages call into it.
"""

import os

__version__ = "0.1.0"

# pyarrow allocates through mimalloc, which by default keeps freed pages for a while: the CSV
# reader's blocks and a table converted to pandas then stay resident beside the DataFrame. Purging
# at once lowers the peak of loading 4M rows from 854 to 704 MB at no measurable cost in time
# (benchmarks/bench_scale). It only takes effect when set before pyarrow is first imported.
os.environ.setdefault("MIMALLOC_PURGE_DELAY", "0")
