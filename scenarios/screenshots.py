"""Screenshots of recordings' default views with the native rerun viewer, headless.

`rr.Viewer.spawn(headless=True)` runs the native viewer without a window (on a GPU or Mesa's
lavapipe software Vulkan driver); it opens the files, the time cursor is put at `time_s`, and
`save_screenshot` writes what the default blueprint shows. Used for the pictures in `docs/`:

    python -m mjdrive.scenarios.screenshots OUT.png FILE.rrd [FILE.rrd|.rbl ...] [--time S]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import rerun as rr

from mjdrive.scenarios.recording_views import TIMELINE


def screenshot(
    files: list[Path],
    out: Path,
    *,
    time_s: float,
    size: str = "1800x1000",
    port: int = 9931,
    settle_s: float = 8.0,
) -> Path:
    """Open `files` in a headless native viewer and save the view at `time_s` to `out`."""
    executable = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    viewer = rr.Viewer.spawn(
        headless=True,
        port=port,
        hide_welcome_screen=True,
        executable_path=executable,
        extra_args=["--window-size", size],
    )
    try:
        viewer.open([str(Path(f).resolve()) for f in files])
        time.sleep(settle_s)  # let the software rasteriser load and lay out the views
        recordings = viewer.get_state().recordings
        if not recordings:
            raise RuntimeError(f"the viewer opened no recording from {files}")
        shown = recordings[0]  # the first file's recording (several files may pool into one)
        viewer.set_location(shown.location)
        viewer.set_time(TIMELINE, duration=time_s, play_state="paused", recording=shown.store_id)
        time.sleep(settle_s)
        out.parent.mkdir(parents=True, exist_ok=True)
        viewer.save_screenshot(str(out.resolve()))
    finally:
        viewer.quit()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--time", type=float, default=1e9, help="time cursor, s (default: end)")
    parser.add_argument("--size", default="1800x1000")
    args = parser.parse_args(argv)
    print(screenshot(args.files, args.out, time_s=args.time, size=args.size))
    return 0


if __name__ == "__main__":
    sys.exit(main())
