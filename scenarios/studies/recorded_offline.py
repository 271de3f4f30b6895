"""Offline mode of `cf-predict-recorded`: every pair of a recorded platoon scored without the
MuJoCo plant. For the pair (ff = vehicle k - 1, f = vehicle k), f and ff move as recorded
(stations from the recorded spacings, `world.recorded_traffic`), a kinematic ego takes the place
of vehicle k + 1 behind f (the constant-time-gap ACC of `world.car_following_laws`), its radar
samples f and ff every 0.2 s with the usual noise and dropouts, and f broadcasts its recorded
future as a V2V plan. `estimation.lead_scoring.score_pair` then scores every predictor; `pool`
joins the pairs. The FHWA platoon's followers were driven by adaptive cruise control (the source
repository is an ACC car-following study), so its numbers are those of ACC followers.

`python -m mjdrive.scenarios.studies.recorded_offline [csv] [duration_s]` prints the table.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjdrive.estimation.lead_scoring import HORIZONS_S, SHORT, PairScore, pool, score_pair
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig, adaptive_config
from mjdrive.scenarios.studies.lead_offline import simulate_string
from mjdrive.vehicle.bus import LeadBroadcast
from mjdrive.world.car_following_laws import ConstantTimeGapAcc
from mjdrive.world.recorded_traffic import RecordedPlatoon, load_recorded_platoon
from mjdrive.world.traffic import RecordedMotion, TrafficVehicle

REPO = Path(__file__).resolve().parents[2]
FHWA = REPO / "data" / "traffic" / "fhwa_acc_platoon_10hz.csv"
ACC_NOTE = "FHWA platoon; its followers were driven by ACC"
BROADCAST_STEP_S, BROADCAST_HORIZON_S = 0.1, 4.0
VARIANTS = {"as printed": LeadUkfConfig(), "adaptive": adaptive_config()}


@dataclass(frozen=True, slots=True)
class RecordedStudy:
    """Per-pair scores (label `f=k/ff=k-1`), their pool and the spacing checks."""

    pairs: tuple[PairScore, ...]
    pooled: PairScore
    spacing_notes: tuple[str, ...]
    duration_s: float


def _broadcast(motion: RecordedMotion, time_s: float, trace_time_s: float, sender: int):
    horizon = BROADCAST_STEP_S * np.arange(round(BROADCAST_HORIZON_S / BROADCAST_STEP_S) + 1)
    at = trace_time_s + horizon
    inside = at <= motion.time_s[-1]
    return LeadBroadcast(
        time_s=time_s, sender_id=sender, horizon_s=horizon[inside],
        speed_mps=np.interp(at[inside], motion.time_s, motion.speed_mps),
        acceleration_mps2=np.interp(at[inside], motion.time_s, motion.accel_mps2),
    )  # fmt: skip


def replay_pair(
    platoon: RecordedPlatoon,
    front_index: int,
    *,
    start_s: float,
    duration_s: float,
    seed: int,
    variants: dict[str, LeadUkfConfig],
    warmup_s: float = 10.0,
) -> dict[str, PairScore]:
    """Score the pair f = vehicle `front_index` (0-based, >= 1), ff = the one ahead of it,
    over the trace window [start_s, start_s + duration_s] (trace times), once per lead-UKF
    configuration in `variants` (one replay, the same radar samples for every variant)."""
    if not 1 <= front_index < platoon.count:
        raise ValueError(f"front_index must be in 1..{platoon.count - 1}, got {front_index}")
    motions = platoon.motions()
    offset = start_s
    ff = TrafficVehicle(1, s_m=0.0, motion=motions[front_index - 1], trace_time_offset_s=offset)
    f = TrafficVehicle(2, s_m=0.0, motion=motions[front_index], trace_time_offset_s=offset)
    law = ConstantTimeGapAcc()
    v0 = f.speed_mps
    gap0 = law.standstill_gap_m + law.time_headway_s * v0
    ego = TrafficVehicle(3, s_m=f.s_m - f.length_m - gap0, speed_mps=v0, law=law)
    run = simulate_string(
        ff=ff, f=f, ego=ego, duration_s=duration_s, rng=np.random.default_rng(seed)
    )
    broadcasts = [
        _broadcast(motions[front_index], s.time_s, s.time_s + offset, sender=2) for s in run.samples
    ]
    label = f"f={front_index + 1}/ff={front_index}"
    return {
        name: score_pair(
            label=label,
            samples=run.samples,
            ego_speed_mps=run.ego_speed_measured_mps,
            truth_time_s=run.time_s,
            truth_speed_mps=run.speed_mps["f"],
            truth_station_m=run.station_f_m,
            broadcasts=broadcasts,
            warmup_s=warmup_s,
            ukf_config=config,
        )  # fmt: skip
        for name, config in variants.items()
    }


def run_study(
    path: str | Path = FHWA,
    *,
    duration_s: float | None = None,
    start_s: float | None = None,
    seed: int = 1,
    variants: dict[str, LeadUkfConfig] | None = None,
) -> dict[str, RecordedStudy]:
    """Every pair of the file over the same window (default: the whole trace), per variant
    (default `VARIANTS`: the ch. 4 filter as printed and the adaptive one)."""
    variants = variants or VARIANTS
    platoon = load_recorded_platoon(path)
    t0 = float(platoon.time_s[0]) if start_s is None else start_s
    dur = duration_s if duration_s is not None else float(platoon.time_s[-1]) - t0 - 0.1
    scores = [
        replay_pair(platoon, k, start_s=t0, duration_s=dur, seed=seed + k, variants=variants)
        for k in range(1, platoon.count)
    ]
    notes = tuple(c.describe() for c in platoon.spacing_checks())
    out = {}
    for name in variants:
        pairs = tuple(s[name] for s in scores)
        out[name] = RecordedStudy(pairs, pool(pairs), notes, dur)
    return out


def format_table(study: RecordedStudy, name: str = "") -> str:
    """Per pair and pooled: MAE (std) of speed and gap error per horizon, reduction vs CA."""
    lines = [f"# {name} lead UKF; {ACC_NOTE}; window {study.duration_s:.0f} s"]
    for score in (*study.pairs, study.pooled):
        for m in score.methods():
            sp = " ".join(
                f"{score.speed_stats(m, h).mean_abs:.3f}({score.speed_stats(m, h).std:.3f})"
                for h in HORIZONS_S
            )
            gp = " ".join(f"{score.gap_stats(m, h).mean_abs:.2f}" for h in HORIZONS_S)
            red = " ".join(f"{score.reduction_pct(m, h):+.1f}" for h in HORIZONS_S)
            lines.append(f"{score.label:>12} {SHORT[m]:>4} v {sp} | gap {gp} | vs CA % {red}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    path = args[0] if args else FHWA
    duration = float(args[1]) if len(args) > 1 else None
    studies = run_study(path, duration_s=duration)
    print("\n".join(next(iter(studies.values())).spacing_notes))
    for name, study in studies.items():
        print(format_table(study, name))


if __name__ == "__main__":
    main()
