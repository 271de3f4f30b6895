"""Offline evaluation of the ACC modes following a recorded lead (thesis section 5.4.2-5.4.3).

Every mode drives the point-mass bench (`control.acc_sim`) behind the same lead trace; fuel is
the engine map's. Metrics per mode: fuel (g), RMS gap error, RMS relative speed, minimum time
gap, peak jerk, speed fluctuation amplitude; across modes: the fuel saving of NMPC against LQ,
the extra saving of gear selection against NMPC and how much earlier NMPC starts braking.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.control.acc_sim import AccScenario, AccTrace, Predictor, simulate_acc
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import VehicleParams, load_vehicle

REPO = Path(__file__).resolve().parent.parent
FHWA_CSV = REPO / "data" / "traffic" / "fhwa_acc_platoon_10hz.csv"
BRAKE_ONSET_MPS2 = -0.3  # a command below this starts "braking" (deceleration)
BRAKE_RELEASE_MPS2 = -0.1  # ... which ends once the command stays above this
BRAKE_RELEASE_S = 1.0  # ... for this long


def load_lead_trace(path: Path = FHWA_CSV, column: str = "Speed1") -> tuple[np.ndarray, np.ndarray]:
    """(time_s, speed_mps) of one vehicle of a platoon CSV (FHWA layout: Time, Speed1..)."""
    try:
        data = np.genfromtxt(path, delimiter=",", names=True)
    except OSError as exc:
        raise FileNotFoundError(f"{path}: lead trace CSV not found") from exc
    names = data.dtype.names or ()
    if "Time" not in names or column not in names:
        raise ValueError(f"{path}: expected columns 'Time' and '{column}', found {names}")
    t, v = np.asarray(data["Time"], float), np.asarray(data[column], float)
    if np.any(~np.isfinite(t)) or np.any(~np.isfinite(v)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: 'Time' must increase and '{column}' be finite")
    return t, v


@dataclass(frozen=True, slots=True)
class ModeMetrics:
    fuel_g: float
    gap_err_rms_m: float
    gap_err_mean_m: float
    rel_speed_rms_mps: float
    min_time_gap_s: float
    peak_jerk_mps3: float
    speed_fluctuation_kph: float
    braking_onsets_s: tuple[float, ...]
    solve_ms_p50: float
    solve_ms_p99: float
    solve_ms_max: float
    fallbacks: int
    gear_shifts: int


@dataclass(frozen=True, slots=True)
class AccReport:
    modes: dict[str, ModeMetrics]
    fuel_saving_pct: float  # NMPC against LQ (nan if either is missing)
    gear_extra_saving_pct: float  # NMPC + gear selection against NMPC
    braking_lead_s: float  # median over matched braking onsets, LQ minus NMPC
    duration_s: float
    predictor: str
    traces: dict[str, AccTrace] = field(repr=False, default_factory=dict)

    def contract_metrics(self) -> dict[str, float]:
        """The issue's `acc-traffic` keys, plus the per-mode metrics as `<metric>_<mode>`."""
        out = {
            "fuel_saving_pct": self.fuel_saving_pct,
            "gear_extra_saving_pct": self.gear_extra_saving_pct,
            "braking_lead_s": self.braking_lead_s,
        }
        for mode, m in self.modes.items():
            for name in (
                "fuel_g",
                "gap_err_rms_m",
                "rel_speed_rms_mps",
                "min_time_gap_s",
                "peak_jerk_mps3",
                "speed_fluctuation_kph",
            ):
                out[f"{name}_{mode}"] = float(getattr(m, name))
        return out


def speed_fluctuation_kph(speed_mps: np.ndarray, prominence_kph: float = 0.5) -> float:
    """Mean swing between consecutive speed extrema (Fig. 5.12's fluctuation amplitude), km/h;
    the window's ends count as extrema, so a window with one swing still reports it."""
    v = np.asarray(speed_mps) * 3.6
    if v.size < 2:
        return 0.0
    from scipy.signal import find_peaks  # here: scipy.signal costs ~1 s to import

    peaks, _ = find_peaks(v, prominence=prominence_kph)
    troughs, _ = find_peaks(-v, prominence=prominence_kph)
    idx = np.unique(np.concatenate([[0], peaks, troughs, [v.size - 1]]))
    return float(np.mean(np.abs(np.diff(v[idx]))))


def braking_onsets(
    time_s: np.ndarray, accel_cmd: np.ndarray, onset_mps2: float = BRAKE_ONSET_MPS2
) -> tuple[float, ...]:
    """Start times of braking episodes (sec. 5.4.3): the command falls below `onset_mps2`
    (default `BRAKE_ONSET_MPS2`); an episode ends only once the command has stayed above
    `BRAKE_RELEASE_MPS2` for `BRAKE_RELEASE_S`, so a command that dithers around the threshold
    (radar noise, an NMPC easing off for one step) starts one episode, not several."""
    if not onset_mps2 < BRAKE_RELEASE_MPS2:
        raise ValueError(f"braking_onsets: onset_mps2 must be below {BRAKE_RELEASE_MPS2} m/s^2, "
                         f"got {onset_mps2}")  # fmt: skip
    t, a = np.asarray(time_s, dtype=float), np.asarray(accel_cmd, dtype=float)
    onsets: list[float] = []
    braking, released_at = False, None
    for time, accel in zip(t, a, strict=True):
        if not braking:
            if accel < onset_mps2:
                braking, released_at = True, None
                onsets.append(float(time))
            continue
        if accel <= BRAKE_RELEASE_MPS2:
            released_at = None
        elif released_at is None:
            released_at = time
        elif time - released_at >= BRAKE_RELEASE_S:
            braking = False
    return tuple(onsets)


def braking_lead_s(lq: tuple[float, ...], nmpc: tuple[float, ...], window_s: float = 5.0) -> float:
    """Median of t_LQ - t_NMPC over LQ onsets matched to the NMPC onset nearest in
    [t_LQ - window, t_LQ + window / 2]."""
    leads = []
    for t in lq:
        cand = [s for s in nmpc if t - window_s <= s <= t + window_s / 2]
        if cand:
            leads.append(t - min(cand, key=lambda s: abs(t - s)))
    return float(np.median(leads)) if leads else float("nan")


def mode_metrics(trace: AccTrace) -> ModeMetrics:
    has_lead = np.isfinite(trace.gap_m)
    d_err = (trace.gap_m - trace.desired_gap_m)[has_lead]
    v_rel = (trace.lead_speed_mps - trace.speed_mps)[has_lead]
    moving = has_lead & (trace.speed_mps > 1.0)
    time_gap = trace.gap_m[moving] / trace.speed_mps[moving]
    jerk = np.diff(trace.accel_mps2) / np.diff(trace.time_s)
    solve_ms = trace.solve_time_s[trace.solve_time_s > 0] * 1e3
    pct = np.percentile(solve_ms, [50, 99]) if solve_ms.size else (np.nan, np.nan)
    return ModeMetrics(
        fuel_g=trace.fuel_g,
        gap_err_rms_m=float(np.sqrt(np.mean(d_err**2))) if d_err.size else np.nan,
        gap_err_mean_m=float(np.mean(d_err)) if d_err.size else np.nan,
        rel_speed_rms_mps=float(np.sqrt(np.mean(v_rel**2))) if v_rel.size else np.nan,
        min_time_gap_s=float(np.min(time_gap)) if time_gap.size else np.nan,
        peak_jerk_mps3=float(np.max(np.abs(jerk))) if jerk.size else 0.0,
        speed_fluctuation_kph=speed_fluctuation_kph(trace.speed_mps),
        braking_onsets_s=braking_onsets(trace.time_s, trace.accel_cmd_mps2),
        solve_ms_p50=float(pct[0]),
        solve_ms_p99=float(pct[1]),
        solve_ms_max=float(np.max(solve_ms)) if solve_ms.size else np.nan,
        fallbacks=int(np.sum(trace.fallback)),
        gear_shifts=int(np.sum(np.diff(trace.gear) != 0)),
    )


def evaluate_acc(
    *,
    lead_speed_trace: tuple[np.ndarray, np.ndarray],
    duration_s: float,
    modes: tuple[str, ...] = ("lq", "nmpc", "nmpc_gear"),
    start_s: float | None = None,
    params: VehicleParams | None = None,
    config: AccConfig | None = None,
    predictor: Predictor = "constant_acceleration",
) -> AccReport:
    """Follow the lead trace (from `start_s`, default its start) with each mode; the ego starts
    at the lead's speed at the desired gap."""
    t, v = (np.asarray(a, float) for a in lead_speed_trace)
    start = float(t[0] if start_s is None else start_s)
    if not t[0] <= start < t[-1]:
        raise ValueError(f"start_s {start} outside the lead trace [{t[0]}, {t[-1]}]")
    params = params or load_vehicle("sedan")
    config = config or AccConfig()
    engine_map = load_engine_map(params.powertrain)
    v0 = float(np.interp(start, t, v))
    scenario = AccScenario(
        lead_time_s=t - start,
        lead_speed_mps=v,
        initial_speed_mps=v0,
        initial_gap_m=float(config.gap.desired_gap_m(v0)),
        duration_s=min(duration_s, float(t[-1] - start)),
    )
    traces, metrics = {}, {}
    for mode in modes:
        acc = Acc(params, config, mode, engine_map=engine_map)
        traces[mode] = simulate_acc(
            acc=acc, scenario=scenario, engine_map=engine_map, predictor=predictor
        )
        metrics[mode] = mode_metrics(traces[mode])

    def saving(base: str, new: str) -> float:
        if base not in metrics or new not in metrics:
            return float("nan")
        return 100.0 * (metrics[base].fuel_g - metrics[new].fuel_g) / metrics[base].fuel_g

    lead = float("nan")
    if "lq" in metrics and "nmpc" in metrics:
        lead = braking_lead_s(metrics["lq"].braking_onsets_s, metrics["nmpc"].braking_onsets_s)
    return AccReport(
        modes=metrics,
        fuel_saving_pct=saving("lq", "nmpc"),
        gear_extra_saving_pct=saving("nmpc", "nmpc_gear"),
        braking_lead_s=lead,
        duration_s=scenario.duration_s,
        predictor=predictor,
        traces=traces,
    )
