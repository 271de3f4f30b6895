"""Where a controller loses fuel against the ceiling, per window (issue 19's diagnosis).

For each probe window of an acc-pareto campaign the LQ default's run and any other labelled
runs (the campaign rows' resolved scenarios, optionally with extra `--set` overrides) are run
again, and the whole-window DP ceiling (`fuel_bound_dp`) is solved against the LQ run. Each
path, the plant's and the ceiling's, is then described by what the ceiling's strategy is made
of (docs/acc-pareto.md, "The ceiling"):

- gear: shifts, seconds in each gear, and the *gear loss*: model fuel in the engaged gear
  minus the model fuel in the cheapest allowed gear along the same path (`min_gear_fuel`);
- wander tracking: RMS acceleration, and the fuel burnt while accelerating (a > 0.1 m/s^2);
- coasting: seconds with the fuel cut off (rate below 1e-3 g/s);
- how the acceleration is spread: seconds holding speed (|a| < 0.1 m/s^2), accelerating
  mildly (0.1-0.6 m/s^2) and in pulses (above 0.6 m/s^2);
- for runs, the plant's own metrics beside: RMS gap error, peak jerk, fallback steps and the
  p99 solve time (`scenarios/traffic_metrics.py`).

It reads finished runs' truth, so it is an evaluation, never a controller.

    python -m mjdrive.scenarios.studies.acc_econ_diagnosis RUNS_DIR [RUNS_DIR ...] \
        --label lq=lq:g0.05,v0.1 --label econ=econ:T1,i1,c10,w0.02 --windows 31,271 \
        [--variant 'new=econ:T1,i1,c10,w0.02|acc.config.economic.x=1'] [--no-ceiling]
    python -m mjdrive.scenarios.studies.acc_econ_diagnosis --speed-price   # the map's g per m/s
"""

from __future__ import annotations

import argparse
import json
import math
import re
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mjdrive.scenarios.studies.acc_pareto import WINDOW_AXIS

PROBE_WINDOWS = ("31", "271", "481", "691", "1201", "1471", "1711", "1951")  # docs/acc.md
ACCEL_MPS2 = 0.1  # "accelerating" above this
PULSE_MPS2 = 0.6  # "a pulse" above this (the ceiling's strategy, docs/acc.md)
CUT_GPS = 1e-3  # "fuel cut off" below this rate
DATA_DIR = Path(__file__).resolve().parents[2] / "data"


@dataclass(frozen=True)
class PathStats:
    """One path (a run's truth at 0.2 s, or the ceiling's optimum) described; fuel in g."""

    label: str
    window: str
    plant_fuel_g: float  # the plant's own fuel (nan for the ceiling's path)
    model_fuel_g: float  # plant-consistent model, the engaged gear (the DP's pricing)
    cheapest_gear_fuel_g: float  # the same path in the cheapest allowed gear at every step
    gap_rms_m: float
    shifts: int
    seconds_in_gear: dict[str, float]
    seconds_in_cheapest: float  # engaged gear == cheapest allowed gear
    accel_rms_mps2: float
    accel_fuel_g: float  # model fuel while a > ACCEL_MPS2
    climb_mps: float  # speed gained in total, sum of Ts max(a, 0) (the net change plus wander)
    cut_s: float  # fuel cut off (model rate below CUT_GPS)
    end_speed_mps: float
    hold_s: float = math.nan  # |a| < ACCEL_MPS2
    mild_accel_s: float = math.nan  # ACCEL_MPS2 < a <= PULSE_MPS2
    pulse_accel_s: float = math.nan  # a > PULSE_MPS2
    # the run's own metrics (nan for the ceiling's path)
    plant_gap_rms_m: float = math.nan
    peak_jerk_mps3: float = math.nan
    fallback_steps: float = math.nan
    solve_ms_p99: float = math.nan

    @property
    def gear_loss_g(self) -> float:
        return self.model_fuel_g - self.cheapest_gear_fuel_g


def path_stats(label, window, *, speed, accel, gears, gap_err, ts, acc, plant_fuel_g=math.nan,
               metrics=None):
    """`PathStats` of a path on the 0.2 s grid (speed N + 1, accel and gears N, gap_err N + 1);
    `metrics` the run's own (`compute_metrics`), if it is a run."""
    from mjdrive.control.fuel_model_plant import PlantFuelModel
    from mjdrive.scenarios.studies.fuel_bound_dp import gear_fuel, min_gear_fuel

    model = PlantFuelModel.from_params(acc.params, acc.nmpc.engine_map)
    v, a, g = np.asarray(speed[:-1], float), np.asarray(accel, float), np.asarray(gears, int)
    own = np.array([float(gear_fuel(model, acc.nmpc.engine_map, v[k], a[k], int(g[k]))[0])
                    for k in range(a.size)])  # fmt: skip
    cheap, which = min_gear_fuel(model, acc.nmpc.engine_map, acc.config.gear, v, a)
    return PathStats(
        label=label, window=window, plant_fuel_g=float(plant_fuel_g),
        model_fuel_g=ts * float(np.sum(own)), cheapest_gear_fuel_g=ts * float(np.sum(cheap)),
        gap_rms_m=float(np.sqrt(np.mean(np.asarray(gap_err[1:]) ** 2))),
        shifts=int(np.sum(np.diff(g) != 0)),
        seconds_in_gear={str(x): ts * float(np.sum(g == x)) for x in sorted(set(g.tolist()))},
        seconds_in_cheapest=ts * float(np.sum(which == g)),
        accel_rms_mps2=float(np.sqrt(np.mean(a**2))),
        accel_fuel_g=ts * float(np.sum(own[a > ACCEL_MPS2])),
        climb_mps=ts * float(np.sum(np.maximum(a, 0.0))),
        cut_s=ts * float(np.sum(own < CUT_GPS)), end_speed_mps=float(speed[-1]),
        hold_s=ts * float(np.sum(np.abs(a) < ACCEL_MPS2)),
        mild_accel_s=ts * float(np.sum((a > ACCEL_MPS2) & (a <= PULSE_MPS2))),
        pulse_accel_s=ts * float(np.sum(a > PULSE_MPS2)),
        **{f: float(m.get(k, math.nan)) for m in [metrics or {}] for f, k in _RUN_METRICS},
    )  # fmt: skip


_RUN_METRICS = (("plant_gap_rms_m", "gap_err_rms_m"), ("peak_jerk_mps3", "peak_jerk_mps3"),
                ("fallback_steps", "acc_fallback_steps"), ("solve_ms_p99", "nmpc_solve_ms_p99"))


def speed_price(acc, speed_mps: float, accel_mps2) -> tuple[np.ndarray, np.ndarray]:
    """(g per m/s gained, gear) accelerating at each `accel_mps2` from `speed_mps`: the
    cheapest gear's fuel rate at a minus its rate cruising, over a (the ceiling's pricing,
    `min_gear_fuel`). Flat in a: a pulse and a spread acceleration buy speed at one price."""
    from mjdrive.control.fuel_model_plant import PlantFuelModel
    from mjdrive.scenarios.studies.fuel_bound_dp import min_gear_fuel

    model = PlantFuelModel.from_params(acc.params, acc.nmpc.engine_map)
    a = np.asarray(accel_mps2, float)
    rate, gear = min_gear_fuel(model, acc.nmpc.engine_map, acc.config.gear,
                               np.full(a.size + 1, speed_mps), np.r_[0.0, a])  # fmt: skip
    return (rate[1:] - rate[0]) / a, gear[1:]


def _print_speed_price() -> None:
    from mjdrive.control.acc import Acc
    from mjdrive.control.acc_config import AccConfig
    from mjdrive.models.engine_map import load_engine_map
    from mjdrive.models.params import load_vehicle

    params = load_vehicle("sedan")
    acc = Acc(params, AccConfig(), "lq", engine_map=load_engine_map(params.powertrain))
    accel = (0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.2)
    print("g per m/s gained (cheapest gear) at a = " + " ".join(f"{a:g}" for a in accel))
    for v in (13.0, 18.0, 22.0):
        price, gear = speed_price(acc, v, accel)
        cells = (f"{x:.2f} ({g})" for x, g in zip(price, gear, strict=True))
        print(f"{v:4.0f} m/s: " + " ".join(cells))


def localised(scenario_toml: str) -> str:
    """A campaign row's scenario with its data files taken from this checkout's data/."""
    return re.sub(r'"[^"]*/data/(traffic/[^"]+)"', lambda m: f'"{DATA_DIR / m.group(1)}"',
                  scenario_toml)  # fmt: skip


def run_window(scenario_toml: str, overrides: tuple[str, ...] = (), setup=None):
    """(trace, the run's Acc, its metrics) of one resolved scenario with `--set` overrides;
    `setup(run)` is called on the built run before it runs (a trace's recorder)."""
    from mjdrive.scenarios.config import override_resolved, parse_override
    from mjdrive.scenarios.metrics import compute_metrics
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.scenarios.traffic_metrics import traffic_metrics

    scenario = tomllib.loads(localised(scenario_toml))
    plain = {}
    for key, value in (parse_override(x) for x in overrides):
        if key.startswith("acc.config."):  # merged into the row's own (nested) acc.config
            *path, last = key.split(".")[2:]
            node = scenario["acc"]["config"]
            for part in path:
                node = node.setdefault(part, {})
            node[last] = value
        else:
            plain[key] = value
    scenario = override_resolved(scenario, plain)
    run = ScenarioRun(scenario)
    if setup is not None:
        setup(run)
    result = run.run()
    metrics = compute_metrics(result.trace, result.scenario, completed=result.completed,
                              wall_time_s=result.wall_time_s,
                              simulated_s=result.simulated_s)  # fmt: skip
    metrics |= traffic_metrics(result.trace, result.scenario)
    return result.trace, run.longitudinal.acc, metrics


def trace_stats(label: str, window: str, trace, acc, metrics: dict) -> PathStats:
    from mjdrive.scenarios.studies.acc_pareto_ceiling import _resampled

    ts = acc.config.nmpc.sample_time_s
    _, speed, gap, _, gear = _resampled(trace, ts)
    err = gap - acc.config.gap.desired_gap_m(speed)
    return path_stats(label, window, speed=speed, accel=np.diff(speed) / ts, gears=gear[:-1],
                      gap_err=err, ts=ts, acc=acc, plant_fuel_g=metrics["fuel_g"],
                      metrics=metrics)  # fmt: skip


def ceiling_stats(window: str, trace, acc) -> PathStats:
    """The DP optimum's path against the LQ run `trace` (its best multiplier)."""
    from mjdrive.control.fuel_model_plant import PlantFuelModel
    from mjdrive.scenarios.studies.acc_pareto_ceiling import _resampled
    from mjdrive.scenarios.studies.fuel_bound_dp import fuel_bound_dp

    cfg, ts = acc.config, acc.config.nmpc.sample_time_s
    model = PlantFuelModel.from_params(acc.params, acc.nmpc.engine_map)
    _, speed, gap, lead, gear = _resampled(trace, ts)
    bound = fuel_bound_dp(speed_mps=speed, gap_m=gap, lead_speed_mps=lead, gear=gear,
                          fuel_model=model, engine_map=acc.nmpc.engine_map, gap=cfg.gap,
                          limits=cfg.limits, gear_config=cfg.gear, sample_time_s=ts)  # fmt: skip
    best = bound.best
    return path_stats("ceiling", window, speed=best.speed_mps, accel=best.accel_mps2,
                      gears=best.gears, gap_err=best.gap_error_m, ts=ts, acc=acc)  # fmt: skip


def _rows(folders: list[Path]) -> list[dict]:
    import pyarrow.parquet as pq

    rows = []
    for folder in folders:
        rows += pq.read_table(folder / "runs.parquet",
                              columns=["controller", WINDOW_AXIS, "scenario_toml"]).to_pylist()
    return rows


def diagnose(folders, labels: dict[str, str], windows, *, variants=None, ceiling=True):
    """PathStats of every (window, label) and, with `ceiling`, the DP optimum's; `labels` maps
    a short name to a campaign label (the first is the LQ reference), `variants` a short name
    to (campaign label, overrides)."""
    rows = _rows([Path(f) for f in folders])
    toml = {(r["controller"], f"{r[WINDOW_AXIS]:g}"): r["scenario_toml"] for r in rows}
    jobs = {name: (lab, ()) for name, lab in labels.items()} | dict(variants or {})
    out = []
    for w in windows:
        for i, (name, (lab, sets)) in enumerate(jobs.items()):
            if (lab, w) not in toml:
                raise ValueError(f"acc_econ_diagnosis: no '{lab}' run for window {w}")
            trace, acc, metrics = run_window(toml[lab, w], sets)
            out.append(trace_stats(name, w, trace, acc, metrics))
            print(_line(out[-1]), flush=True)
            if i == 0 and ceiling:
                out.append(ceiling_stats(w, trace, acc))
                print(_line(out[-1]), flush=True)
    return out


def _line(s: PathStats) -> str:
    gears = " ".join(f"{g}:{t:.1f}" for g, t in s.seconds_in_gear.items())
    return (f"{s.window:>5} {s.label:<10} plant {s.plant_fuel_g:6.2f} model {s.model_fuel_g:6.2f} "
            f"gear-loss {s.gear_loss_g:5.2f} gap {s.gap_rms_m:4.2f} shifts {s.shifts:2d} "
            f"cheapest {s.seconds_in_cheapest:4.1f}s a_rms {s.accel_rms_mps2:4.2f} "
            f"accel-fuel {s.accel_fuel_g:6.2f} climb {s.climb_mps:5.2f} cut {s.cut_s:4.1f}s "
            f"v_end {s.end_speed_mps:5.2f} hold/mild/pulse {s.hold_s:4.1f}/{s.mild_accel_s:4.1f}/"
            f"{s.pulse_accel_s:4.1f}s gap_plant {s.plant_gap_rms_m:4.2f} "
            f"jerk {s.peak_jerk_mps3:5.2f} fb {s.fallback_steps:g} p99 {s.solve_ms_p99:5.2f}ms "
            f"[{gears}]")  # fmt: skip


def summary(stats: list[PathStats]) -> str:
    """Per label, the sums over the windows (a markdown table)."""
    head = ("| path | plant fuel (g) | model fuel (g) | gear loss (g) | shifts | s in cheapest "
            "gear | accel RMS (m/s^2) | fuel while accelerating (g) | speed gained (m/s) | "
            "fuel cut (s) | s holding / mild / pulse | pooled gap (m) | peak jerk (m/s^3) | "
            "fallbacks |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
    lines = [head]
    for label in dict.fromkeys(s.label for s in stats):
        group = [s for s in stats if s.label == label]
        a_rms = math.sqrt(float(np.mean([s.accel_rms_mps2**2 for s in group])))
        lines.append(
            f"| {label} | {sum(s.plant_fuel_g for s in group):.2f} | "
            f"{sum(s.model_fuel_g for s in group):.2f} | {sum(s.gear_loss_g for s in group):.2f} |"
            f" {sum(s.shifts for s in group)} | {sum(s.seconds_in_cheapest for s in group):.0f} |"
            f" {a_rms:.3f} | {sum(s.accel_fuel_g for s in group):.2f} |"
            f" {sum(s.climb_mps for s in group):.1f} |"
            f" {sum(s.cut_s for s in group):.1f} |"
            f" {sum(s.hold_s for s in group):.1f} / {sum(s.mild_accel_s for s in group):.1f} /"
            f" {sum(s.pulse_accel_s for s in group):.1f} |"
            f" {math.sqrt(float(np.mean([s.plant_gap_rms_m**2 for s in group]))):.3f} |"
            f" {max(s.peak_jerk_mps3 for s in group):.2f} |"
            f" {sum(s.fallback_steps for s in group):g} |"
        )  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="acc_econ_diagnosis", description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="*", type=Path, help="campaign output folders (runs.parquet)")
    p.add_argument("--label", action="append", default=[], metavar="NAME=LABEL",
                   help="a campaign label to run, the first the LQ reference")
    p.add_argument("--variant", action="append", default=[], metavar="NAME=LABEL|SET|SET",
                   help="a campaign label's scenario with --set overrides")
    p.add_argument("--windows", default=",".join(PROBE_WINDOWS))
    p.add_argument("--no-ceiling", action="store_true")
    p.add_argument("--save", type=Path, help="write every path's stats as JSON")
    p.add_argument("--speed-price", action="store_true",
                   help="print the map's price of a m/s gained against the acceleration, exit")
    args = p.parse_args(argv)
    if args.speed_price:
        _print_speed_price()
        return 0
    if not args.folders or not args.label:
        p.error("give the campaign folders and at least one --label (the LQ reference first)")
    labels = dict(x.split("=", 1) for x in args.label)
    variants = {}
    for v in args.variant:
        name, rest = v.split("=", 1)
        lab, *sets = rest.split("|")
        variants[name] = (lab, tuple(sets))
    stats = diagnose(args.folders, labels, args.windows.split(","), variants=variants,
                     ceiling=not args.no_ceiling)  # fmt: skip
    print(summary(stats))
    if args.save:
        args.save.write_text(json.dumps([asdict(s) for s in stats], indent=1, allow_nan=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
