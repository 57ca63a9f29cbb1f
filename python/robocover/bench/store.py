"""A run's folder: one JSON file per finished cell under ``rows/``, written
durably the moment the cell finishes, and every other file written to a
temporary name and renamed, so that an interrupted run leaves whole files
only."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from ..errors import BenchError

ROWS = "rows"


def _file_mode() -> int:
    # mkstemp makes files only their owner can read; results are for sharing,
    # so they get the mode an ordinary open() would give them.
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


FILE_MODE = _file_mode()


def output_folder(path: str | os.PathLike) -> Path:
    """The run's folder, made or found writable before anything runs."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {out}: exists and is not a folder")
    try:
        (out / ROWS).mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BenchError(f"--out {out}: cannot make the folder ({err.strerror})") from None
    for folder in (out, out / ROWS):
        if not os.access(folder, os.W_OK | os.X_OK):
            raise BenchError(f"--out {out}: not writable")
    # Root passes os.access everywhere; a real write answers for it too.
    try:
        with tempfile.NamedTemporaryFile(dir=out / ROWS, prefix=".probe-"):
            pass
    except OSError as err:
        raise BenchError(f"--out {out}: not writable ({err.strerror})") from None
    return out


def write_atomic(path: Path, data: bytes, durable: bool = False) -> None:
    """Writes ``data`` to a temporary file beside ``path`` and renames it
    into place; ``durable`` flushes it to disk first (a finished cell must
    survive a crash, a report can be rebuilt)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_row(out: Path, row: dict[str, Any]) -> None:
    write_atomic(out / ROWS / f"{row['key']}.json", json.dumps(row).encode(), durable=True)


def finished_keys(out: Path) -> set[str]:
    """Keys of the cells whose rows are saved (and read back whole)."""
    done = set()
    for p in (out / ROWS).glob("*.json"):
        try:
            row = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(row, dict) and row.get("key") == p.stem:
            done.add(p.stem)
    return done


def load_rows(out: Path, keys: list[str]) -> list[dict[str, Any]]:
    """The saved rows of ``keys``, in that order; keys without a row are
    skipped (an interrupted run)."""
    rows = []
    for key in keys:
        p = out / ROWS / f"{key}.json"
        if p.exists():
            rows.append(json.loads(p.read_text()))
    return rows


def clear_temporaries(out: Path) -> None:
    """Temporary files an interrupted write left behind."""
    for folder in (out, out / ROWS):
        for p in folder.glob(".*.tmp"):
            p.unlink(missing_ok=True)
