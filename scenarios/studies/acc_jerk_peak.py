"""Where a run's peak jerk comes from (issue 19: "no more peak jerk than the LQ", held out).

`peak_jerk_mps3` (`scenarios.traffic_metrics.jerk_mps3`) is the largest |d/dt| of the plant's
longitudinal acceleration after a 0.25 s moving average. The ACC's own command is jerk-limited
(Fig. 5.1's RL_j, [-5, 2.5] m/s^3), so a larger peak is made downstream of it. This re-runs a
campaign's rows from their resolved scenarios and reports the moment of the peak: the command
and the plant's acceleration, speed, brake pressure, throttle and gear over the 0.25 s either
side, and what the low level (`vehicle.lowlevel.AccelerationTracker`) did there:

- `hold on`: the standstill hold reached HOLD_BRAKE_BAR = 25 bar (engaged at or below
  STOPPED_MPS = 0.05 m/s in a stop begun below STANDSTILL_MPS = 0.3 m/s with a non-positive
  demand; at 0.3 m/s before that was fixed; stepped on, not ramped at HOLD_RAMP_BAR_PER_S,
  before session 14, so a stop's own peak now reads `driving`), `hold off`: it released
  (any positive demand; below the converter's idle creep the tracker then brakes with
  nothing, so the car creeps), `shift`: the engaged gear changed, else `driving`;
- over the whole run: how often the hold released (`hold releases`) and the rows with
  throttle below 0.3 m/s (`creep rows`): a command that dithers about zero at standstill
  releases and re-engages the hold each time.

    python -m mjdrive.scenarios.studies.acc_jerk_peak FOLDER [--controller LABEL ...]
        [--window ID ...] [--top N]

FOLDER is a campaign (`runs.parquet`); by default the row with the largest peak of each
controller family; `--window car4@1951` / `--controller LABEL` pick rows, `--top N` the N
largest of those. A scenario's `traffic.lead_trace` that is not there (a campaign run from
another checkout) is looked up under this repository's `data/`.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjdrive.scenarios.studies.acc_pareto import CONTROLLER_AXIS, family_of, window_ids
from mjdrive.scenarios.studies.acc_pareto_venues import FRONT_AXIS, WINDOW_AXIS
from mjdrive.scenarios.trace import Trace
from mjdrive.scenarios.traffic_metrics import JERK_SMOOTHING_S, jerk_mps3
from mjdrive.vehicle.lowlevel import HOLD_BRAKE_BAR, STANDSTILL_MPS

SPAN_S = JERK_SMOOTHING_S  # either side of the peak: the moving average's reach


@dataclass(frozen=True)
class JerkPeak:
    """The peak of `jerk_mps3` over the metric window and the plant around it."""

    time_s: float
    jerk_mps3: float  # signed
    speed_mps: float  # at the peak
    min_speed_mps: float  # over the span
    command_mps2: tuple[float, float]  # the ACC's command at the start and end of the span
    accel_mps2: tuple[float, float]  # the plant's (min, max) over the span
    brake_bar_max: float
    throttle_max: float
    gears: tuple[int, ...]  # the engaged gears over the span, in order
    event: str  # "hold on", "hold off", "shift" or "driving"
    hold_releases: int  # over the whole run
    creep_rows: int  # rows with throttle below STANDSTILL_MPS, whole run


def _hold(brake_bar: np.ndarray) -> np.ndarray:
    return np.isclose(brake_bar, HOLD_BRAKE_BAR)


def jerk_peak(trace: Trace, settle_s: float = 0.0) -> JerkPeak:
    """The peak jerk of `trace` after `settle_s` (as `acc_metrics`) and what made it."""
    time = trace.time_s
    window = time >= time[0] + settle_s
    if not np.any(window):
        raise ValueError("acc_jerk_peak: no rows after settle_s")
    jerk = jerk_mps3(trace)
    i = int(np.flatnonzero(window)[np.argmax(np.abs(jerk[window]))])
    span = np.abs(time - time[i]) <= SPAN_S + 1e-9
    speed = trace.column("truth/vx_mps")
    brake = np.nan_to_num(trace.column("commands/brake_pressure_bar"))
    throttle = np.nan_to_num(trace.column("commands/throttle"))
    command = trace.column("commands/acceleration_mps2")
    ax = trace.column("truth/ax_mps2")
    gear = trace.column("truth/gear")
    hold = _hold(brake)
    steps = np.diff(hold[span].astype(int))
    gears = tuple(int(g) for k, g in enumerate(gear[span]) if k == 0 or g != gear[span][k - 1])
    if np.any(steps > 0):
        event = "hold on"
    elif np.any(steps < 0):
        event = "hold off"
    elif len(gears) > 1:
        event = "shift"
    else:
        event = "driving"
    rows = np.flatnonzero(span)
    return JerkPeak(
        time_s=float(time[i]),
        jerk_mps3=float(jerk[i]),
        speed_mps=float(speed[i]),
        min_speed_mps=float(np.min(speed[span])),
        command_mps2=(float(command[rows[0]]), float(command[rows[-1]])),
        accel_mps2=(float(np.min(ax[span])), float(np.max(ax[span]))),
        brake_bar_max=float(np.max(brake[span])),
        throttle_max=float(np.max(throttle[span])),
        gears=gears,
        event=event,
        hold_releases=int(np.count_nonzero(np.diff(hold.astype(int)) < 0)),
        creep_rows=int(np.count_nonzero((throttle > 0.0) & (speed < STANDSTILL_MPS))),
    )


def localised(scenario: dict) -> dict:
    """`scenario` with a missing `traffic.lead_trace` taken from this repository's data/."""
    from mjdrive.scenarios.traffic_spec import resolve_path

    traffic = scenario.get("traffic") or {}
    path = str(traffic.get("lead_trace", ""))
    if path and not Path(path).is_file() and "/data/" in path:
        traffic["lead_trace"] = str(resolve_path("data/" + path.split("/data/", 1)[1]))
    return scenario


def rerun_peak(scenario_toml: str) -> tuple[JerkPeak, float]:
    """Run a campaign row again from its resolved scenario: (its peak, its peak_jerk_mps3)."""
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.scenarios.traffic_metrics import acc_metrics

    scenario = localised(tomllib.loads(scenario_toml))
    result = ScenarioRun(scenario).run()
    result.trace.finish()
    settle = float(scenario["metrics"]["settle_s"])
    return jerk_peak(result.trace, settle), acc_metrics(result.trace, scenario)["peak_jerk_mps3"]


def _family(label: str) -> str:
    """The label's family, two-iteration settings (`,s2`) apart (as `--split s2` reads them)."""
    return family_of(label) + ("+s2" if label.endswith(",s2") else "")


def chosen_rows(table, *, controllers=(), windows=(), top: int = 0):
    """(window, label, peak, scenario TOML) of the rows asked for, largest peak first: the
    given controllers/windows (all if none), else the largest of each family; `top` keeps N."""
    keys = tuple(k for k in (FRONT_AXIS, WINDOW_AXIS) if k in table.column_names)
    ids = window_ids(table, keys)
    labels = table.column(CONTROLLER_AXIS).to_pylist()
    peaks = table.column("peak_jerk_mps3").to_pylist()
    tomls = table.column("scenario_toml").to_pylist()
    rows = [(w, lab, p, t) for w, lab, p, t in zip(ids, labels, peaks, tomls, strict=True)
            if p is not None and math.isfinite(p) and (not controllers or lab in controllers)
            and (not windows or w in windows)]  # fmt: skip
    rows.sort(key=lambda r: -r[2])
    if not controllers and not windows:
        best: dict[str, tuple] = {}
        for row in rows:
            best.setdefault(_family(row[1]), row)
        rows = list(best.values())
    return rows[:top] if top > 0 else rows


def _row(window: str, label: str, peak: JerkPeak, again: float, recorded: float) -> str:
    gears = "-".join(str(g) for g in peak.gears)
    return (f"| {window} | `{label}` | {recorded:.2f} / {again:.2f} | {peak.time_s:.2f} s, "
            f"{peak.jerk_mps3:+.2f} | {peak.speed_mps:.2f} (min {peak.min_speed_mps:.2f}) | "
            f"{peak.command_mps2[0]:+.2f} -> {peak.command_mps2[1]:+.2f} | "
            f"{peak.accel_mps2[0]:+.2f} .. {peak.accel_mps2[1]:+.2f} | {peak.brake_bar_max:.1f} | "
            f"{peak.throttle_max:.2f} | {gears} | **{peak.event}** | {peak.hold_releases} / "
            f"{peak.creep_rows} |")  # fmt: skip


HEADER = (
    "| window | setting | peak jerk: campaign / again (m/s^3) | at, signed | speed (m/s) | "
    "command (m/s^2) | plant ax (m/s^2) | brake max (bar) | throttle max | gear | event | "
    "hold releases / creep rows |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> int:
    import pyarrow.parquet as pq

    parser = argparse.ArgumentParser(prog="python -m mjdrive.scenarios.studies.acc_jerk_peak")
    parser.add_argument("folder", type=Path, help="a finished campaign's folder")
    parser.add_argument("--controller", action="append", default=[], metavar="LABEL")
    parser.add_argument("--window", action="append", default=[], metavar="ID")
    parser.add_argument("--top", type=int, default=0, metavar="N")
    args = parser.parse_args(argv)
    path = args.folder / "runs.parquet"
    if not path.is_file():
        print(f"acc_jerk_peak: error: {path}: no campaign table there", file=sys.stderr)
        return 2
    rows = chosen_rows(pq.read_table(path), controllers=tuple(args.controller),
                       windows=tuple(args.window), top=args.top)  # fmt: skip
    if not rows:
        print("acc_jerk_peak: error: no row matches --controller/--window", file=sys.stderr)
        return 2
    print(HEADER)
    for window, label, recorded, text in rows:
        peak, again = rerun_peak(text)
        print(_row(window, label, peak, again, recorded), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
