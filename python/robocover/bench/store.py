"""A run's folder: one JSON file per finished cell under ``rows/``, written
durably the moment the cell finishes, and every other file written to a
temporary name and renamed, so that an interrupted run leaves whole files
only."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .. import files
from ..errors import BenchError
from ..files import write_atomic

ROWS = "rows"


def output_folder(path: str | os.PathLike) -> Path:
    """The run's folder, with its ``rows/``, made or found writable before
    anything runs."""
    out = files.output_folder(path, BenchError)
    rows = files.output_folder(out / ROWS, BenchError)
    return rows.parent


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
