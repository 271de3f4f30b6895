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
# the estimate error reported per scenario: the pair the fault disturbs most
_ERRORS = (
    ("bankroll", "deg", "bank + roll"),
    ("vx", "mps", "vx"),
    ("lead_speed", "mps", "lead speed"),
)


def fault_scenarios() -> list[str]:
    return [name for name in builtin_scenario_names() if name.startswith("fault-")]


def _fmt(value: float | None, unit: str) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.3g} {unit}"


def rows_from_metrics(
    name: str, kind: str, metrics: dict[str, float], *, completed: bool
) -> list[ResultRow]:
    """The rows of one fault run (an interrupted run or a missing metric: not met)."""
    case = f"{name} ({kind})"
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
    for stem, unit, label in _ERRORS:
        key = f"fault_{stem}_err_rms_during_{unit}"
        if key not in metrics:
            continue
        phases = [
            _fmt(get(f"fault_{stem}_err_rms_{phase}_{unit}"), unit)
            for phase in ("before", "during", "after")
        ]
        rows.append(
            ResultRow(
                case, f"{label} error rms before / during / after", THESIS,
                " / ".join(phases), "reported", None,
            )
        )  # fmt: skip
        break
    return rows


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """Run every `fault-*` scenario (whole: they are short) and return its rows."""
    from mjdrive.vehicle.faults import parse_faults

    rows: list[ResultRow] = []
    with tempfile.TemporaryDirectory(prefix="mjdrive-faults-") as tmp:
        for name in fault_scenarios():
            scenario = resolve_scenario(name)
            kind = ", ".join(f.kind for f in parse_faults(scenario["sensors"]["faults"]))
            outputs = run_scenario(scenario, Path(tmp) / name, record=False)
            rows.extend(
                rows_from_metrics(name, kind, dict(outputs.metrics), completed=outputs.completed)
            )
    return rows
