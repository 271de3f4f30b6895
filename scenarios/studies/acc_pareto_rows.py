"""`mjdrive reproduce --case acc-pareto`: issue 19's fair comparison, fronts of fuel against
RMS gap error (scenarios/studies/acc_pareto.py) over the 30 s windows of the FHWA platoon
trace, from the campaign `acc-pareto` (scenarios/sweeps/acc-pareto.toml) on the embedded Dask
cluster, with the whole-window bound on the same windows. Quick: the spec's `quick` windows and
settings behind car 2; full: also behind the followers cars 3-5 and the HWFET cycle
(scenarios/studies/acc_pareto_venues.py), whose rows are reported (the issue's targets are the
platoon trace's). Writes docs/figures/acc-pareto.png (and acc-pareto-VENUE.png).

    python -m mjdrive.scenarios.studies.acc_pareto_rows runs/sweeps/acc-pareto  # a finished one
    python -m mjdrive.scenarios.studies.acc_pareto_rows --run hwfet [--quick] [--out DIR]
    python -m mjdrive.scenarios.studies.acc_pareto_rows NEW [NEW2] --merge-into OLD [--split s2]
        # NEW's parts are one campaign; its families replace OLD's, the rest is OLD's
"""

from __future__ import annotations

import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from mjdrive.scenarios.studies.acc_pareto import (
    BOUND_SHARE,
    FAMILIES,
    REFERENCE,
    WINDOW_AXIS,
    Comparison,
    ParetoStudy,
    split_suffix,
    window_ids,
)
from mjdrive.scenarios.studies.acc_pareto import analyse as analyse_table
from mjdrive.scenarios.studies.acc_pareto_venues import (
    FRONT_AXIS,
    SPEC,
    VENUES,
    Venue,
    load_campaign,
    venue_spec,
)
from mjdrive.scenarios.studies.acc_rows import THESIS_BRAKING_LEAD_S, THESIS_FUEL_SAVING_PCT
from mjdrive.scenarios.studies.recorded_offline import REPO
from mjdrive.scenarios.studies.reproduce import ResultRow

FIGURE = REPO / "docs" / "figures" / "acc-pareto.png"
WORST_WINDOW_PCT = -1.0  # no window more than 1 % worse than the LQ
SOLVED = "Solve_Succeeded"


def _title(name: str) -> str:
    return FAMILIES[name].title if name in FAMILIES else name


def _front_rows(case: str, study: ParetoStudy) -> list[ResultRow]:
    n = len(study.campaign.windows)
    rows = []
    for name, front in study.fronts.items():
        vertices = "; ".join(f"{p.label} {p.pooled_gap_m:.2f} m {p.pooled_fuel_g / n:.3f} g"
                             for p in front.vertices)  # fmt: skip
        rows.append(ResultRow(
            case, f"front (pooled RMS gap error, fuel per window), {_title(name)}", "-",
            f"{len(front.vertices)} of {len(front.points)} settings: {vertices}", "reported",
            None,
        ))  # fmt: skip
    dropped = study.campaign.dropped_windows
    rows.append(ResultRow(
        case, "reference gap error g* (the LQ default's pooled RMS gap error)", "-",
        f"{study.gap_m:.3f} m over {n} windows"
        + (f"; left out (a setting failed or has no row): {list(dropped)}" if dropped else ""),
        "reported", None,
    ))  # fmt: skip
    return rows


def _ge(a: float, b: float) -> bool:
    return bool(round(a, 2) >= round(b, 2))


def _comparison_rows(case: str, c: Comparison, bound_pct: float | None) -> list[ResultRow]:
    """The issue's target rows of one family against the reference (the bound row only when
    the bound was computed)."""
    title, target = _title(c.family), FAMILIES.get(c.family)
    target_pct = target.target_saving_pct if target else None
    where = f"g* = {c.gap_m:.3f} m" + (" (clipped into both fronts' range)" if c.clipped else "")
    worst_at = "-"
    if c.windows and math.isfinite(c.worst_window_pct):
        worst_at = c.windows[int(c.window_saving_pct.argmin())]
    n, worse = c.window_saving_pct.size, int((c.window_saving_pct < 0.0).sum())
    vertices = f"vertices {c.nearest[0]} / {c.nearest[1]}"
    half = BOUND_SHARE * (math.nan if bound_pct is None else bound_pct)
    rows = [
        ResultRow(
            case, f"fuel saving at equal RMS gap error, pooled: {title} vs LQ",
            f"{THESIS_FUEL_SAVING_PCT} % (Table 5.4)",
            f"{c.saving_pct:+.2f} % at {where}; best on the common range {c.best_saving_pct:+.2f} %"
            f" at {c.best_gap_m:.3f} m",
            "reported" if target_pct is None else f">= {target_pct:g} %",
            None if target_pct is None else bool(c.saving_pct >= target_pct),
        ),
        ResultRow(
            case, f"saving against the whole-window bound (LQ's gears, five-term fit): {title}",
            "-", f"{c.saving_pct:+.2f} % of the bound's {2.0 * half:.2f} % (half: {half:.2f} %)",
            "reported (no bound for a controller that picks its gear: the target is checked "
            "against the ceiling, 'front vs ceiling')", None,
        ),
        ResultRow(
            case, f"per window at g*: worst window, windows worse than LQ: {title}", "-",
            f"worst {c.worst_window_pct:+.2f} % (window {worst_at}); worse in {worse} of "
            f"{n} ({100.0 * c.share_worse:.0f} %)",
            f"no window below {WORST_WINDOW_PCT:g} %", bool(c.worst_window_pct >= WORST_WINDOW_PCT),
        ),
        ResultRow(
            case, f"braking onset lead, median over matched onsets: {title} vs LQ",
            f"{THESIS_BRAKING_LEAD_S} s",
            f"{c.braking_lead_s:.2f} s over {c.braking_matches} matched onsets ({vertices})",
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
    return rows if bound_pct is not None else [rows[0], *rows[2:]]


def _reported(row: ResultRow) -> ResultRow:
    """A row whose target is the platoon trace's: reported here."""
    if row.met is None:
        return row
    return replace(row, target=f"reported ({row.target} on the platoon trace)", met=None)


def study_rows(
    case: str,
    table,
    *,
    bound: bool = True,
    figure: Path | None = None,
    targets: bool = True,
    window_keys: tuple[str, ...] | None = None,
) -> list[ResultRow]:
    """The rows of one campaign table (and its figure); a window is one value of
    `window_keys` (default: the start time, and the front car where the table has it)."""
    from mjdrive.scenarios.studies.acc_pareto_bound import pooled_bound_pct, window_bounds

    window_keys = window_keys or _window_keys(table)
    study = analyse_table(table, window_keys=window_keys)
    bound_pct = None
    rows = _front_rows(case, study)
    if bound:
        windows = study.campaign.windows
        bounds = window_bounds(table, FAMILIES[REFERENCE].default, windows, window_keys)
        bound_pct, with_bound = pooled_bound_pct(bounds)
        failed = [f"{b.window}: {b.status}" for b in bounds if b.status != SOLVED]
        rows.append(ResultRow(
            case, "whole-window fuel bound, pooled (the LQ default's gap error and end state; "
            "NMPC fuel model both sides)", "-",
            f"{bound_pct:.2f} % over {with_bound} of {len(bounds)} windows"
            + (f"; not solved: {'; '.join(failed)}" if failed else ""), "reported", None,
        ))  # fmt: skip
    for comparison in study.comparisons.values():
        rows += _comparison_rows(case, comparison, bound_pct)
    if bound:  # the ceiling: gear free, the plant's engine map (acc_pareto_ceiling_rows)
        from mjdrive.scenarios.studies.acc_pareto_ceiling import window_ceilings
        from mjdrive.scenarios.studies.acc_pareto_ceiling_rows import ceiling_rows

        ceilings = window_ceilings(table, FAMILIES[REFERENCE].default, study.campaign.windows,
                                   window_keys)  # fmt: skip
        rows += ceiling_rows(case, study, ceilings)
    if figure is not None:
        from mjdrive.scenarios.studies.acc_pareto_figure import write_figure

        write_figure(study, figure, title=case.split(" (")[0])
    return rows if targets else [_reported(r) for r in rows]


def venue_rows(
    venue: Venue,
    quick: bool,
    *,
    out: Path | None = None,
    controllers: tuple[str, ...] = (),
    every: int = 1,
    bound: bool = True,
    figure: Path | None = None,
    split: tuple[str, ...] = (),
) -> list[ResultRow]:
    """Run `venue`'s campaign (in `out`, else a temporary folder) and report it; `controllers`
    and `every` cut it to some settings and every n-th window (`venue_spec`), `bound=False`
    skips the whole-window bound and the ceiling; `figure` replaces the venue's figure path
    (docs/figures/), `split` reads labels ending in ',SUFFIX' as families of their own."""
    from mjdrive.scenarios.studies.sweep_rows import _health_rows
    from mjdrive.scenarios.sweep import sweep

    spec = venue_spec(venue, quick=quick, controllers=controllers, every=every)
    with tempfile.TemporaryDirectory(prefix=f"mjdrive-{spec.name}-") as folder:
        result = sweep(spec, out=out or Path(folder) / spec.name)
    n = len(set(window_ids(result.table, venue.window_keys)))
    subset = f", {len(controllers)} settings" if controllers else ""
    case = f"{spec.name} ({n} {venue.where}{subset}; {_command(venue, quick)})"
    if figure is None:
        figure = FIGURE if venue.name == "platoon" else FIGURE.with_name(f"{spec.name}.png")
    table = result.table
    for suffix in split:
        table = split_suffix(table, suffix)
    rows = study_rows(case, table, bound=bound, figure=figure, targets=venue.targets,
                      window_keys=venue.window_keys)  # fmt: skip
    return [*_health_rows(case, result), *rows]


def _window_keys(table) -> tuple[str, ...]:
    return (FRONT_AXIS, WINDOW_AXIS) if FRONT_AXIS in table.column_names else (WINDOW_AXIS,)


def savings_at(table, gap_m: float) -> str:
    """Every family against the reference at one pooled gap error `gap_m` (clipped into
    both fronts' range, as at g*): a markdown table, for fronts that end before g*."""
    from mjdrive.scenarios.studies.acc_pareto import compare

    study = analyse_table(table, window_keys=_window_keys(table))
    ref, windows = study.fronts[REFERENCE], study.campaign.windows
    lines = [f"| family | saving at {gap_m:.3f} m | read at (m) | windows worse (> 1 %) | worst |",
             "|---|---|---|---|---|"]  # fmt: skip
    for name, front in study.fronts.items():
        if name == REFERENCE:
            continue
        c = compare(ref, front, gap_m, windows)
        if not math.isfinite(c.saving_pct):
            lines.append(f"| {name} | no overlap | - | - | - |")
            continue
        w = c.window_saving_pct
        worst = c.windows[int(np.argmin(w))] if c.windows else "-"
        lines.append(f"| {name} | {c.saving_pct:+.2f} % | {c.gap_m:.3f} | "
                     f"{int(np.sum(w < 0))} ({int(np.sum(w < WORST_WINDOW_PCT))}) | "
                     f"{c.worst_window_pct:+.2f} % ({worst}) |")  # fmt: skip
    return "\n".join(lines)


def _command(venue: Venue, quick: bool) -> str:
    flag = " --quick" if quick else ""
    if venue.name == "platoon":
        return f"mjdrive sweep {SPEC}{flag}"
    return f"python -m mjdrive.scenarios.studies.acc_pareto_rows --run {venue.name}{flag}"


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """Quick: the platoon windows of the spec's quick version; full: every venue."""
    venues = [VENUES["platoon"]] if quick else list(VENUES.values())
    return [row for venue in venues for row in venue_rows(venue, quick)]


def main(argv: list[str] | None = None) -> int:
    """Analyse a campaign folder, or run a venue's campaign (`--run`) and analyse it."""
    import argparse

    from mjdrive.scenarios.studies.reproduce import format_results

    parser = argparse.ArgumentParser(prog="python -m mjdrive.scenarios.studies.acc_pareto_rows")
    parser.add_argument("folder", nargs="*", type=Path,
                        help="a finished campaign's folder (several: the parts of one campaign)")
    parser.add_argument("--run", choices=list(VENUES), help="run this venue's campaign first")
    parser.add_argument("--out", type=Path, help="--run: the campaign folder (default: temp)")
    parser.add_argument("--quick", action="store_true", help="--run: the quick version")
    parser.add_argument("--controller", action="append", default=[], metavar="LABEL",
                        help="--run: only this setting of the spec's controller axis "
                        "(repeatable; default: all)")
    parser.add_argument("--every", type=int, default=1, metavar="N",
                        help="--run: every N-th window of the venue's grid (default 1)")
    parser.add_argument("--no-bound", action="store_true", help="skip the whole-window bound")
    parser.add_argument("--figure", type=Path, help=f"figure path (default {FIGURE}; "
                        "--run of another venue: its name there)")
    parser.add_argument("--merge-into", type=Path, action="append", default=[], metavar="OLD",
                        help="an earlier campaign on the same windows: its rows of the families "
                        "the folder does not have are analysed with it (repeatable)")
    parser.add_argument("--at", type=float, action="append", default=[], metavar="GAP_M",
                        help="also every family at this pooled RMS gap error (repeatable)")
    parser.add_argument("--split", action="append", default=[], metavar="SUFFIX",
                        help="labels ending in ',SUFFIX' as a family of their own, "
                        "FAMILY+SUFFIX (repeatable)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.at and (args.run or not args.folder):
        parser.error("--at reads a finished campaign's folders (not with --run)")
    if args.run:
        try:
            venue_spec(VENUES[args.run], quick=args.quick, controllers=tuple(args.controller),
                       every=args.every)  # fmt: skip
        except ValueError as exc:
            parser.error(str(exc))
        alone = not args.controller or any(c.startswith(f"{REFERENCE}:") for c in args.controller)
        if not alone and not args.out:
            parser.error(f"--controller without a '{REFERENCE}:' setting: the campaign cannot be "
                         "analysed on its own; give --out DIR to keep its runs, then analyse "
                         "DIR with a folder that has them (acc_pareto_rows DIR OTHER)")  # fmt: skip
        try:
            rows = venue_rows(VENUES[args.run], args.quick, out=args.out,
                              controllers=tuple(args.controller), every=args.every,
                              bound=not args.no_bound, figure=args.figure,
                              split=tuple(args.split))  # fmt: skip
        except ValueError as exc:
            if alone:
                raise
            print(f"acc_pareto_rows: the runs are in {args.out}; not analysed: {exc}. "
                  f"Analyse them with a folder that has the '{REFERENCE}:' settings: "
                  f"acc_pareto_rows {args.out} OTHER")  # fmt: skip
            return 0
    elif args.folder:
        try:
            table, case = load_campaign(args.folder, args.merge_into)
            for suffix in args.split:
                table = split_suffix(table, suffix)
        except ValueError as exc:
            parser.error(str(exc))
        rows = study_rows(case, table, bound=not args.no_bound,
                          figure=args.figure or FIGURE)  # fmt: skip
    else:
        parser.error("give a campaign folder or --run VENUE")
    print(format_results(rows))
    for gap_m in args.at:
        print(savings_at(table, gap_m))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
