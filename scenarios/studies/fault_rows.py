"""`mjdrive reproduce` rows for the sensor faults of issue 13: one run of each `fault-*` scenario.

Not a thesis figure (the thesis reports no fault study; its filters ran on a real car, where
sensors drop out, stick and jump). Per scenario: the fault was flagged by the stack, the peak
lateral offset from the fault's start on stayed within the lane (a tyre never reaches a lane
marking, `fault_lane_margin_m`), the offset and estimate errors came back within their
pre-fault band (`fault_recovery_s`, scenarios/fault_metrics.py), and the estimate error during
and after the fault (reported). The scenarios are short (30-45 s), so `quick` runs them whole.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from mjdrive.scenarios.config import builtin_scenario_names, resolve_scenario
from mjdrive.scenarios.outputs import run_scenario
from mjdrive.scenarios.studies.reproduce import ResultRow

THESIS = "- (no fault study in the thesis)"
RECOVERY_TARGET_S = 5.0
# (metric stem, unit key, shown unit, label) of the estimate errors reported
_PAIRS = {
    "bankroll": ("deg", "deg", "bank + roll"),
    "yaw_rate": ("degps", "deg/s", "yaw rate"),
    "vx": ("mps", "m/s", "vx"),
    "lead_speed": ("mps", "m/s", "lead speed"),
}
# the estimates each faulty channel disturbs (others: bank + roll, what the lane keeper uses)
_ERRORS = {
    "yaw_rate": ("yaw_rate", "bankroll"),
    "wheel_speed": ("vx", "bankroll"),
    "radar": ("lead_speed",),
}


def fault_scenarios() -> list[str]:
    return [name for name in builtin_scenario_names() if name.startswith("fault-")]


def _fmt(value: float | None, unit: str) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.3g} {unit}"


def rows_from_metrics(
    name: str, kind: str, channel: str, metrics: dict[str, float], *, completed: bool
) -> list[ResultRow]:
    """The rows of one fault run (an interrupted run or a missing metric: not met)."""
    case = f"{name} ({kind} on {channel})"
    get = metrics.get
    detected = bool(get("fault_detected"))
    delay = _fmt(get("fault_detection_delay_s"), "s")
    rows = [
        ResultRow(
            case, "fault flagged by the stack (delay)", THESIS,
            f"yes ({delay})" if detected else "no", "flagged", completed and detected,
        ),
    ]  # fmt: skip
    peaks = [get(f"fault_offset_max_abs_{phase}_m", math.nan) for phase in ("during", "after")]
    peaks = [p for p in peaks if math.isfinite(p)]
    peak = max(peaks) if peaks else math.nan
    margin = get("fault_lane_margin_m", math.nan)
    rows.append(
        ResultRow(
            case, "peak lateral offset from the fault on", THESIS,
            f"{_fmt(peak, 'm')} (before {_fmt(get('fault_offset_max_abs_before_m'), 'm')})",
            f"<= {_fmt(margin, 'm')} (in lane)",
            bool(completed and peak <= margin and get("fault_in_lane") == 1.0),
        )
    )  # fmt: skip
    recovery = get("fault_recovery_s", math.nan)
    rows.append(
        ResultRow(
            case, "recovery time after the fault", THESIS, _fmt(recovery, "s"),
            f"<= {RECOVERY_TARGET_S:g} s",
            bool(completed and math.isfinite(recovery) and recovery <= RECOVERY_TARGET_S),
        )
    )  # fmt: skip
    for stem in _ERRORS.get(channel, ("bankroll",)):
        unit, shown, label = _PAIRS[stem]
        if f"fault_{stem}_err_rms_during_{unit}" not in metrics:
            continue
        phases = [
            _fmt(get(f"fault_{stem}_err_rms_{phase}_{unit}"), shown)
            for phase in ("before", "during", "after")
        ]
        rows.append(
            ResultRow(
                case, f"{label} estimate error rms before / during / after", THESIS,
                " / ".join(phases), "reported", None,
            )
        )  # fmt: skip
    if "fault_gap_min_m" in metrics:
        rows.append(
            ResultRow(
                case, "smallest gap to the front vehicle from the fault on", THESIS,
                _fmt(get("fault_gap_min_m"), "m"), "reported", None,
            )
        )  # fmt: skip
    return rows


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """Run every `fault-*` scenario (whole: they are short) and return its rows."""
    from mjdrive.vehicle.faults import parse_faults

    rows: list[ResultRow] = []
    with tempfile.TemporaryDirectory(prefix="mjdrive-faults-") as tmp:
        for name in fault_scenarios():
            scenario = resolve_scenario(name)
            fault = parse_faults(scenario["sensors"]["faults"])[0]
            outputs = run_scenario(scenario, Path(tmp) / name, record=False)
            metrics = dict(outputs.metrics)
            rows.extend(
                rows_from_metrics(
                    name, fault.kind, fault.channel, metrics, completed=outputs.completed
                )
            )
    return rows
