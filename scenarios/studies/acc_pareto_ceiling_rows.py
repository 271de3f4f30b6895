"""Rows of the DP fuel ceiling (scenarios/studies/acc_pareto_ceiling.py) beside the fronts of
`acc-pareto`: the ceiling at g*, the model's check against the plant, the gap from each
family's saving to the ceiling (pooled and per window) and the ceiling's own braking lead.

    python -m mjdrive.scenarios.studies.acc_pareto_ceiling_rows runs/sweeps/acc-pareto-lean \\
        --save runs/sweeps/acc-pareto-lean/ceiling.json      # solve every window (Dask)
    python -m mjdrive.scenarios.studies.acc_pareto_ceiling_rows NEW [NEW2] --merge-into OLD \\
        --load OLD/ceiling.json                               # rows from saved windows
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from mjdrive.control.acc_evaluation import BRAKE_ONSET_MPS2
from mjdrive.scenarios.studies import acc_pareto_ceiling as ceiling
from mjdrive.scenarios.studies.acc_pareto import (
    BOUND_SHARE,
    FAMILIES,
    ONSET_FROM_S,
    REFERENCE,
    ParetoStudy,
)
from mjdrive.scenarios.studies.acc_rows import THESIS_BRAKING_LEAD_S
from mjdrive.scenarios.studies.fuel_bound import LIFT_OFF_MPS2
from mjdrive.scenarios.studies.fuel_bound_dp import DpGrid
from mjdrive.scenarios.studies.reproduce import ResultRow


def _pct(ref: float, new: float) -> float:
    return 100.0 * (ref - new) / ref


def ceiling_rows(case: str, study: ParetoStudy, ceilings: list[ceiling.WindowCeiling]) -> list:
    """The ceiling's rows for `study` (its windows, its g*) from the windows' ceilings."""
    ok = ceiling.solved(ceilings)
    failed = [f"{c.window}: {c.status}" for c in ceilings if c.status != "solved"]
    if not ok:
        return [ResultRow(case, "fuel ceiling (DP, gear free, plant engine map)", "-",
                          f"no window solved: {'; '.join(failed)}", "reported", None)]  # fmt: skip
    g = study.gap_m
    at_g = ceiling.pooled_saving_pct(ok, g)
    own = ceiling.pooled_saving_pct(ok)
    lam = ceiling.pooled_ceiling(ok, g)[1]
    ref_model = sum(c.reference_model_g for c in ok)
    plant = sum(c.reference_plant_g for c in ok)
    fitted = sum(c.reference_model_full_rate_g for c in ok)
    free = sum(c.reference_free_gear_g for c in ok)
    path_fuel = sum(c.path_fuel_g for c in ok)
    path_gap = math.sqrt(np.mean([c.path_gap_rms_m**2 for c in ok]))
    per_window = np.array([c.saving_pct for c in ok])
    model_err = np.array([_pct(c.reference_plant_g, c.reference_model_g) for c in ok])
    grid = DpGrid()
    rows = [
        ResultRow(
            case, "fuel ceiling at g*, pooled: DP over (v, gap error, accel), gear free at every "
            "step, the engine map at the plant-consistent operating point, the LQ default's end "
            "state and the controllers' accel/jerk limits", "-",
            f"{at_g:.2f} % at g* = {g:.3f} m (multiplier {lam:g} g/m^2 s); each window at its own "
            f"LQ gap error {own:.2f} % (per window: median {np.median(per_window):.1f} %, "
            f"{per_window.min():.1f} to {per_window.max():.1f} %); {len(ok)} of "
            f"{len(ceilings)} windows; grid da {grid.accel_step_mps2:g} m/s^2, de "
            f"{grid.gap_step_m:g} m" + (f"; not solved: {'; '.join(failed)}" if failed else ""),
            "reported", None,
        ),
        ResultRow(
            case, "ceiling's model vs the plant's fuel along the LQ runs (truth, 0.2 s, the LQ's "
            "gears): engine map at the model's operating point; the fitted model at the plant rate",
            "-", f"{-_pct(plant, ref_model):+.2f} % pooled ({ref_model:.1f} vs {plant:.1f} g; "
            f"per window {-model_err.max():+.1f} to {-model_err.min():+.1f} %); fitted "
            f"{-_pct(plant, fitted):+.2f} %", "reported", None,
        ),
        ResultRow(
            case, "ceiling's parts: the cheapest gear alone along the LQ's own path; the DP "
            "paths rolled out (achievable on the model: the duality gap)", "-",
            f"gear alone {_pct(ref_model, free):.2f} %; the rolled-out paths "
            f"{_pct(ref_model, path_fuel):.2f} % at {path_gap:.3f} m pooled (the bound at each "
            f"window's own LQ gap error: {own:.2f} %)",
            "reported", None,
        ),
    ]  # fmt: skip
    lead, matched = ceiling.bound_braking_lead(ok)
    lift, lift_matched = ceiling.bound_braking_lead(ok, lift_off=True)
    rows.append(ResultRow(
        case, "braking onset lead of the ceiling's path over the LQ (the same onset rule, "
        f"a < {BRAKE_ONSET_MPS2:g} m/s^2, from {ONSET_FROM_S:g} s into a window, both from the "
        f"0.2 s acceleration); lift-off lead (a < {LIFT_OFF_MPS2:g} m/s^2)",
        f"{THESIS_BRAKING_LEAD_S} s",
        f"braking {lead:.2f} s over {matched} matched onsets; lift-off {lift:.2f} s over "
        f"{lift_matched}", "reported", None,
    ))  # fmt: skip
    by_window = {c.window: c.saving_pct for c in ok}
    for comparison in study.comparisons.values():
        family = FAMILIES.get(comparison.family)
        title = family.title if family else comparison.family
        have = [i for i, w in enumerate(comparison.windows) if w in by_window]
        fam = comparison.window_saving_pct[have]
        cap = np.array([by_window[comparison.windows[i]] for i in have])
        rows.append(ResultRow(
            case, f"front vs ceiling at g*: {title}", "-",
            f"{comparison.saving_pct:+.2f} % of the ceiling's {at_g:.2f} % "
            f"({at_g - comparison.saving_pct:.2f} points left); per window (the ceiling at each "
            f"window's LQ gap error): left median {np.median(cap - fam):.1f} points, "
            f"{int(np.sum(fam > cap))} of {fam.size} windows above their ceiling",
            f">= half the ceiling ({BOUND_SHARE * at_g:.2f} %)",
            bool(comparison.saving_pct >= BOUND_SHARE * at_g),
        ))  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    """Solve (or `--load`) the windows' ceilings of a campaign and print the rows."""
    import argparse

    from mjdrive.scenarios.studies.acc_pareto import analyse
    from mjdrive.scenarios.studies.acc_pareto_venues import load_campaign
    from mjdrive.scenarios.studies.reproduce import format_results

    parser = argparse.ArgumentParser(
        prog="python -m mjdrive.scenarios.studies.acc_pareto_ceiling_rows"
    )
    parser.add_argument("folder", nargs="+", type=Path, help="a finished campaign's folder(s)")
    parser.add_argument("--merge-into", type=Path, action="append", default=[], metavar="OLD")
    parser.add_argument("--save", type=Path, help="write the solved windows' ceilings (JSON)")
    parser.add_argument(
        "--load",
        type=Path,
        action="append",
        default=[],
        help="ceilings saved before (repeatable: a later file's windows replace "
        "an earlier one's); without --windows nothing is solved",
    )
    parser.add_argument(
        "--windows",
        help="solve only these windows (comma-separated ids), on top of what --load gives",
    )
    parser.add_argument("--workers", type=int, help="Dask workers (default: the CPU count)")
    parser.add_argument("--figure", type=Path, help="write the fronts-and-ceiling figure here")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        table, case = load_campaign(args.folder, args.merge_into)
        study = analyse(table)
        known = {c.window: c for path in args.load for c in ceiling.load(path)}
        if args.windows or not args.load:
            chosen = args.windows.split(",") if args.windows else list(study.campaign.windows)
            unknown = [w for w in chosen if w not in study.campaign.windows]
            if unknown:
                raise ValueError(
                    f"--windows: {unknown} are not windows of the campaign "
                    f"(ids like {study.campaign.windows[0]!r})"
                )
            new = ceiling.window_ceilings(
                table, FAMILIES[REFERENCE].default, chosen, workers=args.workers, save_to=args.save
            )
            known.update({c.window: c for c in new})
        ceilings = [known[w] for w in study.campaign.windows if w in known]
    except ValueError as exc:
        parser.error(str(exc))
    if args.figure:
        from mjdrive.scenarios.studies.acc_pareto_ceiling_figure import write_ceiling_figure

        write_ceiling_figure(study, ceilings, args.figure)
    print(format_results(ceiling_rows(case, study, ceilings)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
