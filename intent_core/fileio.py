"""Atomic file writes: write a temporary file beside the target, then rename it over the target,
so a crash mid-write leaves the previous version intact and readers never see half a file."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Final

from intent_core.errors import IntentError


def atomic_write(path: Path | str, write: Callable[[str], object]) -> None:
    """Call ``write(temporary_path)``, then move the result to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    try:
        write(temp_name)
        # mkstemp creates the file private; give it the permissions of a normally written file.
        os.chmod(temp_name, 0o666 & ~_umask())
        os.replace(temp_name, path)
    finally:
        if os.path.exists(temp_name):
            os.unlink(temp_name)


def atomic_write_text(path: Path | str, text: str) -> None:
    """Write ``text`` (UTF-8) atomically: a crash leaves the old file or the new one, never half."""

    def write(name: str) -> None:
        with open(name, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())

    atomic_write(path, write)


MAX_NAME_BYTES: Final[int] = 200
"""The longest file or folder name the project writes: file systems allow 255 bytes, and the
staging copy of a write (``.NAME.xxxxxxxx.tmp``) adds 14, so longer names failed after the work."""


def check_output_name(path: Path | str, what: str) -> None:
    """Refuse, before any work, a ``what`` whose file or folder name is longer than MAX_NAME_BYTES."""
    name = Path(path).name
    size = len(os.fsencode(name))
    if size > MAX_NAME_BYTES:
        raise IntentError(
            f"The {what} name {name[:40]}… is {size} bytes long: at most {MAX_NAME_BYTES} bytes (the file system allows 255 and "
            "a safe write adds 14)."
        )


def check_output_file(path: Path | str, what: str) -> None:
    """Refuse, before any work, a ``what`` file whose path is a folder or whose name is too long."""
    check_output_name(path, what)
    if Path(path).is_dir():
        raise IntentError(f"{path} is a folder: expected the path of the {what} file to write.")


def require_empty_folder(path: Path | str, force: bool, what: str) -> None:
    """Refuse to write ``what`` into a folder that holds files already, unless ``force``."""
    path = Path(path)
    check_output_name(path, what)
    if path.exists() and not path.is_dir():
        raise IntentError(f"{path} is a file, not a folder (expected a folder for the {what}).")
    if not force and path.is_dir() and any(path.iterdir()):
        raise IntentError(f"{path} is not empty: choose a new folder for the {what}, or pass --force to replace it.")


@contextmanager
def staged_folder(path: Path | str) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; when the block succeeds it replaces ``path``.

    A crash inside the block leaves ``path`` as it was, never half written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        yield staging
        # mkdtemp makes the folder private, and some writers (safetensors) their files too.
        umask = _umask()
        os.chmod(staging, 0o777 & ~umask)
        for written in staging.rglob("*"):
            os.chmod(written, (0o777 if written.is_dir() else 0o666) & ~umask)
        if path.exists():
            retired = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".old"))
            os.replace(path, retired / path.name)
            os.replace(staging, path)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(staging, path)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def first_non_utf8_line(path: Path | str) -> int | None:
    """1-based line of the first byte that is not UTF-8, or None (read only after a parse failed)."""
    data = Path(path).read_bytes()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as error:
        return data[: error.start].count(b"\n") + 1
    return None
