"""Does each SQP iteration of the economic NMPC lower the plan's true cost? (issue 19)

For probe windows of an acc-pareto campaign, a labelled economic setting (optionally with
`--set` overrides, as `acc_econ_diagnosis --variant`) is run again with the controller's
recorder on (`EconomicNmpc.sqp_trace`): at every gear step, for every gear candidate, the true
cost (`EconomicNmpc._plan_costs`: the fuel model itself, comfort, corridor, terminal; not the
convexified QP model) of the plan the iteration starts from and after each iteration, and the
gear the selection would pick (sec. 5.3.3's rule with its hysteresis) from the plans of each
iteration. Recording changes no plan (it only evaluates costs), so the runs are the setting's.

    python -m mjdrive.scenarios.studies.acc_econ_sqp_trace RUNS_DIR [RUNS_DIR ...] \
        --variant 's3=econ-w:T1,i0.5,c5,w0.02|acc.config.economic.sqp_iterations=3' \
        [--windows 31,271] [--save trace.json]

It reads finished runs' truth only for the plant fuel and gap error beside, so it is an
evaluation, never a controller.
"""

from __future__ import annotations

import argparse
import json
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from mjdrive.control.acc_economic import COST_TOL_G
from mjdrive.scenarios.studies.acc_econ_diagnosis import (
    PROBE_WINDOWS,
    _rows,
    run_window,
    trace_stats,
)
from mjdrive.scenarios.studies.acc_pareto import WINDOW_AXIS

RISE_G = COST_TOL_G  # a true cost counts as risen above this (g), as the line search counts


@contextmanager
def gear_choices_recorded(trace: list[dict]):
    """While active, every `select_gear` of the ACC tags the trace record its candidates'
    solve appended with the engaged gear (`keep`), the hysteresis and the gear chosen."""
    import mjdrive.control.acc as acc_module

    original = acc_module.select_gear

    def recorded(**kwargs):
        before = len(trace)
        choice = original(**kwargs)
        if len(trace) > before:
            trace[-1].update(keep=kwargs["gear"], chosen=choice.gear,
                             threshold=kwargs["config"].cost_threshold)  # fmt: skip
        return choice

    acc_module.select_gear = recorded
    try:
        yield
    finally:
        acc_module.select_gear = original


def choose(costs: dict, keep, threshold: float):
    """The gear `select_gear` picks from these costs: the cheapest other candidate if it is
    cheaper than keeping by more than `threshold`, else keep (sec. 5.3.3)."""
    if keep not in costs or not math.isfinite(costs[keep]):
        return None
    best, best_delta = keep, -threshold
    for g, c in costs.items():
        if g != keep and math.isfinite(c) and c - costs[keep] < best_delta:
            best, best_delta = g, c - costs[keep]
    return best


def iteration_stats(records: list[dict]) -> dict:
    """Per iteration k = 1..K over every candidate of every step: how often the QP's full
    step raised the true cost, by how much, how often the step was shortened or refused;
    the same for the applied gear; and how often the gear chosen from iteration k's plans
    differs from the one chosen from the last iteration's."""
    depth = max((len(r["iters"]) for r in records), default=0)
    out: dict = {"steps": len(records), "iterations": []}
    last = [_choice_after(r, len(r["iters"])) for r in records]
    for k in range(depth):
        rises, changes, applied_rises = [], [], []
        short = refused = n = flips = compared = 0
        for r, final in zip(records, last, strict=True):
            if len(r["iters"]) <= k:
                continue
            it = r["iters"][k]
            before = r["iters"][k - 1]["taken"] if k else r["start"]
            for g, full in it["full"].items():
                n += 1
                d = full - before[g]
                changes.append(d)
                if d > RISE_G:
                    rises.append(d)
                    if g == r.get("chosen"):
                        applied_rises.append(d)
                short += 0.0 < it["alpha"][g] < 1.0
                refused += it["alpha"][g] == 0.0
            if k + 1 < len(r["iters"]) and final is not None:
                compared += 1
                flips += _choice_after(r, k + 1) != final
        out["iterations"].append({
            "iteration": k + 1, "candidates": n, "raised": len(rises),
            "raised_share": len(rises) / max(n, 1),
            "rise_mean_g": float(np.mean(rises)) if rises else 0.0,
            "rise_max_g": float(np.max(rises)) if rises else 0.0,
            "rise_sum_g": float(np.sum(rises)),
            "change_median_g": float(np.median(changes)) if changes else 0.0,
            "applied_raised": len(applied_rises),
            "applied_rise_sum_g": float(np.sum(applied_rises)),
            "shortened": int(short), "refused": int(refused),
            "choice_differs_from_last": flips, "choices_compared": compared,
        })  # fmt: skip
    return out


def _choice_after(record: dict, k: int):
    """The gear chosen from the plans after k iterations (k = 0: the plans it started from)."""
    if "keep" not in record:
        return None
    costs = record["iters"][k - 1]["taken"] if k else record["start"]
    return choose(dict(costs), record["keep"], record["threshold"])


def trace_windows(folders, variants: dict[str, tuple[str, tuple[str, ...]]], windows, save=None):
    """Per variant name: the run stats per window and the iteration stats over all steps;
    with `save` (a path) written as JSON after each variant."""
    rows = _rows([Path(f) for f in folders])
    toml = {(r["controller"], f"{r[WINDOW_AXIS]:g}"): r["scenario_toml"] for r in rows}
    out = {}
    for name, (label, sets) in variants.items():
        records, runs = [], []
        for w in windows:
            if (label, w) not in toml:
                raise ValueError(f"acc_econ_sqp_trace: no '{label}' run for window {w}")
            trace: list[dict] = []

            def setup(run, trace=trace):
                run.longitudinal.acc.economic.sqp_trace = trace

            with gear_choices_recorded(trace):
                result_trace, acc, metrics = run_window(toml[label, w], sets, setup)
            s = trace_stats(name, w, result_trace, acc, metrics)
            runs.append({"window": w, "plant_fuel_g": s.plant_fuel_g,
                         "gap_rms_m": s.plant_gap_rms_m, "shifts": s.shifts})  # fmt: skip
            records += trace
            one = " ".join(f"{i['raised']}/{i['candidates']} ({i['shortened']}s {i['refused']}r)"
                           for i in iteration_stats(trace)["iterations"])  # fmt: skip
            print(f"{name:>8} {w:>5} fuel {s.plant_fuel_g:6.2f} g gap {s.plant_gap_rms_m:4.2f} m "
                  f"shifts {s.shifts:2d} raised/iteration {one}", flush=True)  # fmt: skip
        out[name] = {"runs": runs, "stats": iteration_stats(records)}
        print(summary({name: out[name]}), flush=True)
        if save is not None:
            save.write_text(json.dumps(out, indent=1, default=str))
    return out


def summary(result: dict) -> str:
    """A markdown table: per variant and iteration, the sums over windows and steps."""
    lines = ["| variant | fuel (g) | pooled gap (m) | shifts | iteration | candidate steps | "
             "full step raised the true cost | mean / max rise (g) | sum of rises (g) | "
             "median change (g) | applied gear raised (sum g) | shortened / refused | "
             "gear choice differs from the last iteration's |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, res in result.items():
        runs = res["runs"]
        fuel = sum(r["plant_fuel_g"] for r in runs)
        gap = math.sqrt(float(np.mean([r["gap_rms_m"] ** 2 for r in runs])))
        shifts = sum(r["shifts"] for r in runs)
        for i in res["stats"]["iterations"]:
            flips = (f"{i['choice_differs_from_last']} / {i['choices_compared']}"
                     if i["choices_compared"] else "-")  # fmt: skip
            lines.append(
                f"| {name} | {fuel:.2f} | {gap:.3f} | {shifts} | {i['iteration']} | "
                f"{i['candidates']} | {i['raised']} ({100 * i['raised_share']:.1f} %) | "
                f"{i['rise_mean_g']:.3f} / {i['rise_max_g']:.2f} | {i['rise_sum_g']:.2f} | "
                f"{i['change_median_g']:+.4f} | {i['applied_raised']} "
                f"({i['applied_rise_sum_g']:.2f}) | {i['shortened']} / {i['refused']} | {flips} |"
            )  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="acc_econ_sqp_trace", description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="+", type=Path, help="campaign output folders (runs.parquet)")
    p.add_argument(
        "--variant",
        action="append",
        required=True,
        metavar="NAME=LABEL|SET|SET",
        help="an economic campaign label's scenario with --set overrides",
    )
    p.add_argument("--windows", default=",".join(PROBE_WINDOWS))
    p.add_argument("--save", type=Path, help="write the per-window runs and the stats as JSON")
    args = p.parse_args(argv)
    variants = {}
    for v in args.variant:
        if "=" not in v:
            p.error(f"--variant must be NAME=LABEL|SET|..., got {v!r}")
        name, rest = v.split("=", 1)
        label, *sets = rest.split("|")
        variants[name] = (label, tuple(sets))
    result = trace_windows(args.folders, variants, args.windows.split(","), args.save)
    print(summary(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
