"""`mjdrive reproduce --case acc-pareto`: issue 19's fair comparison, fronts of fuel against
RMS gap error (scenarios/studies/acc_pareto.py) over the 30 s windows of the FHWA platoon
trace, from the campaign `acc-pareto` (scenarios/sweeps/acc-pareto.toml) on the embedded Dask
cluster, with the whole-window bound on the same windows. Quick: the spec's `quick` windows and
settings. Writes docs/figures/acc-pareto.png.

An existing campaign folder is analysed without running anything again:
`python -m mjdrive.scenarios.studies.acc_pareto_rows runs/sweeps/acc-pareto [--no-bound]`.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

from mjdrive.scenarios.studies.acc_pareto import FAMILIES, REFERENCE, Comparison, ParetoStudy
from mjdrive.scenarios.studies.acc_pareto import analyse as analyse_table
from mjdrive.scenarios.studies.acc_rows import THESIS_BRAKING_LEAD_S, THESIS_FUEL_SAVING_PCT
from mjdrive.scenarios.studies.recorded_offline import REPO
from mjdrive.scenarios.studies.reproduce import ResultRow

SPEC = "acc-pareto"
FIGURE = REPO / "docs" / "figures" / "acc-pareto.png"
WORST_WINDOW_PCT = -1.0  # no window more than 1 % worse than the LQ
BOUND_SHARE = 0.5  # at least half of the whole-window bound
SOLVED = "Solve_Succeeded"


def _title(name: str) -> str:
    return FAMILIES[name].title if name in FAMILIES else name


def _front_rows(case: str, study: ParetoStudy) -> list[ResultRow]:
    n = study.campaign.windows_s.size
    rows = []
    for name, front in study.fronts.items():
        vertices = "; ".join(f"{p.label} {p.pooled_gap_m:.2f} m {p.pooled_fuel_g / n:.3f} g"
                             for p in front.vertices)  # fmt: skip
        rows.append(ResultRow(
            case, f"front (pooled RMS gap error, fuel per window), {_title(name)}", "-",
            f"{len(front.vertices)} of {len(front.points)} settings: {vertices}", "reported",
            None,
        ))  # fmt: skip
    dropped = study.campaign.dropped_windows_s
    rows.append(ResultRow(
        case, "reference gap error g* (the LQ default's pooled RMS gap error)", "-",
        f"{study.gap_m:.3f} m over {n} windows"
        + (f"; windows left out (a setting failed): {list(dropped)}" if dropped else ""),
        "reported", None,
    ))  # fmt: skip
    return rows


def _ge(a: float, b: float) -> bool:
    return bool(round(a, 2) >= round(b, 2))


def _comparison_rows(case: str, c: Comparison, bound_pct: float) -> list[ResultRow]:
    title, target = _title(c.family), FAMILIES.get(c.family)
    target_pct = target.target_saving_pct if target else None
    where = f"g* = {c.gap_m:.3f} m" + (" (clipped into both fronts' range)" if c.clipped else "")
    worst_at = float("nan")
    if c.window_saving_pct.size and math.isfinite(c.worst_window_pct):
        worst_at = c.window_starts_s[int(c.window_saving_pct.argmin())]
    n, worse = c.window_saving_pct.size, int((c.window_saving_pct < 0.0).sum())
    vertices = f"vertices {c.nearest[0]} / {c.nearest[1]}"
    half = BOUND_SHARE * bound_pct
    return [
        ResultRow(
            case, f"fuel saving at equal RMS gap error, pooled: {title} vs LQ",
            f"{THESIS_FUEL_SAVING_PCT} % (Table 5.4)",
            f"{c.saving_pct:+.2f} % at {where}; best on the common range {c.best_saving_pct:+.2f} %"
            f" at {c.best_gap_m:.3f} m",
            "reported" if target_pct is None else f">= {target_pct:g} %",
            None if target_pct is None else bool(c.saving_pct >= target_pct),
        ),
        ResultRow(
            case, f"saving against the whole-window bound: {title}", "-",
            f"{c.saving_pct:+.2f} % of the bound's {bound_pct:.2f} %",
            f">= half the bound ({half:.2f} %)", bool(c.saving_pct >= half),
        ),
        ResultRow(
            case, f"per window at g*: worst window, windows worse than LQ: {title}", "-",
            f"worst {c.worst_window_pct:+.2f} % (window at {worst_at:.0f} s); worse in {worse} of "
            f"{n} ({100.0 * c.share_worse:.0f} %)",
            f"no window below {WORST_WINDOW_PCT:g} %", bool(c.worst_window_pct >= WORST_WINDOW_PCT),
        ),
        ResultRow(
            case, f"braking onset lead, median over matched onsets: {title} vs LQ",
            f"{THESIS_BRAKING_LEAD_S} s", f"{c.braking_lead_s:.2f} s ({vertices})",
            f">= {THESIS_BRAKING_LEAD_S} s", bool(c.braking_lead_s >= THESIS_BRAKING_LEAD_S),
        ),
        ResultRow(
            case, f"minimum time gap over the windows: {title} vs LQ", "-",
            f"{c.min_time_gap_s[1]:.2f} vs {c.min_time_gap_s[0]:.2f} s ({vertices})",
            "no lower than the LQ's (to 0.01 s)", _ge(*c.min_time_gap_s[::-1]),
        ),
        ResultRow(
            case, f"peak jerk over the windows: {title} vs LQ", "-",
            f"{c.peak_jerk_mps3[1]:.2f} vs {c.peak_jerk_mps3[0]:.2f} m/s^3 ({vertices})",
            "no higher than the LQ's (to 0.01 m/s^3)", _ge(*c.peak_jerk_mps3),
        ),
    ]  # fmt: skip


def study_rows(case: str, table, *, bound: bool = True, figure: Path | None = None) -> list:
    """The rows of one campaign table (and its figure)."""
    from mjdrive.scenarios.studies.acc_pareto_bound import pooled_bound_pct, window_bounds

    study = analyse_table(table)
    bound_pct, with_bound = math.nan, 0
    rows = _front_rows(case, study)
    if bound:
        bounds = window_bounds(table, FAMILIES[REFERENCE].default, study.campaign.windows_s)
        bound_pct, with_bound = pooled_bound_pct(bounds)
        failed = [f"{b.window_s:.0f} s: {b.status}" for b in bounds if b.status != SOLVED]
        rows.append(ResultRow(
            case, "whole-window fuel bound, pooled (the LQ default's gap error and end state; "
            "NMPC fuel model both sides)", "-",
            f"{bound_pct:.2f} % over {with_bound} of {len(bounds)} windows"
            + (f"; not solved: {'; '.join(failed)}" if failed else ""), "reported", None,
        ))  # fmt: skip
    for comparison in study.comparisons.values():
        rows += _comparison_rows(case, comparison, bound_pct)
    if figure is not None:
        from mjdrive.scenarios.studies.acc_pareto_figure import write_figure

        write_figure(study, figure, title=case.split(" (")[0])
    return rows


def reproduction_rows(quick: bool) -> list[ResultRow]:
    from mjdrive.scenarios.studies.sweep_rows import _health_rows
    from mjdrive.scenarios.sweep import sweep

    with tempfile.TemporaryDirectory(prefix=f"mjdrive-{SPEC}-") as folder:
        result = sweep(SPEC, out=Path(folder) / SPEC, quick=quick)
    windows = len(set(result.table.column("traffic.start_s").to_pylist()))
    case = (f"{SPEC} ({windows} windows of 30 s of the FHWA platoon trace behind car 2; "
            f"mjdrive sweep {SPEC}{' --quick' if quick else ''})")  # fmt: skip
    return [*_health_rows(case, result), *study_rows(case, result.table, figure=FIGURE)]


def main(argv: list[str] | None = None) -> int:
    import pyarrow.parquet as pq

    from mjdrive.scenarios.studies.reproduce import format_results

    args = sys.argv[1:] if argv is None else argv
    if not args or args[0].startswith("-"):
        print("usage: python -m mjdrive.scenarios.studies.acc_pareto_rows CAMPAIGN_DIR "
              "[--no-bound] [--figure PATH]", file=sys.stderr)  # fmt: skip
        return 2
    folder = Path(args[0])
    figure = Path(args[args.index("--figure") + 1]) if "--figure" in args else FIGURE
    table = pq.read_table(folder / "runs.parquet")
    print(format_results(study_rows(str(folder), table, bound="--no-bound" not in args,
                                    figure=figure)))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
