"""Diagnostic (truth, not a configuration): where the speedway's lane-offset peaks happen.

Runs `xodr-speedway` (optionally with --set overrides and a seed), then lists every excursion
beyond a threshold with its station, the road section there (straight / entry / arc / exit, from
the map's curvature and its slope), the side (+ left of the lane centre) and the bank error.
With --true-bank-horizon the keeper's eq. 3.43 bank horizon is the map's superelevation at the
car's true station ahead (what a bank preview on the bus would give; diagnostic only).
Usage: python -m mjdrive.scenarios.studies.speedway_peaks [--seed N] [--threshold M]
[--true-bank-horizon] [--set KEY=VALUE ...]
docs/lane-keeping.md §7.3.
"""

from __future__ import annotations

import argparse

import numpy as np

from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun


def section(road, s: float) -> str:
    """straight / entry / arc / exit from |kappa| and its change along the road."""
    k = abs(float(road.plan_view.curvature(np.array([s]))[0]))
    k2 = abs(float(road.plan_view.curvature(np.array([s + 5.0]))[0]))
    if k < 1e-5:
        return "straight"
    if abs(k2 - k) < 1e-6:
        return "arc"
    return "entry" if k2 > k else "exit"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--threshold", type=float, default=0.7)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--true-bank-horizon", action="store_true")
    args = ap.parse_args()
    overrides = list(args.set) + ([f"seed={args.seed}"] if args.seed is not None else [])
    run = ScenarioRun(resolve_scenario("xodr-speedway", overrides))
    if args.true_bank_horizon:

        def true_bank(self, bank_estimate_rad, sample):  # noqa: ARG001 - the keeper's signature
            truth = run.plant.truth()
            ahead = truth.speed_mps * self._t_mid  # the scheduled step's middles (§7.4)
            return np.asarray(run.road.superelevation.evaluate(truth.station_m + ahead), float)

        LaneKeeper._held_bank = true_bank
    trace = run.run().trace
    s = trace.column("truth/station_m")
    off = trace.column("truth/lateral_offset_m")
    t = trace.time_s
    bank_err = trace.column("pairs/bank_deg/estimate") - trace.column("pairs/bank_deg/truth")
    big = np.abs(off) > args.threshold
    edges = np.flatnonzero(np.diff(np.r_[0, big.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        i = a + int(np.argmax(np.abs(off[a:b])))
        where = f"s = {s[i]:.0f} m ({section(run.road, float(s[i]))})"
        err = bank_err[i]
        print(f"t = {t[i]:.2f} s {where}: offset {off[i]:+.2f} m, bank error {err:+.1f} deg")
    print(f"max |offset| {np.max(np.abs(off)):.3f} m, rms {np.sqrt(np.mean(off**2)):.3f} m")


if __name__ == "__main__":
    main()
