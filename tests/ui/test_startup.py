"""The server's start (app.py's lifespan): the pages' modules imported before the first page."""

from __future__ import annotations

import asyncio
import logging
import threading

from intent_core.workspace import REPO_ROOT
from ui.startup import WARM_MODULES, lifespan, warm_imports


def test_streamlit_run_app_py_serves_the_studio_as_an_app_with_its_start() -> None:
    from streamlit.web.server.app_discovery import discover_asgi_app

    found = discover_asgi_app(REPO_ROOT / "app.py")
    assert found.is_asgi_app and found.import_string == "app:app"
    assert (REPO_ROOT / "studio.py").is_file()


def test_every_warm_module_imports_and_one_that_cannot_is_named_not_raised(caplog) -> None:
    assert warm_imports() == []
    assert {"pandas", "numpy", "intent_core.playback", "ui.player"} <= set(WARM_MODULES)
    with caplog.at_level(logging.WARNING):
        assert warm_imports(("no_such_module_here",)) == ["no_such_module_here"]


def test_the_lifespan_imports_then_serves() -> None:
    async def start_and_stop() -> bool:
        async with lifespan(None):
            import sys

            return all(name in sys.modules for name in WARM_MODULES)

    # On a thread of its own: a browser test earlier in this worker may hold a running event loop here.
    outcome: list[bool] = []
    runner = threading.Thread(target=lambda: outcome.append(asyncio.run(start_and_stop())))
    runner.start()
    runner.join(timeout=60)
    assert outcome == [True]


def test_the_start_imports_no_torch() -> None:
    """torch warms after the first page: two seconds of its imports would hold the server's start."""
    import subprocess
    import sys

    code = "import sys\nfrom ui.startup import warm_imports\nassert warm_imports() == []\nprint('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == "False"


def test_the_first_recording_is_made_ready_in_the_pages_own_caches(small_dataset_dir, monkeypatch) -> None:
    """#31: what the start warms is what the first page then reads: once warmed, the page's calls
    (the same functions, the same keys) find every value in the cache and load, label and build nothing."""
    from intent_core.data import find_recordings
    from intent_core.roadmap import find_roadmap_path
    from intent_core.workspace import Workspace
    from ui import context

    for cached in (context._load, context._labels, context._scene):
        cached.clear()
    first_key = sorted(source.key for source in find_recordings(small_dataset_dir))[0]
    assert context.warm_first_recording(["--data", str(small_dataset_dir)]) == first_key

    def not_again(*_args, **_kwargs):
        raise AssertionError("the page computed what the start had made ready")

    for name in ("load_source", "label_recording_cached", "PlaybackScene"):
        monkeypatch.setattr(context, name, not_again)
    source = next(s for s in find_recordings(small_dataset_dir) if s.key == first_key)
    workspace = Workspace.resolve()
    recording = context.load_recording_cached(source, workspace)
    roadmap_path = find_roadmap_path(recording.location_id, small_dataset_dir, workspace, source.dataset)
    assert roadmap_path is not None, "the small folder has its roadmap: labels and the scene are warmed too"
    labels = context.labels_cached(source, recording, roadmap_path, workspace)
    assert labels.recording is recording
    context.scene_cached(source, recording, labels, roadmap_path)
    assert "background_image" in vars(recording), "the background was decoded on the warm thread"


def test_warming_a_folder_that_cannot_be_read_logs_and_returns(tmp_path, caplog) -> None:
    from ui.startup import warm_first_page

    with caplog.at_level(logging.INFO, logger="ui.startup"):
        warm_first_page(["--data", str(tmp_path / "no such folder")])
        empty = tmp_path / "empty"
        empty.mkdir()
        warm_first_page(["--data", str(empty)])
    said = [record.getMessage() for record in caplog.records if record.name == "ui.startup"]
    assert len(said) == 2 and all("the page loads it" in line for line in said), said
    assert "no such folder does not exist" in said[0] and "No inD recording in" in said[1] and str(empty) in said[1]
