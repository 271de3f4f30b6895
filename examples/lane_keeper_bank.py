"""Your lane keeper on the banked curve, beside the thesis's RHSC with and without the bank
estimate (R = 1000 m, 6 deg bank, 100 km/h; scenario `lk-bank`, thesis Fig. 3.15/3.19).

    python examples/lane_keeper_bank.py                 # the full 75 s curve
    python examples/lane_keeper_bank.py --duration 20   # shortened

Prints one column of lateral offsets per controller; each run's folder (metrics.json,
report.png, run.toml, recording.rrd with --record) is under --out.
"""

from __future__ import annotations

import argparse

from my_keeper import PidKeeper

import mjdrive

OFFSETS = (
    "offset_mean_m", "offset_std_m", "offset_rms_m", "offset_max_abs_m",
    "offset_ss_mean_m", "offset_ss_std_m", "heading_err_std_deg", "steer_rate_rms_degps",
)  # fmt: skip


def main(argv: list[str] | None = None) -> mjdrive.Comparison:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, metavar="S", help="shorten the runs")
    parser.add_argument("--out", default="runs/examples/lane_keeper_bank")
    parser.add_argument("--record", action="store_true", help="write recording.rrd files")
    args = parser.parse_args(argv)
    comparison = mjdrive.compare(
        "lk-bank",
        {
            "pid": {"lateral": PidKeeper},  # yours: no bank information at all
            "rhsc-bank": {},  # lk-bank as written: RHSC with the dual UKF's bank estimate
            "rhsc-nobank": {"lane_keeper.use_bank_estimate": False},
        },
        out=args.out,
        duration_s=args.duration,
        record=args.record,
    )
    print(comparison.table(OFFSETS))
    print(f"outputs: {comparison.folder}/")
    return comparison


if __name__ == "__main__":
    main()
