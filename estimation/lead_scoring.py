"""Side-by-side scoring of front-vehicle predictors on one replayed pair, and pooling over pairs.

Every predictor sees only the radar samples, the measured ego speed and, for the V2V plan, the
front vehicle's broadcast: constant speed (eq. 4.2), constant acceleration (eq. 4.1), the
thesis's car-following model with the aggressivity UKF (Steps A-D, `estimation.lead_prediction`),
IDM with its parameters fitted online (`estimation.lead_idm`) and, where f sends one, its V2V
plan (`vehicle.bus.LeadBroadcast`). A prediction is made at every 0.2 s lead-UKF step with a
vehicle ahead of f, after `warmup_s`. At each horizon the speed error (predicted minus actual
speed of f) and the gap error (predicted minus actual distance f travels: the error of the
predicted ego-to-f gap for a known ego motion) are kept signed, so pairs pool by concatenation.
Statistics: mean absolute error and std of the signed error. The truth arrives as arrays from
the caller; this module imports no truth.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.estimation.lead_idm import IdmFitConfig, OnlineIdmFit, predict_idm
from mjdrive.estimation.lead_prediction import (
    LeadPrediction,
    PredictionConfig,
    predict_car_following,
    predict_constant_acceleration,
    predict_constant_speed,
)
from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.vehicle.bus import LeadBroadcast, RadarSample

HORIZONS_S = (0.5, 1.0, 1.5, 2.0, 3.0)
METHODS = ("constant_speed", "constant_acceleration", "car_following", "idm", "v2v")
SHORT = {"constant_speed": "cs", "constant_acceleration": "ca", "car_following": "cfm",
         "idm": "idm", "v2v": "v2v"}  # fmt: skip


@dataclass(frozen=True, slots=True)
class Stats:
    mean_abs: float
    std: float
    count: int

    @classmethod
    def of(cls, err: np.ndarray) -> Stats:
        if err.size == 0:
            return cls(float("nan"), float("nan"), 0)
        return cls(float(np.mean(np.abs(err))), float(np.std(err)), int(err.size))


@dataclass
class PairScore:
    """Signed errors per (method, horizon): `speed[m][h]`, `gap[m][h]`, at `time_s[m][h]`;
    `context` holds per-prediction-time series (time_s, v_f, af_dis, af_vel, since_reinit_s)."""

    label: str
    speed: dict[str, dict[float, np.ndarray]]
    gap: dict[str, dict[float, np.ndarray]]
    time_s: dict[str, dict[float, np.ndarray]]
    context: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    notes: tuple[str, ...] = ()

    def methods(self) -> list[str]:
        return [
            m for m in METHODS if m in self.speed and any(a.size for a in self.speed[m].values())
        ]

    def speed_stats(self, method: str, horizon_s: float) -> Stats:
        return Stats.of(self.speed[method][horizon_s])

    def gap_stats(self, method: str, horizon_s: float) -> Stats:
        return Stats.of(self.gap[method][horizon_s])

    def reduction_pct(self, method: str, horizon_s: float, *, baseline="constant_acceleration"):
        """How much lower `method`'s mean absolute speed error is than the baseline's (%)."""
        ca = self.speed_stats(baseline, horizon_s).mean_abs
        return 100.0 * (1.0 - self.speed_stats(method, horizon_s).mean_abs / ca)


def pool(scores: Sequence[PairScore], label: str = "pooled") -> PairScore:
    """All pairs' errors together (every prediction of every pair weighs the same)."""

    def cat(attr: str) -> dict[str, dict[float, np.ndarray]]:
        out: dict[str, dict[float, np.ndarray]] = {}
        for m in METHODS:
            per = [getattr(s, attr)[m] for s in scores if m in getattr(s, attr)]
            if per:
                out[m] = {h: np.concatenate([p[h] for p in per]) for h in HORIZONS_S}
        return out

    return PairScore(label, cat("speed"), cat("gap"), cat("time_s"))


def _at_horizons(p: LeadPrediction, horizons: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predicted speed and travelled distance at each of `horizons` after the start."""
    tau = p.time_s - p.time_s[0]
    ds = 0.5 * (p.speed_mps[1:] + p.speed_mps[:-1]) * np.diff(tau)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return np.interp(horizons, tau, p.speed_mps), np.interp(horizons, tau, s)


def _broadcast_prediction(message: LeadBroadcast, time_s: float) -> LeadPrediction:
    tau = message.time_s + message.horizon_s - time_s
    keep = tau >= -1e-9
    return LeadPrediction(
        method="v2v", time_s=time_s + tau[keep], speed_mps=message.speed_mps[keep],
        accel_mps2=message.acceleration_mps2[keep], gap_m=np.full(int(keep.sum()), np.nan),
    )  # fmt: skip


Predictor = Callable[..., LeadPrediction]


def score_pair(
    *,
    label: str,
    samples: Sequence[RadarSample],
    ego_speed_mps: Sequence[float],
    truth_time_s: np.ndarray,
    truth_speed_mps: np.ndarray,
    truth_station_m: np.ndarray,
    broadcasts: Sequence[LeadBroadcast | None] | None = None,
    params: CarFollowingParams | None = None,
    ukf_config: LeadUkfConfig | None = None,
    idm_config: IdmFitConfig | None = None,
    warmup_s: float = 10.0,
    car_following: Predictor | None = None,
) -> PairScore:
    """Run the lead UKF, the online IDM fit and every predictor over `samples` and score them
    at `HORIZONS_S` against the truth arrays of f. `car_following(estimate, params=, config=)`
    replaces the Steps A-D predictor (default `predict_car_following`)."""
    if len(samples) != len(ego_speed_mps) or not samples:
        raise ValueError("score_pair: samples and ego_speed_mps must be equal and non-empty")
    params = params or CarFollowingParams()
    ukf_config = ukf_config or LeadUkfConfig()
    pconf = PredictionConfig(dt_s=ukf_config.dt_s, horizon_s=max(HORIZONS_S))
    cfm = car_following or predict_car_following
    ukf, idm = LeadUkf(params=params, config=ukf_config), OnlineIdmFit(idm_config)
    t_end = float(truth_time_s[-1])
    rows: dict[str, list] = {m: [] for m in METHODS}  # (t0, h, predicted v, predicted distance)
    ctx: list[tuple[float, ...]] = []
    reinit_s = -np.inf
    for k, (sample, v_ego) in enumerate(zip(samples, ego_speed_mps, strict=True)):
        est = ukf.step(sample, ego_speed_mps=float(v_ego))
        if est is None or est.time_s != sample.time_s:
            continue
        if est.reinitialised:
            reinit_s = est.time_s
        front = sample.front
        idm.step(est, measured_accel_mps2=front.acceleration_mps2 if front else None)
        t0 = est.time_s
        if not est.has_front_of_front or t0 < warmup_s:
            continue
        preds = {
            "constant_speed": predict_constant_speed(est, config=pconf),
            "constant_acceleration": predict_constant_acceleration(est, config=pconf),
            "car_following": cfm(est, params=params, config=pconf),
            "idm": predict_idm(est, fit=idm, config=pconf),
        }
        message = broadcasts[k] if broadcasts is not None else None
        if message is not None:
            preds["v2v"] = _broadcast_prediction(message, t0)
        hs = np.array([h for h in HORIZONS_S if t0 + h <= t_end])
        for m, p in preds.items():
            ok = hs[hs <= p.time_s[-1] - t0 + 1e-9]
            v_p, ds_p = _at_horizons(p, ok)
            rows[m].extend(zip([t0] * ok.size, ok, v_p, ds_p, strict=True))
        ctx.append((t0, est.speed_mps, est.af_dis, est.af_vel, t0 - reinit_s, est.time_headway_s))
    if not ctx:
        raise ValueError(f"score_pair {label}: no prediction was made (no vehicle ahead of f)")
    speed, gap, times = {}, {}, {}
    for m, r in rows.items():
        if not r:
            continue
        arr = np.array(r)  # (t0, h, predicted speed, predicted distance): truth in one pass
        t0s, hs = arr[:, 0], arr[:, 1]
        v_true = np.interp(t0s + hs, truth_time_s, truth_speed_mps)
        s_true = np.interp(t0s + hs, truth_time_s, truth_station_m)
        s_true -= np.interp(t0s, truth_time_s, truth_station_m)
        e_v, e_s = arr[:, 2] - v_true, arr[:, 3] - s_true
        speed[m] = {h: e_v[np.isclose(hs, h)] for h in HORIZONS_S}
        gap[m] = {h: e_s[np.isclose(hs, h)] for h in HORIZONS_S}
        times[m] = {h: t0s[np.isclose(hs, h)] for h in HORIZONS_S}
    c = np.array(ctx)
    names = ("time_s", "v_f_mps", "af_dis", "af_vel", "since_reinit_s", "tau")
    context = {n: c[:, i] for i, n in enumerate(names)}
    context["idm_params"] = np.array(list(idm.params.values()))
    return PairScore(label, speed, gap, times, context)
