"""Runs side by side: every run also writes `overlay.rrd`, its main quantities under
`overlay/<quantity>/<run name>`, into one shared recording (application `mjdrive comparison`,
recording id `mjdrive-comparison`).

The rerun viewer pools data by application and recording id, so opening the overlay files of
several runs together gives one recording, "comparison", in which each quantity's plot holds
every run (rerun's views read one recording; this is how runs share a plot). Each run's own
`recording.rrd` opens beside it, named after the run (`acc-traffic-lq`, `acc-traffic-nmpc`).
`mjdrive view RUN_DIR [RUN_DIR ...]` (`view_files`) opens them all with a blueprint that gives
each run its own colour in every overlay plot.
"""

from __future__ import annotations

import tempfile
import tomllib
import zlib
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjdrive.scenarios import recording_style as st
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.recording import recording_series
from mjdrive.scenarios.recording_views import TIMELINE, scenario_kind
from mjdrive.scenarios.trace import Trace

OVERLAY_APP = "mjdrive comparison"
OVERLAY_RECORDING_ID = "mjdrive-comparison"
# quantity -> the recording series it copies, per scenario kind (main quantity first).
QUANTITIES: dict[str, tuple[tuple[str, str], ...]] = {
    "acc": (
        ("gap_m", "traffic/front_gap_m"),
        ("gap_error_m", "acc/gap_error_m"),
        ("time_gap_s", "traffic/time_gap_s"),
        ("relative_speed_mps", "traffic/relative_speed_mps"),
        ("speed_kph", "truth/speed_kph"),
        ("acceleration_command_mps2", "commands/acceleration_mps2"),
        ("fuel_rate_gps", "truth/fuel_rate_gps"),
        ("gear", "truth/gear"),
    ),
    "lane": (
        ("lateral_offset_m", "truth/lateral_offset_m"),
        ("heading_error_deg", "truth/heading_error_deg"),
        ("bank_error_deg", "errors/bank_deg/error"),
        ("steering_wheel_deg", "commands/steering_wheel_deg"),
    ),
    "estimation": (
        ("grade_error_deg", "errors/grade_deg/error"),
        ("bank_error_deg", "errors/bank_deg/error"),
        ("roll_error_deg", "errors/roll_deg/error"),
        ("vx_error_mps", "errors/vx_mps/error"),
    ),
    "drive": (
        ("lateral_offset_m", "truth/lateral_offset_m"),
        ("speed_kph", "truth/speed_kph"),
        ("steering_wheel_deg", "commands/steering_wheel_deg"),
    ),
}


def run_colour(name: str, index: int | None = None) -> tuple[int, int, int]:
    """A run's colour: by its place among the runs shown, else stable from its name."""
    i = index if index is not None else zlib.crc32(name.encode())
    return st.PALETTE[i % len(st.PALETTE)]


def overlay_series(trace: Trace, kind: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """quantity -> (times, values) of one run."""
    series = recording_series(trace)
    if "traffic/front_gap_m" in trace and "control/acc_desired_gap_m" in trace:
        gap_error = trace.column("traffic/front_gap_m") - trace.column("control/acc_desired_gap_m")
        series["acc/gap_error_m"] = (trace.time_s, gap_error)
    return {q: series[e] for q, e in QUANTITIES[kind] if e in series}


def overlay_blueprint(quantities: list[str], runs: list[str]) -> rrb.Blueprint:
    """One plot per quantity holding every run, each run in its colour and named."""
    views = []
    for q in quantities:
        unit = st.unit_of(q)
        views.append(
            rrb.TimeSeriesView(
                name=st.titled(f"{st.label_of(q)}: every run", unit),
                origin=f"overlay/{q}",
                overrides={
                    f"overlay/{q}/{run}": rr.SeriesLines(
                        colors=[run_colour(run, i)], widths=[2.0], names=[run]
                    )
                    for i, run in enumerate(runs)
                },
                time_ranges=rrb.VisibleTimeRange(
                    TIMELINE,
                    start=rrb.TimeRangeBoundary.infinite(),
                    end=rrb.TimeRangeBoundary.infinite(),
                ),
                plot_legend=rrb.PlotLegend(corner="LeftTop"),
            )
        )
    shares = [3.0] + [1.0] * (len(views) - 1)
    main, rest = views[0], views[1:]
    return rrb.Blueprint(
        rrb.Vertical(main, rrb.Grid(*rest, grid_columns=4), row_shares=[shares[0], 2.5])
        if rest
        else main,
        collapse_panels=True,
    )


def write_overlay(path: Path, *, trace: Trace, scenario: dict) -> None:
    """This run's share of the shared comparison recording."""
    kind, run = scenario_kind(scenario), scenario["name"]
    series = overlay_series(trace, kind)
    rec = rr.RecordingStream(OVERLAY_APP, recording_id=OVERLAY_RECORDING_ID)
    rec.save(path, default_blueprint=overlay_blueprint(list(series), [run]))
    try:
        rec.send_recording_name("comparison")
        for quantity, (times, values) in series.items():
            entity = f"overlay/{quantity}/{run}"
            mask = np.isfinite(values)
            rec.log(entity, rr.SeriesLines(colors=[run_colour(run)], names=[run]), static=True)
            if mask.any():
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(TIMELINE, duration=times[mask])],
                    columns=rr.Scalars.columns(scalars=values[mask]),
                )
    finally:
        rec.disconnect()


def _run_folders(folder: Path) -> list[Path]:
    """A run folder, or a comparison folder's run folders (in its `[compare]` label order)."""
    if (folder / "recording.rrd").is_file():
        return [folder]
    labels = []
    if (folder / "run.toml").is_file():
        labels = (
            tomllib.loads((folder / "run.toml").read_text()).get("compare", {}).get("labels", [])
        )
    subs = [folder / lb for lb in labels] or sorted(
        p.parent for p in folder.glob("*/recording.rrd")
    )
    runs = [s for s in subs if (s / "recording.rrd").is_file()]
    if not runs:
        raise ScenarioError(
            f"view: '{folder}' is not a run folder (no recording.rrd in it or its sub-folders)"
        )
    return runs


def view_files(folders: list[Path], blueprint_dir: Path | None = None) -> list[Path]:
    """The files the viewer opens for these run (or comparison) folders: each run's recording,
    each run's overlay, and a blueprint for the overlay naming and colouring every run."""
    runs = [run for folder in folders for run in _run_folders(Path(folder))]
    names, kinds, files = [], [], []
    for run in runs:
        scenario = tomllib.loads((run / "run.toml").read_text())
        if scenario["name"] in names:
            raise ScenarioError(
                f"view: two runs are named '{scenario['name']}' ({run}); their overlay series "
                "would merge: rename one (`--set name=...`)"
            )
        names.append(scenario["name"])
        kinds.append(scenario_kind(scenario))
        files.append(run / "recording.rrd")
        if (run / "overlay.rrd").is_file():
            files.append(run / "overlay.rrd")
    quantities = list(dict.fromkeys(q for k in kinds for q, _ in QUANTITIES[k]))
    target = Path(blueprint_dir or tempfile.mkdtemp(prefix="mjdrive-view-"))
    rbl = target / "comparison.rbl"
    overlay_blueprint(quantities, names).save(OVERLAY_APP, rbl)
    return [*files, rbl]
