"""Writing output files whole: every file goes to a temporary name beside
its target and is renamed into place once complete, so that an interrupted
run never leaves a half-written file that looks finished; and output folders
are checked before any work is done for them."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import RobocoverError


def _file_mode() -> int:
    # mkstemp makes files only their owner can read; outputs are for
    # sharing, so they get the mode an ordinary open() would give them.
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


FILE_MODE = _file_mode()


def output_folder(path: str | os.PathLike, error: type[RobocoverError] = RobocoverError) -> Path:
    """The folder at ``path``, made or found writable before anything runs;
    raises ``error`` in one line otherwise."""
    if not str(path):
        raise error("--out is empty: name a folder (. for this one)")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise error(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"--out {out}: cannot make the folder ({err.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise error(f"--out {out}: not writable")
    # Root passes os.access everywhere; a real write answers for it too.
    try:
        with tempfile.NamedTemporaryFile(dir=out, prefix=".probe-"):
            pass
    except OSError as err:
        raise error(f"--out {out}: not writable ({err.strerror})") from None
    return out


@contextlib.contextmanager
def new_output_folder(path: str | os.PathLike) -> Iterator[Path]:
    """:func:`output_folder` for one command's work: the folders the command
    made (the output folder and any missing parents) are removed again if
    the work fails or is interrupted before anything is written into them."""
    target = Path(path)
    made = [p for p in (target, *target.parents) if not p.exists()]
    out = output_folder(path)
    try:
        yield out
    except BaseException:
        # Deepest first; rmdir refuses a folder that is not empty.
        with contextlib.suppress(OSError):
            for folder in made:
                folder.rmdir()
        raise


def temporary_beside(path: Path) -> tuple[int, Path]:
    """A new temporary file in ``path``'s folder (so the final rename stays
    on one file system); one-line error where that folder is not writable."""
    if path.is_dir():
        raise RobocoverError(f"{path}: is a directory, not a file path")
    try:
        fd, tmp = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name}.", suffix=f".part{path.suffix}"
        )
    except OSError as err:
        raise RobocoverError(f"cannot write {path}: {err.strerror or err}") from None
    return fd, Path(tmp)


def publish_file(tmp: Path, path: Path) -> None:
    """Moves a finished temporary file onto ``path``, with the mode a new
    file gets."""
    os.chmod(tmp, FILE_MODE)
    os.replace(tmp, path)


def write_atomic(path: Path, data: bytes, durable: bool = False) -> None:
    """Writes ``data`` to a temporary file beside ``path`` and renames it
    into place; ``durable`` flushes it to disk first (a finished cell must
    survive a crash, a report can be rebuilt)."""
    fd, tmp = temporary_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        publish_file(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
