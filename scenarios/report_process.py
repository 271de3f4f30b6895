"""`report.png` drawn by a child process started before the run, so that importing matplotlib
(~0.4-0.5 s of CPU) overlaps the simulation on a second core instead of following it.

`mjdrive run` uses it for a single run when the machine has at least two usable cores; the
library API and campaigns draw in-process (a campaign already keeps every core busy). The
child is one `subprocess` of this interpreter (`python -m mjdrive.scenarios.report_process`),
not a pool: it reads pickled messages on its stdin: optionally the panels first (`prepare`,
sent once the run's trace has its first rows), on which it builds and warms the figure while
the run goes on (`report.ReportFigure`), then one `ReportData` job, which it draws to the path it is
given (the parent's atomic temporary, so the parent still renames a complete file or none),
and exits. It runs in its own session and ignores SIGINT, so an interrupted run can still hand
it its partial trace; a parent killed outright closes the pipe and the child exits without
writing. If the child cannot be started or fails, the parent draws in-process and says so on
stderr (`ReportProcess.render` returns False, `write_outputs` falls back).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from mjdrive.scenarios.report_data import Panels, ReportData

_TIMEOUT_S = 120.0  # a 400 s run's report draws in ~1 s; this bounds a wedged child


def spare_core() -> bool:
    """True if this process may use at least two cores (the report beside the simulation)."""
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except AttributeError:  # not Linux
        return (os.cpu_count() or 1) >= 2


class ReportProcess:
    """A child that has imported matplotlib and draws one report when given its data."""

    def __init__(self) -> None:
        self.failure = ""
        self.prepared = False
        try:
            self._child: subprocess.Popen | None = subprocess.Popen(
                [sys.executable, "-m", "mjdrive.scenarios.report_process"],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                start_new_session=True,  # a terminal's Ctrl-C goes to the run, not to the child
            )
        except OSError as exc:
            self._child, self.failure = None, f"could not start: {exc}"

    def prepare(self, panels: Panels) -> None:
        """Hand the child the report's panels ahead, so it builds and draws the figure once while
        the run simulates. A child that cannot take them is recorded in `failure`; `render` then
        fails too and the caller draws in-process (announced)."""
        if self._child is None or self.prepared:
            return
        self.prepared = True
        try:
            self._child.stdin.write(pickle.dumps({"panels": panels}, pickle.HIGHEST_PROTOCOL))
            self._child.stdin.flush()
        except OSError as exc:
            self.failure = f"{type(exc).__name__}: {exc}"

    def render(
        self, path: Path, *, data: ReportData, title: str, metrics: dict[str, float]
    ) -> bool:
        """Have the child draw `data` into `path`; False (with `failure` set) if it did not."""
        child, self._child = self._child, None
        if child is None:
            self.failure = self.failure or "already used"
            return False
        job = {"path": str(path), "data": data, "title": title, "metrics": dict(metrics)}
        try:
            child.stdin.write(pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))
            child.stdin.close()
            code = child.wait(timeout=_TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as exc:
            child.kill()
            child.wait()
            self.failure = f"{type(exc).__name__}: {exc}"
            return False
        if code != 0:
            self.failure = f"exit code {code}"
            return False
        return True

    def close(self) -> None:
        """End an unused child (it exits on the closed pipe without writing anything)."""
        child, self._child = self._child, None
        if child is not None:
            try:
                child.stdin.close()
                child.wait(timeout=10.0)
            except (OSError, subprocess.TimeoutExpired):
                child.kill()
                child.wait()

    def __enter__(self) -> ReportProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _serve() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt writes
    from mjdrive.scenarios.report import ReportFigure  # the import this process exists for

    figure: ReportFigure | None = None
    while True:
        try:
            message = pickle.load(sys.stdin.buffer)
        except EOFError:  # the parent closed without a job (nothing to draw, or it was killed)
            return 0
        if "panels" in message:  # ahead of the data: build and draw the figure once, now
            figure = ReportFigure(message["panels"])
            figure.warm()
            continue
        data = message["data"]
        if figure is None or figure.panels != data.panels:  # no panels ahead, or others since
            figure = ReportFigure(data.panels)
        figure.save(Path(message["path"]), data=data, title=message["title"],
                    metrics=message["metrics"])  # fmt: skip
        return 0


if __name__ == "__main__":
    sys.exit(_serve())
