"""A run's output folder: one run at a time, whole files, and only that run's files.

- `claim_folder(folder)` holds an exclusive `flock` on `<folder>/.mjdrive-lock` for the run;
  a second run into the same folder is refused with a `ScenarioError` (exit 2 from the CLI)
  instead of interleaving its files. The kernel releases the lock when the process dies, so a
  killed run never leaves a folder locked; the lock file is removed on release.
- `atomic_write` writes through a temporary name unique to the call (`mkstemp` in the same
  folder, so the rename is atomic) and renames it over the target: a reader sees the old file
  or the new one, never half of one.
- `remove_stale` deletes the run files a previous run left that this run did not write (a
  `--no-rerun` run into a used folder must not keep the old `recording.rrd`).
- `json_text` writes metrics as strict JSON: NaN and infinities become `null` ("not defined
  for this run", e.g. a prediction error before any prediction could be scored).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from mjdrive.scenarios.config import ScenarioError

RUN_FILES = ("run.toml", "metrics.json", "recording.rrd", "overlay.rrd", "report.png")
LOCK_NAME = ".mjdrive-lock"
_PARTIAL = ".partial"
_CLAIMED = "mjdrive_claimed_folder"
_UMASK = os.umask(0o022)
os.umask(_UMASK)  # set on an exception that left a claimed folder


def prepare_output_folder(folder: Path) -> Path:
    """Create the folder and prove it is writable, or raise ScenarioError."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
    except OSError as exc:
        raise ScenarioError(f"output folder '{folder}' is not writable: {exc.strerror}") from exc
    return folder


def _lock(folder: Path) -> int:
    """An fd holding the folder's exclusive lock (retrying if the file was replaced meanwhile)."""
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ScenarioError(
                f"output folder '{folder}' is in use by another mjdrive run; wait for it to "
                "finish or choose another --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False  # the holder removed it between our open and flock: take a new one
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def claim_folder(folder: Path) -> Iterator[Path]:
    """Create `folder`, lock it for this run and clear temporaries of earlier, killed runs.
    An exception (Ctrl-C, SIGTERM, an error) leaving the block is tagged with the folder, so
    the CLI can tell an interrupted run (partial outputs there) from an interrupted build."""
    prepare_output_folder(folder)
    fd = _lock(folder)
    try:
        for leftover in folder.glob(f".*{_PARTIAL}*"):
            leftover.unlink(missing_ok=True)
        yield folder
    except BaseException as exc:
        setattr(exc, _CLAIMED, folder)
        raise
    finally:
        with contextlib.suppress(OSError):
            os.unlink(folder / LOCK_NAME)
        os.close(fd)


def claimed_folder(exc: BaseException) -> Path | None:
    """The run folder an exception (or one it interrupted) left, or None (no run started)."""
    seen: BaseException | None = exc
    while seen is not None:
        if hasattr(seen, _CLAIMED):
            return getattr(seen, _CLAIMED)
        seen = seen.__context__
    return None


def atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    """`write(tmp)` to a unique temporary beside `path`, then rename it to `path`."""
    fd, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.stem}.", suffix=f"{_PARTIAL}{path.suffix}"
    )
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; a run's files are as any other
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(metrics: dict[str, Any]) -> str:
    """Strict JSON of a flat metrics object: non-finite numbers are written as `null`."""
    clean = {k: _finite_or_none(v) for k, v in metrics.items()}
    return json.dumps(clean, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: Path, metrics: dict[str, Any]) -> None:
    """`json_text(metrics)` written atomically."""
    atomic_write(path, lambda p: p.write_text(json_text(metrics)))


def remove_stale(folder: Path, written: list[str]) -> None:
    """Delete the run files in `folder` that this run did not write (an earlier run's).
    Sub-folders are left alone: they may be other runs' folders."""
    for name in RUN_FILES:
        if name not in written:
            (folder / name).unlink(missing_ok=True)
