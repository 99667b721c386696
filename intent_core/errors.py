"""Errors that reach users: each one is a single clear sentence.

The CLI and the pages print ``str(error)`` and nothing else, so every message names what is
wrong, where (file, column, line, road), and what was expected.
"""

from __future__ import annotations

from pathlib import Path


class IntentError(Exception):
    """Base class of every error meant for the user rather than for a developer."""


class DataFormatError(IntentError, ValueError):
    """A dataset file breaks the inD format.

    ``line`` is the 1-based line number in the file, counting the header as line 1, so a user can
    jump to it in an editor.
    """

    def __init__(
        self,
        path: Path | str,
        problem: str,
        *,
        column: str | None = None,
        line: int | None = None,
    ) -> None:
        self.path = Path(path)
        self.column = column
        self.line = line
        self.problem = problem
        where = [self.path.name]
        if column is not None:
            where.append(f"column '{column}'")
        if line is not None:
            where.append(f"line {line}")
        super().__init__(f"{', '.join(where)}: {problem}")


class RoadmapError(IntentError, ValueError):
    """A roadmap file or object breaks the ``intent-roadmap/1`` contract."""


class DatasetFolderError(IntentError, FileNotFoundError):
    """A dataset folder is missing or holds no recording; ``suggested_folder``, where one is
    known, is the folder the user most likely meant (a download's ``data/``)."""

    def __init__(self, message: str, *, suggested_folder: Path | None = None) -> None:
        super().__init__(message)
        self.suggested_folder = suggested_folder
