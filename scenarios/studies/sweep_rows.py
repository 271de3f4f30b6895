"""Issue 14's campaign rows for `mjdrive reproduce`: robust-est-road, robust-lk-bank and
robust-acc (scenarios/sweeps/*.toml) on the embedded Dask cluster.

Every "ours" is computed from the campaign's own table; `quick` runs each spec's shortened
version (its quick_set and quick_samples). The targets are the issue's: every run completes
and no estimate or command is ever non-finite; the metric distributions are reported.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from mjdrive.scenarios.studies.reproduce import ResultRow


def _campaign(name: str, quick: bool):
    from mjdrive.scenarios.sweep import sweep

    with tempfile.TemporaryDirectory(prefix=f"mjdrive-{name}-") as folder:
        return sweep(name, out=Path(folder) / name, quick=quick)


def _values(table, metric: str, where: dict[str, object] | None = None) -> np.ndarray:
    status = np.array(table.column("status").to_pylist())
    keep = status == "completed"
    for key, value in (where or {}).items():
        keep &= np.array([v == value for v in table.column(key).to_pylist()])
    values = np.asarray(table.column(metric).to_numpy(zero_copy_only=False), dtype=float)[keep]
    return values[np.isfinite(values)]


def _dist(values: np.ndarray, unit: str, *, magnitude: bool = False) -> str:
    if values.size == 0:
        return "no completed run"
    v = np.abs(values) if magnitude else values
    p50, p95 = np.percentile(v, [50.0, 95.0])
    return f"median {p50:.3g} {unit}, p95 {p95:.3g} {unit}, max {v.max():.3g} {unit} (n = {v.size})"


def _health_rows(case: str, result) -> list[ResultRow]:
    s = result.summary
    nonfinite = int(np.nansum(_values(result.table, "nonfinite_count")))
    return [
        ResultRow(
            case,
            "runs completed / ended early / failed",
            "-",
            f"{s['completed']} / {s['ended_early']} / {s['failed']} of {s['runs']} "
            f"({result.wall_time_s:.0f} s wall)",
            "all complete",
            s["completed"] == s["runs"],
        ),
        ResultRow(
            case,
            "non-finite estimate or command samples (all runs)",
            "-",
            str(nonfinite),
            "0",
            nonfinite == 0,
        ),
    ]


def _est_rows(quick: bool) -> list[ResultRow]:
    result = _campaign("robust-est-road", quick)
    case = "robust-est-road (dual UKF; mass, Cf, Cr +/-20 %, noise x0.5-3, biases, seeds)"
    rows = _health_rows(case, result)
    for metric, label in (
        ("grade_err_rms_deg", "grade"),
        ("bank_err_rms_deg", "bank"),
        ("roll_err_rms_deg", "roll"),
    ):
        rows.append(
            ResultRow(
                case,
                f"{label} error RMS over the runs",
                "-",
                _dist(_values(result.table, metric), "deg"),
                "reported",
                None,
            )
        )
    return rows


def _lk_rows(quick: bool) -> list[ResultRow]:
    result = _campaign("robust-lk-bank", quick)
    case = "robust-lk-bank (RHSC; bank 0-8 deg, R 500-2000 m, 60-130 km/h)"
    rows = _health_rows(case, result)
    for label in ("bank estimate", "no bank estimate"):
        values = _values(result.table, "offset_ss_mean_m", {"lane_keeper.use_bank_estimate": label})
        rows.append(
            ResultRow(
                case,
                f"|steady mean offset|, {label}",
                "-",
                _dist(values, "m", magnitude=True),
                "reported",
                None,
            )
        )
    return rows


def _acc_rows(quick: bool) -> list[ResultRow]:
    result = _campaign("robust-acc", quick)
    case = "robust-acc (LQ and NMPC over the 30 s windows of the FHWA platoon trace)"
    rows = _health_rows(case, result)
    for controller in ("acc-lq", "acc-nmpc"):
        where = {"stack.longitudinal": controller}
        for metric, unit in (("gap_err_rms_m", "m"), ("min_time_gap_s", "s")):
            rows.append(
                ResultRow(
                    case,
                    f"{metric}, {controller}",
                    "-",
                    _dist(_values(result.table, metric, where), unit),
                    "reported",
                    None,
                )
            )
    return rows


def reproduction_rows(quick: bool) -> list[ResultRow]:
    return [*_est_rows(quick), *_lk_rows(quick), *_acc_rows(quick)]
