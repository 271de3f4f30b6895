"""Before/after solve time of the economic NMPC on the same inputs (issue 19).

`mjdrive bench acc` times a closed loop on a busy machine, where two code versions never see the
same steps or the same load. This records the gear-selection inputs of the bench window once
(`record`), then replays them open loop through two versions of the economic NMPC in one
process, step by step alternately (`replay`), so both see the same QPs and the same load. It
reports thread-CPU percentiles of a whole step and of the applied candidate's solve, the
fallbacks, and how often the chosen gear and the applied command agree.

    python -m mjdrive.benchmarks.acc_solve_replay record /tmp/calls.pkl
    git -C . archive fd0f321 control | tar -x -C /tmp/before   # the version to compare with
    python -m mjdrive.benchmarks.acc_solve_replay replay /tmp/calls.pkl --before /tmp/before

`--before DIR` holds a `control/` folder of another version; its `acc_economic`, `acc_rti`,
`acc_fuel_eval` (if any), `acc_follower`, `gear_selection` and `fuel_model_plant` are loaded
as a separate package beside the installed ones.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import logging
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mjdrive.benchmarks.bench_acc import WINDOW_S
from mjdrive.models.engine_map import load_engine_map

MODULES = ("fuel_model_plant", "acc_fuel_eval", "acc_rti", "acc_economic", "acc_follower",
           "gear_selection")  # fmt: skip


def record(path: Path, window_s: float) -> None:
    """Run the bench's `acc-economic` window and pickle every `select_gear` call's inputs."""
    import mjdrive.control.acc as acc_module
    from mjdrive.scenarios.comparison import variant
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.runner import ScenarioRun

    calls, select = [], acc_module.select_gear

    def recording(**kwargs):
        calls.append({k: v for k, v in kwargs.items() if k != "follower"})
        return select(**kwargs)

    acc_module.select_gear = recording
    base = resolve_scenario("acc-traffic", [f"duration_s={window_s}"])
    run = ScenarioRun(variant(base, "stack.longitudinal", "acc-economic", "economic"))
    run.run()
    acc = run.longitudinal.acc
    path.write_bytes(pickle.dumps({"calls": calls, "config": acc.config, "params": acc.params}))
    print(f"{len(calls)} gear-selection steps -> {path}")


def _load_before(folder: Path) -> str:
    """Copy another version's modules into a package `acc_before` and import it."""
    pkg = Path(tempfile.mkdtemp()) / "acc_before"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in MODULES:
        src = folder / "control" / f"{name}.py"
        if src.exists():
            text = src.read_text()
            for other in MODULES:
                text = text.replace(f"mjdrive.control.{other} ", f"acc_before.{other} ")
            (pkg / f"{name}.py").write_text(text)
    sys.path.insert(0, str(pkg.parent))
    return "acc_before"


def _build(package: str, config, params):
    mod = {m: importlib.import_module(f"{package}.{m}") for m in
           ("acc_economic", "acc_follower", "gear_selection", "fuel_model_plant")}  # fmt: skip
    engine_map = load_engine_map(params.powertrain)
    fuel = mod["fuel_model_plant"].PlantFuelModel.from_params(params, engine_map)
    nmpc = mod["acc_economic"].EconomicNmpc(config=config.economic, gap=config.gap,
                                            limits=config.limits, fuel_model=fuel,
                                            engine_map=engine_map, lq=config.lq)  # fmt: skip
    return mod["acc_follower"].NmpcFollower(nmpc), mod["gear_selection"].select_gear


def replay(path: Path, before: Path, repeats: int) -> dict[str, dict[str, float]]:
    """Both versions on the recorded steps, alternately; CPU percentiles and agreement."""
    logging.disable(logging.WARNING)  # fallbacks are counted below
    data = pickle.loads(path.read_bytes())
    config, params = data["config"], data["params"]
    gear_cfg = dataclasses.replace(
        config.gear, cost_threshold=config.economic.gear_cost_threshold_g
    )
    sides = {"before": _build(_load_before(before), config, params),
             "after": _build("mjdrive.control", config, params)}  # fmt: skip
    rec = {k: {"step": [], "solve": [], "gear": [], "accel": [], "fallback": 0} for k in sides}
    for _ in range(repeats):
        for follower, _select in sides.values():
            follower.reset()
        for kwargs in data["calls"]:
            for side, (follower, select_gear) in sides.items():
                choice = select_gear(follower=follower, **{**kwargs, "config": gear_cfg})
                d = follower.decide(
                    state=kwargs["state"],
                    lead_accel_mps2=kwargs["lead_accel_mps2"],
                    solve=choice.plan,
                )
                r = rec[side]  # fmt: skip
                r["step"].append(choice.solve_cpu_s)
                r["gear"].append(choice.gear)
                r["accel"].append(d.accel_mps2)
                if d.source == "nmpc":
                    r["solve"].append(choice.plan.solve_cpu_s)
                r["fallback"] += d.source != "nmpc"
    out = {}
    for side, r in rec.items():
        step, solve = np.array(r["step"]) * 1e3, np.array(r["solve"]) * 1e3
        out[side] = {"step_cpu_ms_p50": np.percentile(step, 50),
                     "step_cpu_ms_p99": np.percentile(step, 99),
                     "solve_cpu_ms_p50": np.percentile(solve, 50),
                     "solve_cpu_ms_p99": np.percentile(solve, 99),
                     "fallbacks": r["fallback"], "steps": step.size}  # fmt: skip
    b, a = rec["before"], rec["after"]
    out["agreement"] = {
        "gear_pct": 100.0 * float(np.mean(np.array(b["gear"]) == np.array(a["gear"]))),
        "accel_max_abs_diff": float(np.max(np.abs(np.array(b["accel"]) - np.array(a["accel"])))),
    }
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("calls", type=Path)
    rec.add_argument("--window-s", type=float, default=WINDOW_S)
    rep = sub.add_parser("replay")
    rep.add_argument("calls", type=Path)
    rep.add_argument("--before", type=Path, required=True)
    rep.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    if args.command == "record":
        record(args.calls, args.window_s)
        return
    start = time.perf_counter()
    for side, values in replay(args.calls, args.before, args.repeats).items():
        print(side, " ".join(f"{k} {v:.4g}" for k, v in values.items()))
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
