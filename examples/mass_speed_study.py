"""A parameter study in plain Python: the RHSC with the bank estimate on the banked curve, for
a heavier or lighter car than its nominal model (plant mass only: a model mismatch) at
several speeds. Writes a figure of the lateral offset against speed, one line per mass.

    python examples/mass_speed_study.py
    python examples/mass_speed_study.py --duration 20 --masses 1500 1900 --speeds 80 110
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: the figure goes to a file
import matplotlib.pyplot as plt  # noqa: E402

import mjdrive  # noqa: E402


def main(argv: list[str] | None = None) -> dict[tuple[float, float], mjdrive.Result]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=40.0, metavar="S")
    parser.add_argument("--masses", type=float, nargs="+", default=[1400.0, 1650.0, 1900.0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[80.0, 100.0, 120.0])
    parser.add_argument("--out", default="runs/examples/mass_speed_study")
    args = parser.parse_args(argv)
    base = mjdrive.load_scenario("lk-bank", overrides={"duration_s": args.duration})
    out = Path(args.out)
    results = {}
    for mass in args.masses:
        for speed in args.speeds:
            scenario = base.with_overrides({
                "vehicle.plant_overrides": {"chassis.mass_kg": mass},
                "initial.speed_kph": speed,
                "driver.set_speed_kph": speed,
            })  # fmt: skip
            run = mjdrive.run(scenario, out=out / f"m{mass:.0f}_v{speed:.0f}", record=False)
            results[(mass, speed)] = run
    print(f"{'mass_kg':>8} {'speed_kph':>9} {'offset_rms_m':>12} {'offset_max_abs_m':>16}")
    for (mass, speed), run in results.items():
        m = run.metrics
        print(f"{mass:8.0f} {speed:9.0f} {m['offset_rms_m']:12.3f} {m['offset_max_abs_m']:16.3f}")
    figure, axis = plt.subplots(figsize=(6, 4))
    for mass in args.masses:
        speeds = list(args.speeds)
        axis.plot(speeds, [results[(mass, v)].metrics["offset_rms_m"] for v in speeds],
                  marker="o", label=f"{mass:.0f} kg")  # fmt: skip
    axis.set(xlabel="speed [km/h]", ylabel="lateral offset RMS [m]",
             title=f"RHSC with bank estimate, lk-bank, {args.duration:g} s")  # fmt: skip
    axis.legend(title="plant mass (nominal model: sedan)")
    axis.grid(True, alpha=0.3)
    figure.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    figure.savefig(out / "study.png", dpi=120)
    plt.close(figure)
    print(f"figure: {out / 'study.png'}")
    return results


if __name__ == "__main__":
    main()
