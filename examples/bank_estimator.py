"""Your bank estimator against the dual UKF on the public-road route (scenario `est-road`:
about 400 s at 100 km/h, banked curves, grades, two braking events), scored on the same drive.

    python examples/bank_estimator.py                 # the whole route
    python examples/bank_estimator.py --duration 60   # shortened

Both estimators get the same sensor samples (same seed); the errors are estimate minus truth
after `metrics.settle_s`, in degrees.
"""

from __future__ import annotations

import argparse

from bank_filter import BankFilter

import mjdrive

SCORES = (
    "bank_err_mean_deg", "bank_err_std_deg", "bank_err_rms_deg",
    "roll_err_rms_deg", "bankroll_err_mean_deg", "bankroll_err_std_deg",
)  # fmt: skip


def main(argv: list[str] | None = None) -> mjdrive.Comparison:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, metavar="S", help="shorten the drive")
    parser.add_argument("--out", default="runs/examples/bank_estimator")
    parser.add_argument("--record", action="store_true", help="write recording.rrd files")
    args = parser.parse_args(argv)
    comparison = mjdrive.compare(
        "est-road",
        {"dual-ukf": {}, "bank-filter": {"estimator": BankFilter}},
        out=args.out,
        duration_s=args.duration,
        record=args.record,
    )
    print(comparison.table(SCORES))
    print(f"outputs: {comparison.folder}/")
    return comparison


if __name__ == "__main__":
    main()
