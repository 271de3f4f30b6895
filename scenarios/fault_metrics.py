"""Metrics of a run with sensor faults: lane keeping, estimate errors and recovery around the fault.

From the trace only (ground truth is fine here: metrics never feed back). The fault window is
where `faults/active` > 0 (first start to last end); "before" is from `metrics.settle_s` to the
start, "during" the window, "after" from its end to the end of the run. Keys (units in the name):

- `fault_start_s`, `fault_end_s`; `fault_detected` (1 if the stack flagged anything, `detect/any`,
  from the start to 1 s after the end) and `fault_detection_delay_s`;
- `fault_offset_max_abs_{before,during,after}_m`: peak |lateral offset| from the lane centre;
  `fault_lane_margin_m` is how far the centre may move before a tyre touches a lane marking
  (`faults/lane_margin_m`), `fault_in_lane` 1 if the peak after `settle_s` stays within it, and
  `fault_offset_end_abs_m` the offset at the end of the run;
- `fault_<q>_err_rms_{before,during,after}_<unit>` for each estimate/truth pair present (bank +
  roll, grade, vx, yaw rate, the lead's speed);
- `fault_gap_min_m`: the smallest true gap to the front vehicle from the start on (with traffic);
- `fault_recovery_s`: time from the end until the offset and every estimate error are back within
  their band and stay there for `RECOVERY_HOLD_S` (band: the larger of the peak |value| before
  the fault and a floor, `_FLOORS`); NaN and `fault_recovered` = 0 if they never are.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.trace import Trace

RECOVERY_HOLD_S = 2.0
DETECTION_GRACE_S = 1.0
# (pair name, metric stem, unit, band floor)
_PAIRS = (
    ("bank_plus_roll_deg", "bankroll", "deg", 0.3),
    ("grade_deg", "grade", "deg", 0.3),
    ("vx_mps", "vx", "mps", 0.1),
    ("yaw_rate_degps", "yaw_rate", "degps", 0.3),
    ("lead_speed_mps", "lead_speed", "mps", 0.5),
)
_OFFSET_FLOOR_M = 0.1


def _peak(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.max(np.abs(finite))) if finite.size else math.nan


def _rms(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan


def _recovery_s(time: np.ndarray, end_s: float, signals: list[tuple[np.ndarray, float]]) -> float:
    """First time after `end_s` from which every |signal| stays within its band for the hold."""
    after = time >= end_s
    if not np.any(after):
        return math.nan
    inside = np.ones(int(after.sum()), dtype=bool)
    for values, band in signals:
        v = values[after]
        inside &= np.isfinite(v) & (np.abs(v) <= band)
    t = time[after]
    hold = min(RECOVERY_HOLD_S, float(t[-1] - t[0]))
    # index of the first sample of a run of `inside` lasting >= hold (or reaching the end)
    start = None
    for i, ok in enumerate(inside):
        if not ok:
            start = None
            continue
        if start is None:
            start = i
        if t[i] - t[start] >= hold - 1e-9:
            return float(t[start] - end_s)
    return math.nan


def fault_metrics(trace: Trace, scenario: dict) -> dict[str, float]:
    """The keys of the module docstring; empty without faults in the trace."""
    if "faults/active" not in trace or len(trace) < 2:
        return {}
    time = trace.time_s
    active = np.nan_to_num(trace.column("faults/active")) > 0
    if not np.any(active):
        return {}
    start = float(time[np.argmax(active)])
    last = int(np.flatnonzero(active)[-1])
    end = float(time[last + 1]) if last + 1 < time.size else float(time[-1])
    settle = time >= time[0] + scenario["metrics"]["settle_s"]
    before = settle & (time < start)
    during = (time >= start) & (time < end)
    after = time >= end
    out: dict[str, float] = {"fault_start_s": start, "fault_end_s": end}
    detect = np.nan_to_num(trace.column("detect/any")) > 0 if "detect/any" in trace else None
    window = (time >= start) & (time <= end + DETECTION_GRACE_S)
    hits = np.flatnonzero(window & detect) if detect is not None else np.array([], int)
    out["fault_detected"] = 1.0 if hits.size else 0.0
    out["fault_detection_delay_s"] = float(time[hits[0]] - start) if hits.size else math.nan
    offset = trace.column("truth/lateral_offset_m")
    for name, mask in (("before", before), ("during", during), ("after", after)):
        out[f"fault_offset_max_abs_{name}_m"] = _peak(offset[mask])
    margin = float(np.nanmax(trace.column("faults/lane_margin_m")))
    out["fault_lane_margin_m"] = margin
    out["fault_in_lane"] = 1.0 if _peak(offset[settle]) <= margin else 0.0
    out["fault_offset_end_abs_m"] = abs(float(offset[-1]))
    signals = [(offset, max(_peak(offset[before]) if np.any(before) else 0.0, _OFFSET_FLOOR_M))]
    for pair, stem, unit, floor in _PAIRS:
        if f"pairs/{pair}/estimate" not in trace:
            continue
        error = trace.column(f"pairs/{pair}/estimate") - trace.column(f"pairs/{pair}/truth")
        for name, mask in (("before", before), ("during", during), ("after", after)):
            out[f"fault_{stem}_err_rms_{name}_{unit}"] = _rms(error[mask])
        pre = _peak(error[before]) if np.any(before) else math.nan
        signals.append((error, max(pre, floor) if math.isfinite(pre) else floor))
    if "traffic/front_gap_m" in trace:
        gap = trace.column("traffic/front_gap_m")[time >= start]
        gap = gap[np.isfinite(gap)]
        out["fault_gap_min_m"] = float(np.min(gap)) if gap.size else math.nan
    recovery = _recovery_s(time, end, signals)
    out["fault_recovery_s"] = recovery
    out["fault_recovered"] = 1.0 if math.isfinite(recovery) else 0.0
    return out
