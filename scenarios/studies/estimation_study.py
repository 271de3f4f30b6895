"""The dual-UKF study of issue 5 on the MuJoCo plant: ablations, noise sweep, bias, mismatch.

Every case is a run of the built-in `est-road` scenario (the `public-road` route with the dual
UKF, thesis ch. 2) with `--set` overrides; `quick` shortens each run to `QUICK_DURATION_S`.
The result is a markdown table (`estimation_study.md`) and `estimation_study.json` in `out`.
Cases:

- full dual UKF (thesis Fig. 2.2) with the default sensors, which carry constant biases
  (vehicle/sensor_config.py: ax +0.05, ay -0.04 m/s^2, yaw rate +0.2 deg/s, steering +0.3 deg),
  and the same sensors with those biases removed (noise only);
- ablations: bank and roll lumped in one angle (prior work, §2.1), grade not coupled into the
  lateral filter;
- sensor noise x0.5, x1, x2, x4 (`sensors.noise_scale`, biases removed so the sweep shows noise);
- a constant accelerometer bias added on ax and ay (+0.1 m/s^2 each, on top of the defaults);
- nominal-model mismatch: the estimator's mass, cornering stiffness and CG height +10 %.

`seam` columns: the `public-road` surface has ay spikes of about 1.5 m/s^2 (surface seams on
curves); each case also reports the bank and bank+roll error with +/-1 s around every spike
left out, so their cost is visible.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mjdrive.models.params import load_vehicle
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.outputs import run_scenario
from mjdrive.scenarios.trace import Trace

QUICK_DURATION_S = 60.0
SCENARIO = "est-road"
NO_BIAS = [
    "sensors.overrides.ax.bias=0.0",
    "sensors.overrides.ay.bias=0.0",
    "sensors.overrides.yaw_rate.bias=0.0",
    "sensors.overrides.steering_wheel_angle.bias=0.0",
]
_SEDAN = load_vehicle("sedan")
_NOMINAL = {
    "mass_kg": _SEDAN.chassis.mass_kg,
    "cf": _SEDAN.tire.cornering_stiffness_front_nprad,
    "cr": _SEDAN.tire.cornering_stiffness_rear_nprad,
    "cg_height_m": _SEDAN.chassis.cg_height_m,
}
_TIRE = "vehicle.nominal_overrides.tire.cornering_stiffness"

# name -> (label, overrides)
CASES: dict[str, tuple[str, list[str]]] = {
    "full": ("full dual UKF, default sensors (with biases)", []),
    "full-nobias": ("full dual UKF, default noise, no sensor biases", NO_BIAS),
    "lumped": (
        "ablation: bank + roll lumped (no roll state)",
        ["estimator.config.lumped_bank_roll=true"],
    ),
    "uncoupled": (
        "ablation: grade not coupled (lateral grade = 0)",
        ["estimator.config.couple_grade=false"],
    ),
    "noise-x0.5": ("noise x0.5 (no biases)", [*NO_BIAS, "sensors.noise_scale=0.5"]),
    "noise-x1": ("noise x1 (no biases)", [*NO_BIAS, "sensors.noise_scale=1.0"]),
    "noise-x2": ("noise x2 (no biases)", [*NO_BIAS, "sensors.noise_scale=2.0"]),
    "noise-x4": ("noise x4 (no biases)", [*NO_BIAS, "sensors.noise_scale=4.0"]),
    "accel-bias": (
        "accelerometer bias ax = +0.15, ay = +0.06 m/s^2 (defaults +0.1)",
        ["sensors.overrides.ax.bias=0.15", "sensors.overrides.ay.bias=0.06"],
    ),
    "mass+10": (
        "nominal mass +10 %",
        [f"vehicle.nominal_overrides.chassis.mass_kg={_NOMINAL['mass_kg'] * 1.1:.1f}"],
    ),
    "calpha+10": (
        "nominal cornering stiffness +10 %",
        [
            f"{_TIRE}_front_nprad={_NOMINAL['cf'] * 1.1:.1f}",
            f"{_TIRE}_rear_nprad={_NOMINAL['cr'] * 1.1:.1f}",
        ],
    ),
    "cgh+10": (
        "nominal CG height +10 %",
        [f"vehicle.nominal_overrides.chassis.cg_height_m={_NOMINAL['cg_height_m'] * 1.1:.4f}"],
    ),
}

COLUMNS = (
    "grade_err_mean_deg",
    "grade_err_std_deg",
    "bank_err_mean_deg",
    "bank_err_std_deg",
    "roll_err_std_deg",
    "bankroll_err_mean_deg",
    "bankroll_err_std_deg",
    "bank_err_std_noseam_deg",
    "bankroll_err_std_noseam_deg",
)


@dataclass(frozen=True)
class StudyRow:
    case: str
    label: str
    overrides: list[str]
    completed: bool
    metrics: dict[str, float]


@dataclass(frozen=True)
class StudyReport:
    quick: bool
    duration_s: float
    rows: list[StudyRow]
    markdown: str
    json_path: Path
    markdown_path: Path

    def row(self, case: str) -> StudyRow:
        for r in self.rows:
            if r.case == case:
                return r
        raise KeyError(f"no study case '{case}'; cases: {', '.join(r.case for r in self.rows)}")


def seam_mask(trace: Trace, *, threshold_mps2: float = 0.5, margin_s: float = 1.0) -> np.ndarray:
    """True for rows further than `margin_s` from an ay spike: |ay - its 0.25 s running median|
    above `threshold_mps2` (the default noise is 0.03 m/s^2, manoeuvres change ay far slower)."""
    time = trace.time_s
    ay = trace.column("sensors/ay_mps2")
    if time.size < 3:
        return np.ones_like(time, dtype=bool)
    dt = float(np.median(np.diff(time)))
    half = max(1, round(0.125 / dt))
    padded = np.pad(ay, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    spikes = np.abs(ay - np.nanmedian(windows, axis=1)) > threshold_mps2
    keep = np.ones_like(time, dtype=bool)
    for t in time[spikes]:
        keep &= np.abs(time - t) > margin_s
    return keep


def seam_metrics(trace: Trace, *, settle_s: float) -> dict[str, float]:
    """Bank and bank+roll error statistics without the rows near ay spikes, and the count."""
    time = trace.time_s
    window = time >= time[0] + settle_s
    keep = seam_mask(trace)
    out = {"ay_spike_excluded_fraction": float(1.0 - np.mean(keep[window]))}
    for name, key in (("bank_deg", "bank_err"), ("bank_plus_roll_deg", "bankroll_err")):
        if f"pairs/{name}/estimate" not in trace:
            continue
        error = trace.column(f"pairs/{name}/estimate") - trace.column(f"pairs/{name}/truth")
        values = error[window & keep]
        values = values[np.isfinite(values)]
        if values.size:
            out[f"{key}_mean_noseam_deg"] = float(np.mean(values))
            out[f"{key}_std_noseam_deg"] = float(np.std(values))
    return out


def run_case(
    overrides: Sequence[str], *, quick: bool, folder: Path, scenario: str = SCENARIO
) -> tuple[bool, dict[str, float]]:
    """One run of `scenario` with `overrides`; returns (completed, metrics incl. seam metrics)."""
    extra = [f"duration_s={QUICK_DURATION_S}"] if quick else []
    resolved = resolve_scenario(scenario, [*overrides, *extra])
    outputs = run_scenario(resolved, folder, record=False)
    metrics = dict(outputs.metrics)
    metrics.update(seam_metrics(outputs.trace, settle_s=resolved["metrics"]["settle_s"]))
    return outputs.completed, metrics


def format_table(rows: Sequence[StudyRow]) -> str:
    head = "| case | " + " | ".join(COLUMNS) + " | completed |\n"
    head += "|---" * (len(COLUMNS) + 2) + "|\n"
    lines = []
    for r in rows:
        cells = [_cell(r.metrics.get(c, math.nan), signed="_mean_" in c) for c in COLUMNS]
        done = "yes" if r.completed else "**no (interrupted)**"
        lines.append(f"| {r.label} | " + " | ".join(cells) + f" | {done} |\n")
    return head + "".join(lines)


def _cell(value: float, *, signed: bool) -> str:
    if not math.isfinite(value):
        return "-"
    return f"{value:+.3f}" if signed else f"{value:.3f}"


def run_estimation_study(
    *, quick: bool, out: Path, cases: Sequence[str] | None = None
) -> StudyReport:
    """Run the study cases (all by default) and write `estimation_study.{md,json}` to `out`."""
    names = list(cases) if cases is not None else list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise ValueError(f"unknown study case(s) {unknown}; known: {', '.join(CASES)}")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in names:
        label, overrides = CASES[name]
        completed, metrics = run_case(overrides, quick=quick, folder=out / name)
        rows.append(StudyRow(name, label, list(overrides), completed, metrics))
    duration = QUICK_DURATION_S if quick else resolve_scenario(SCENARIO)["duration_s"]
    table = format_table(rows)
    markdown = (
        f"# Dual UKF study on the plant ({SCENARIO}, {duration:.0f} s per case"
        f"{', quick' if quick else ''})\n\nErrors are estimate minus truth in degrees after "
        "`metrics.settle_s`; `noseam` leaves out +/-1 s around the public-road ay spikes. "
        "Written by `scenarios.estimation_study.run_estimation_study`.\n\n" + table
    )
    md_path, json_path = out / "estimation_study.md", out / "estimation_study.json"
    md_path.write_text(markdown)
    payload = {"quick": quick, "duration_s": duration, "rows": [asdict(r) for r in rows]}
    json_path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    return StudyReport(quick, duration, rows, markdown, json_path, md_path)


def main() -> None:  # pragma: no cover - a convenience entry point
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("runs/estimation-study"))
    parser.add_argument("--case", action="append", choices=list(CASES))
    args = parser.parse_args()
    report = run_estimation_study(quick=args.quick, out=args.out, cases=args.case)
    print(report.markdown)


if __name__ == "__main__":  # pragma: no cover
    main()
