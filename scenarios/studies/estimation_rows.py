"""`mjdrive reproduce` rows for the dual UKF (thesis ch. 2, issue 5): est-road grade and bank.

Two runs of the built-in `est-road`: the issue's targets are stated "with default sensor noise",
judged here on the default noise with the sensors' constant biases removed (the issue lists a
constant bias as a study case of its own, and an ay or steering bias is indistinguishable from
bank on these sensors: docs/dual-ukf.md §8, §11); the default sensors *with* their biases
(vehicle/sensor_config.py) are reported beside it against the same targets. The thesis's numbers
are its I-580 drive (§2.7.2: grade 0.09 +/- 0.39 deg, bank + roll 0.08 +/- 0.6 deg).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from mjdrive.scenarios.studies.estimation_study import NO_BIAS, run_case
from mjdrive.scenarios.studies.reproduce import ResultRow

# (metric, quantity, thesis, target text, predicate on the value or None)
_ROWS = (
    ("grade_err_mean_deg", "grade error mean", "0.09 deg (I-580)", "abs(mean) <= 0.05 deg",
     lambda v: abs(v) <= 0.05),
    ("grade_err_std_deg", "grade error std", "0.39 deg", "<= 0.2 deg", lambda v: v <= 0.2),
    ("bankroll_err_mean_deg", "bank + roll error mean", "0.08 deg (I-580)", "-", None),
    ("bankroll_err_std_deg", "bank + roll error std", "0.6 deg", "<= 0.3 deg", lambda v: v <= 0.3),
    ("bank_err_mean_deg", "bank error mean", "- (not measurable on the car)", "-", None),
    ("bank_err_std_deg", "bank error std", "- (not measurable on the car)", "<= 0.3 deg",
     lambda v: v <= 0.3),
    ("roll_err_std_deg", "roll error std", "- (not measurable on the car)", "<= 0.2 deg",
     lambda v: v <= 0.2),
)  # fmt: skip

_RUNS = (
    ("est-road dual UKF, default noise (no sensor biases)", NO_BIAS),
    ("est-road dual UKF, default sensors incl. biases", []),
)


def rows_from_metrics(case: str, metrics: dict[str, float], *, completed: bool) -> list[ResultRow]:
    """The result rows of one run's metrics (a missing metric or an interrupted run: not met)."""
    rows = []
    for key, quantity, thesis, target, ok in _ROWS:
        value = metrics.get(key)
        sign = "+" if "_mean_" in key else ""
        ours = f"{value:{sign}.3f} deg" if value is not None else "missing"
        met = None if ok is None else bool(completed and value is not None and ok(value))
        rows.append(ResultRow(case, quantity, thesis, ours, target, met))
    return rows


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """Run est-road twice (quick: 60 s each) and return the grade / bank / roll rows."""
    rows: list[ResultRow] = []
    with tempfile.TemporaryDirectory(prefix="mjdrive-est-") as tmp:
        for i, (case, overrides) in enumerate(_RUNS):
            completed, metrics = run_case(overrides, quick=quick, folder=Path(tmp) / f"run{i}")
            label = f"{case}{' (quick, 60 s)' if quick else ''}"
            rows.extend(rows_from_metrics(label, metrics, completed=completed))
    return rows
