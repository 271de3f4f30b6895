"""Offline scoring of the front-vehicle predictor (thesis sec. 4.5, Fig. 4.14-4.15).

`score_predictions` replays a sequence of radar samples (and the ego speed) through the UKF and
the three predictors and scores the speed prediction errors at 0.5/1.0/1.5/2.0 s against the
recorded true speed of the front vehicle. Errors: mean absolute error, std of the signed error,
RMS. Reported AF estimates are the mean over the second half of the run. The truth side (traffic
and radar) is `scenarios.lead_offline.evaluate_prediction`; this module imports no truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.estimation.lead_prediction import PredictionConfig, predict_all
from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.vehicle.bus import RadarSample

HORIZONS_S = (0.5, 1.0, 1.5, 2.0)
METHODS = ("car_following", "constant_acceleration", "constant_speed")


@dataclass(frozen=True, slots=True)
class HorizonError:
    method: str
    horizon_s: float
    mean_abs_mps: float
    std_mps: float
    rms_mps: float
    count: int


@dataclass(frozen=True, slots=True)
class PredictionReport:
    errors: tuple[HorizonError, ...]
    af_dis_est: float
    af_vel_est: float
    af_dis_true: float
    af_vel_true: float
    duration_s: float
    series: dict[str, np.ndarray] = field(repr=False)

    def error(self, method: str, horizon_s: float) -> HorizonError:
        for e in self.errors:
            if e.method == method and abs(e.horizon_s - horizon_s) < 1e-9:
                return e
        raise KeyError(f"no error for method {method!r} at {horizon_s} s")

    @property
    def reduction_pct_2s(self) -> float:
        """How much lower the car-following model's 2 s mean absolute error is than CA's."""
        cfm = self.error("car_following", 2.0).mean_abs_mps
        ca = self.error("constant_acceleration", 2.0).mean_abs_mps
        return 100.0 * (1.0 - cfm / ca) if ca > 0.0 else float("nan")

    def metrics(self) -> dict[str, float]:
        """Flat metrics with the `cf-predict` contract keys."""
        out = {
            "pred_err_2s_cfm_mps": self.error("car_following", 2.0).mean_abs_mps,
            "pred_err_2s_const_accel_mps": self.error("constant_acceleration", 2.0).mean_abs_mps,
            "pred_err_2s_const_speed_mps": self.error("constant_speed", 2.0).mean_abs_mps,
            "pred_err_2s_reduction_pct": self.reduction_pct_2s,
            "af_dis_est": self.af_dis_est,
            "af_dis_true": self.af_dis_true,
            "af_vel_est": self.af_vel_est,
            "af_vel_true": self.af_vel_true,
        }
        short = {"car_following": "cfm", "constant_acceleration": "ca", "constant_speed": "cs"}
        for e in self.errors:
            key = f"pred_err_{e.horizon_s:g}s_{short[e.method]}"
            out[f"{key}_mean_mps"], out[f"{key}_std_mps"] = e.mean_abs_mps, e.std_mps
        return out


def _score(
    pred_t: np.ndarray,
    pred_v: dict[str, np.ndarray],
    truth_t: np.ndarray,
    truth_v: np.ndarray,
    dt_s: float,
) -> tuple[HorizonError, ...]:
    out = []
    for method in METHODS:
        for h in HORIZONS_S:
            ok = pred_t + h <= truth_t[-1]
            actual = np.interp(pred_t[ok] + h, truth_t, truth_v)
            grid = np.arange(pred_v[method].shape[1]) * dt_s
            pv = np.array([np.interp(h, grid, row) for row in pred_v[method][ok]])
            err = pv - actual
            n = int(err.size)
            out.append(
                HorizonError(
                    method=method,
                    horizon_s=h,
                    mean_abs_mps=float(np.mean(np.abs(err))) if n else float("nan"),
                    std_mps=float(np.std(err)) if n else float("nan"),
                    rms_mps=float(np.sqrt(np.mean(err**2))) if n else float("nan"),
                    count=n,
                )
            )
    return tuple(out)


def score_predictions(
    *,
    samples: Sequence[RadarSample],
    ego_speed_mps: Sequence[float],
    truth_time_s: np.ndarray,
    truth_front_speed_mps: np.ndarray,
    af_dis_true: float = float("nan"),
    af_vel_true: float = float("nan"),
    params: CarFollowingParams | None = None,
    ukf_config: LeadUkfConfig | None = None,
    prediction_config: PredictionConfig | None = None,
    warmup_s: float = 10.0,
) -> PredictionReport:
    """Run the UKF and the predictors on `samples` and score them against the truth."""
    if len(samples) != len(ego_speed_mps) or not samples:
        raise ValueError("score_predictions: samples and ego_speed_mps must be equal, non-empty")
    params = params or CarFollowingParams()
    ukf_config = ukf_config or LeadUkfConfig()
    pconf = prediction_config or PredictionConfig(dt_s=ukf_config.dt_s)
    ukf = LeadUkf(params=params, config=ukf_config)
    pred_t, af, pred_v = [], [], {m: [] for m in METHODS}
    for sample, v_ego in zip(samples, ego_speed_mps, strict=True):
        est = ukf.step(sample, ego_speed_mps=float(v_ego))
        if est is None or est.time_s != sample.time_s:
            continue
        af.append((est.time_s, est.af_dis, est.af_vel))
        if est.has_front_of_front and est.time_s >= warmup_s:
            preds = predict_all(est, params=params, config=pconf)
            pred_t.append(est.time_s)
            for m in METHODS:
                pred_v[m].append(preds[m].speed_mps)
    if not pred_t:
        raise ValueError("score_predictions: no prediction was made (no front vehicles seen)")
    truth_t = np.asarray(truth_time_s, dtype=float)
    truth_v = np.asarray(truth_front_speed_mps, dtype=float)
    pt = np.array(pred_t)
    pv = {m: np.array(pred_v[m]) for m in METHODS}
    af_arr = np.array(af)
    half = af_arr[af_arr[:, 0] >= 0.5 * (af_arr[0, 0] + af_arr[-1, 0])]
    return PredictionReport(
        errors=_score(pt, pv, truth_t, truth_v, pconf.dt_s),
        af_dis_est=float(np.mean(half[:, 1])),
        af_vel_est=float(np.mean(half[:, 2])),
        af_dis_true=float(af_dis_true),
        af_vel_true=float(af_vel_true),
        duration_s=float(truth_t[-1] - truth_t[0]),
        series={
            "time_s": truth_t,
            "front_speed_mps": truth_v,
            "estimate_time_s": af_arr[:, 0],
            "af_dis": af_arr[:, 1],
            "af_vel": af_arr[:, 2],
            "prediction_time_s": pt,
            **{f"prediction_{m}_mps": pv[m] for m in METHODS},
        },
    )
