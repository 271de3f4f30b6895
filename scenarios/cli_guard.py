"""The CLI's guards: command-line values checked before any work, SIGTERM handled as Ctrl-C,
and interrupt messages that say what is true.

A batch scheduler, `timeout` or `docker stop` ends a process with SIGTERM; `terminate_as_interrupt`
turns it into `Terminated` (a KeyboardInterrupt), so a run stopped that way writes its valid
recording and partial `metrics.json` exactly as after Ctrl-C, and exits 143 (128 + 15).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

EXIT_TERMINATED = 128 + signal.SIGTERM


class UsageError(ValueError):
    """A command-line value is invalid; the message names the option."""


class Terminated(KeyboardInterrupt):
    """SIGTERM received; handled like Ctrl-C."""


def _raise_terminated(signum: int, _frame) -> None:
    # a second SIGTERM while the partial outputs are written is ignored (SIGKILL still works)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated(f"terminated by signal {signum} (SIGTERM)")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises `Terminated` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupt_message(exc: KeyboardInterrupt, folder: Path | None) -> str:
    """What the CLI prints after Ctrl-C or SIGTERM: where the partial outputs are, if any."""
    what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    if folder is None:
        return f"mjdrive: {what} before the run started; nothing was written"
    return f"mjdrive: {what}; partial outputs in {folder}/ (run_completed = 0 in metrics.json)"


def exit_code(exc: KeyboardInterrupt) -> int:
    return EXIT_TERMINATED if isinstance(exc, Terminated) else 128 + signal.SIGINT


def check_duration(value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise UsageError(f"--duration: expected a positive number of seconds, got {value:g}")


def check_seed(value: int | None) -> None:
    if value is not None and not 0 <= value < 2**63:
        raise UsageError(f"--seed: expected a non-negative integer, got {value}")


def check_output_file(path: str | None, option: str) -> None:
    """The folder `path` would be written into exists and is writable (checked before work)."""
    if path is None:
        return
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise UsageError(f"{option} {path}: is a folder; expected a file path")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: the folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: the folder '{parent}' is not writable")
