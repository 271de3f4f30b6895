"""A ceiling on an ACC's fuel saving: the whole window known, the gear free, the plant's fuel.

`fuel_bound` (IPOPT, the LQ's gears, the five-term fit) is a local optimum of a model the
economic NMPC does not use, so it is no ceiling for it. This bound prices fuel with the
plant-consistent model (`control.fuel_model_plant`: cut-off on overrun, idle, converter) at the
cheapest gear the plant would engage at every step, and finds the global optimum by dynamic
programming:

    min  sum_k Ts min_g m_f(v_k, a_k; g)     g: 800-4000 rpm turbine speed (or 1st), full load
    v_{k+1} = v_k + Ts a_k                   e = d - d_des(v), d_des = d0 + tau_h v (eq. 5.25)
    e_{k+1} = e_k + Ts (vbar_f,k - v_k) - (tau_h Ts + Ts^2 / 2) a_k
    sum_k Ts e_{k+1}^2 <= B = T rms_ref^2     the reference run's RMS gap error
    a in [a_min, a_max], (a_k - a_{k-1}) / Ts in [j_min, j_max]   the controllers' Limits
    d >= eta_min d_des(v), v >= 0             the safety floor (eq. 5.43)
    v_N >= v_ref,N, e_N <= e_ref,N            no energy borrowed at the end (not slower, not
                                              further behind than the reference)

Why it is a bound (on the fuel; so an upper bound on the saving):
- the gap-error budget is dualised: for any lambda >= 0 the DP's minimum of fuel +
  lambda sum Ts e^2, minus lambda B, is below the constrained optimum (weak duality, which
  holds without convexity); the bound is the largest of these over a lambda grid;
- the gear is a free choice at every step with no shift cost, no lock-up opening and no shift
  dwell: a relaxation of the plant's transmission;
- the lattice is anchored at the reference's end state, so the terminal set is exact; the
  initial state is interpolated, and an initial acceleration off the lattice gets the cheaper
  of its two neighbours (a relaxation);
- discretisation: a lattice with da = 0.25 m/s^2 (the jerk limits are whole cells, so they hold
  exactly), v on the lattice it induces (dv = Ts da, exact), e on a 0.1 m grid with linear
  interpolation; the policy is rolled out from the nearest grid point (`DpBound.best`: an
  achievable path on the model, its fuel and gap error beside the bound show the duality
  gap). The grid is not a relaxation; docs/acc.md measures its error by refining it;
- the speed band (the reference's and the front car's speed +- `speed_margin_mps`) and the
  e-range are restrictions checked on the optimal path (`band_margin_*`).

It reads the truth of a finished run, so it is an evaluation, never a controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_config import GapPolicy, GearConfig, Limits
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.models.engine_map import RPM_PER_RADPS, EngineMap

BIG = 1e9  # an infeasible state's value (finite, so interpolation stays arithmetic)
HALF = 0.5 * BIG  # a value at or above this is infeasible
LAMBDAS = (0.0, 0.01, 0.02, 0.03, 0.045, 0.065, 0.09, 0.13, 0.2, 0.35)  # g / (m^2 s)


@dataclass(frozen=True, slots=True)
class DpGrid:
    """The DP's lattice; `accel_step_mps2` must divide the accel and jerk limits times Ts."""

    accel_step_mps2: float = 0.25
    gap_step_m: float = 0.1
    gap_range_m: float = 4.0  # e in [-range, range] (at least twice the reference's largest)
    speed_margin_mps: float = 2.0

    def __post_init__(self) -> None:
        for name in ("accel_step_mps2", "gap_step_m", "gap_range_m", "speed_margin_mps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"DpGrid.{name} must be > 0, got {getattr(self, name)}")


def _cells(value: float, step: float, name: str) -> int:
    n = round(value / step)
    if abs(n * step - value) > 1e-9 * max(1.0, abs(value)):
        raise ValueError(f"DpGrid.accel_step_mps2 = {step} must divide {name} = {value:g}")
    return int(n)


@dataclass(frozen=True, slots=True)
class LambdaSolution:
    """The DP at one multiplier: its dual value and its (rolled-out) optimal path."""

    multiplier: float  # lambda, g / (m^2 s)
    value_g: float  # min of fuel + lambda sum Ts e^2 (the DP's value at the initial state)
    fuel_g: float  # the rolled-out path's fuel
    gap_sq_sum_m2s: float  # its sum Ts e^2
    accel_mps2: np.ndarray
    speed_mps: np.ndarray
    gap_error_m: np.ndarray
    gears: np.ndarray
    band_margin_speed_mps: float  # the path's smallest distance to the speed band's edge
    band_margin_gap_m: float  # ... and to the e-range's edge

    def dual_g(self, budget_m2s: float) -> float:
        return self.value_g - self.multiplier * budget_m2s


@dataclass(frozen=True, slots=True)
class DpBound:
    """The bound of one window against its reference run, both on the plant-consistent model."""

    reference_fuel_g: float  # the model along the reference run, its own gears
    reference_free_gear_fuel_g: float  # the model along the reference run, the cheapest gear
    reference_gap_rms_m: float
    budget_m2s: float  # T rms_ref^2
    sample_time_s: float
    solutions: tuple[LambdaSolution, ...]

    @property
    def best(self) -> LambdaSolution:
        return max(self.solutions, key=lambda s: s.dual_g(self.budget_m2s))

    @property
    def optimum_fuel_g(self) -> float:
        """The bound: max over lambda of the dual (below any feasible path's fuel)."""
        return self.best.dual_g(self.budget_m2s)

    @property
    def saving_pct(self) -> float:
        return 100.0 * (self.reference_fuel_g - self.optimum_fuel_g) / self.reference_fuel_g


def gear_fuel(model: PlantFuelModel, engine_map: EngineMap, speed, accel, gear: int):
    """(fuel rate g/s, feasible) in `gear`: the engine map itself (the plant's fuel: cut-off,
    idle floor) at the engine speed and torque the plant-consistent model puts there (road
    load, inertias, gear efficiency, converter below lock-up); feasible within full load."""
    v, a = np.broadcast_arrays(np.asarray(speed, float), np.asarray(accel, float))
    d = model.driveline
    ratio, eta, m_eff = d.gear_terms(gear)
    locked = (v >= d.lockup_speed_mps) * 1.0
    w, torque = model.operating_point(v, a, ratio, eta, m_eff, locked)
    w = np.maximum(w, 1e-3)
    ok = torque <= np.asarray(engine_map.max_torque_nm(w))
    return np.asarray(engine_map.fuel_rate_gps(w, torque), dtype=float), ok


def min_gear_fuel(
    model: PlantFuelModel, engine_map: EngineMap, gear: GearConfig, speed, accel
) -> tuple[np.ndarray, np.ndarray]:
    """(fuel rate g/s, gear) of the cheapest gear the plant would engage at (v, a) (its gear
    request rule: turbine speed within the gear config's 800-4000 rpm, first gear always),
    `gear_fuel` within full load; inf and gear 0 where no gear can."""
    v, a = np.broadcast_arrays(np.asarray(speed, float), np.asarray(accel, float))
    best, which = np.full(v.shape, np.inf), np.zeros(v.shape, dtype=int)
    for g in range(1, len(model.driveline.gear_ratios) + 1):
        rpm = model.driveline.speed_ratio_1pm(g) * v * RPM_PER_RADPS
        ok = rpm <= gear.max_engine_speed_rpm
        if g > 1:
            ok &= rpm >= gear.min_engine_speed_rpm
        rate, feasible = gear_fuel(model, engine_map, v, a, g)
        rate = np.where(ok & feasible, rate, np.inf)
        better = rate < best
        best, which = np.where(better, rate, best), np.where(better, g, which)
    return best, which


def _reference(v, d, v_lead, gears, ts, gap: GapPolicy, model, engine_map, fuel_table):
    a = np.diff(v) / ts
    own = sum(float(gear_fuel(model, engine_map, v[k], a[k], int(gears[k]))[0])
              for k in range(a.size))  # fmt: skip
    free, _ = fuel_table(v[:-1], a)
    err = d - gap.desired_gap_m(v)
    return ts * own, ts * float(np.sum(free)), err


@dataclass(frozen=True)
class _Lattice:
    """Everything the recursion needs. Speed index i: v = v_ref,N + i dv (so v_N >= v_ref,N is
    i >= 0, exact); gap error e_l = e_ref,N + l de (so e_N <= e_ref,N is exact)."""

    ts: float
    dv: float
    v_anchor: float
    e: np.ndarray
    accel: np.ndarray
    a0: int  # a_j = (a0 + j) da, so a step moves the speed index by a0 + j
    j_lo: int  # jerk limits in cells per step
    j_hi: int
    lo: np.ndarray  # speed index range per step (band and reach)
    hi: np.ndarray
    band_lo: np.ndarray  # the band alone (a restriction: checked on the path)
    band_hi: np.ndarray
    i_min: int
    fuel: np.ndarray  # (i, j): min-gear fuel rate, g/s (BIG where no gear can)
    gear: np.ndarray
    vbar: np.ndarray  # front car's mean speed over each step
    shift_pad: int
    time_gap: float  # tau_h
    terminal_l: int  # e[terminal_l] = e_ref,N: e_N <= e_ref,N is l <= terminal_l
    floor_e: np.ndarray  # per speed index - i_min: the lowest e the safety floor allows

    def speed(self, i):
        return self.v_anchor + np.asarray(i) * self.dv


def _backward(lat: _Lattice, lams: np.ndarray, *, keep_policy: bool):
    """Values at step 0, (L, nv_0, ne, na) over (lambda, v, e, a_prev), and with `keep_policy`
    (one lambda) the chosen accel index per state and step."""
    n, ne, na = lat.lo.size - 1, lat.e.size, lat.accel.size
    pad, width = lat.shift_pad, lat.e.size + 2 * lat.shift_pad
    de = float(lat.e[1] - lat.e[0])
    jj = np.arange(na)
    lam = lams.astype(np.float32)[:, None, None, None]

    def padded_values(values):  # (L, nv, ne, na) -> (L, nv, width, na), BIG outside the e-range
        out = np.full((values.shape[0], values.shape[1], width, na), BIG, dtype=np.float32)
        out[:, :, pad : pad + ne] = values
        return out

    def floor(i_k, values):
        values[:, lat.e[None, :] < lat.floor_e[i_k - lat.i_min][:, None]] = BIG
        return values

    i_n = np.arange(lat.lo[n], lat.hi[n] + 1)
    ok = (i_n[:, None] >= 0) & (np.arange(ne)[None, :] <= lat.terminal_l)  # v_N, e_N: exact
    terminal = np.where(ok, 0.0, BIG).astype(np.float32)[None, :, :, None]
    values = floor(i_n, np.repeat(np.repeat(terminal, na, axis=3), lams.size, axis=0))
    policies: list[np.ndarray] = []
    for k in range(n - 1, -1, -1):
        i_k = np.arange(lat.lo[k], lat.hi[k] + 1)
        v_k = lat.speed(i_k)
        ip = i_k[:, None] + lat.a0 + jj[None, :] - lat.lo[k + 1]
        valid = ((ip >= 0) & (ip < values.shape[1]))[:, None, :]
        shift = lat.ts * (lat.vbar[k] - v_k)[:, None] - (
            lat.time_gap * lat.ts + 0.5 * lat.ts * lat.ts) * lat.accel[None, :]  # fmt: skip
        pos = shift / de
        m = np.floor(pos).astype(np.int64)
        w = (pos - m).astype(np.float32)[:, None, :]
        idx = ((np.clip(ip, 0, values.shape[1] - 1) * width + m + pad) * na + jj)[:, None, :]
        idx = idx + (np.arange(ne) * na)[None, :, None]
        e_next = (lat.e[None, :, None] + shift[:, None, :]).astype(np.float32)
        stage = (lat.ts * lat.fuel[i_k - lat.i_min]).astype(np.float32)[:, None, :]
        gap_cost = lat.ts * e_next * e_next
        flat = padded_values(values).reshape(lams.size, -1)
        best = np.full((lams.size, i_k.size, ne, na), np.inf, dtype=np.float32)
        choice = np.zeros(best.shape[1:], dtype=np.int8) if keep_policy else None
        for li in range(lams.size):
            low, high = flat[li][idx], flat[li][idx + na]
            # an infeasible neighbour gives way to the feasible one (a relaxation by < 1 cell)
            low = np.where(low >= HALF, high, low)
            high = np.where(high >= HALF, low, high)
            q = stage + lam[li, 0] * gap_cost + low + w * (high - low)
            q = np.where(valid & (q < HALF), q, BIG)
            qp = np.pad(q, ((0, 0), (0, 0), (-lat.j_lo, lat.j_hi)), constant_values=BIG)
            for o in range(lat.j_lo, lat.j_hi + 1):  # a_k - a_prev in [j_lo, j_hi] cells: jerk
                cand = qp[:, :, o - lat.j_lo : o - lat.j_lo + na]
                if keep_policy:
                    better = cand < best[li]
                    choice = np.where(better, (jj + o).astype(np.int8)[None, None, :], choice)
                np.minimum(best[li], cand, out=best[li])
        values = floor(i_k, best)
        if keep_policy:
            policies.append(choice)
    return values, policies[::-1]


def _start(lat: _Lattice, v0: float, e0: float, a_prev: float):
    """Bilinear weights of (v0, e0) on the step-0 lattice and the a_prev lattice neighbours."""
    x = (v0 - lat.v_anchor) / lat.dv - lat.lo[0]
    de = float(lat.e[1] - lat.e[0])
    y = (e0 - lat.e[0]) / de
    jp = (a_prev - lat.accel[0]) / (lat.accel[1] - lat.accel[0])
    na = lat.accel.size
    neighbours = sorted({int(np.clip(np.floor(jp), 0, na - 1)),
                         int(np.clip(np.ceil(jp), 0, na - 1))})  # fmt: skip
    return x, y, neighbours, int(np.clip(np.rint(jp), 0, na - 1))


def _start_value(values: np.ndarray, x: float, y: float, neighbours: list[int]) -> np.ndarray:
    """Per lambda: V at (v0, e0), bilinear in (v, e), the cheaper a_prev neighbour (a
    relaxation: the union of both neighbours' jerk-reachable sets holds the true one's)."""
    i0, l0 = int(np.floor(x)), int(np.floor(y))
    i1, l1 = min(i0 + 1, values.shape[1] - 1), min(l0 + 1, values.shape[2] - 1)
    wx, wy = x - i0, y - l0
    per_a = []
    for j in neighbours:
        v = values[:, :, :, j].astype(float)
        per_a.append((1 - wx) * ((1 - wy) * v[:, i0, l0] + wy * v[:, i0, l1])
                     + wx * ((1 - wy) * v[:, i1, l0] + wy * v[:, i1, l1]))  # fmt: skip
    return np.min(per_a, axis=0)


def _rollout(lat: _Lattice, policies, lam: float, value: float, e0: float,
             jp: int) -> LambdaSolution:  # fmt: skip
    """The optimal path from the lattice speed at or below v0 and the a_prev nearest, with the
    policy of the nearest e; its gap error is integrated exactly along its own speeds from e0,
    so its fuel and gap error are achievable on the model (an estimate of the duality gap)."""
    n, de = lat.lo.size - 1, float(lat.e[1] - lat.e[0])
    i = lat.lo[0]  # the lattice speed at or below v0: the path never starts with more energy
    err, fuel, gap_sq = float(e0), 0.0, 0.0
    acc, speed, gap_err, gears = [], [float(lat.speed(i))], [err], []
    margin_v, margin_e = np.inf, np.inf
    for k in range(n):
        l_near = int(np.clip(np.rint((err - lat.e[0]) / de), 0, lat.e.size - 1))
        j = int(policies[k][i - lat.lo[k], l_near, jp])
        a = float(lat.accel[j])
        fuel += lat.ts * float(lat.fuel[i - lat.i_min, j])
        gears.append(int(lat.gear[i - lat.i_min, j]))
        err += lat.ts * (lat.vbar[k] - float(lat.speed(i))) - (
            lat.time_gap * lat.ts + 0.5 * lat.ts * lat.ts) * a  # fmt: skip
        gap_sq += lat.ts * err * err
        i, jp = i + lat.a0 + j, j
        acc.append(a)
        speed.append(float(lat.speed(i)))
        gap_err.append(err)
        margin_v = min(margin_v, (i - lat.band_lo[k + 1]) * lat.dv,
                       (lat.band_hi[k + 1] - i) * lat.dv)  # fmt: skip
        margin_e = min(margin_e, float(err - lat.e[0]), float(lat.e[-1] - err))
    return LambdaSolution(
        multiplier=float(lam),
        value_g=float(value),
        fuel_g=fuel,
        gap_sq_sum_m2s=gap_sq,
        accel_mps2=np.asarray(acc),
        speed_mps=np.asarray(speed),
        gap_error_m=np.asarray(gap_err),
        gears=np.asarray(gears),
        band_margin_speed_mps=float(margin_v),
        band_margin_gap_m=float(margin_e),
    )


def fuel_bound_dp(
    *,
    speed_mps: np.ndarray,
    gap_m: np.ndarray,
    lead_speed_mps: np.ndarray,
    gear: np.ndarray,
    fuel_model: PlantFuelModel,
    engine_map: EngineMap,
    gap: GapPolicy,
    limits: Limits,
    gear_config: GearConfig,
    sample_time_s: float,
    grid: DpGrid | None = None,
    multipliers: tuple[float, ...] = LAMBDAS,
) -> DpBound:
    """The bound for a reference run sampled every `sample_time_s` (arrays of length N + 1,
    `gear` the reference's engaged gear per sample); the path of the best multiplier is
    rolled out (`DpBound.best`), the others carry only their dual value."""
    grid = grid or DpGrid()
    v_ref, d_ref, v_lead = (np.asarray(x, dtype=float) for x in (speed_mps, gap_m, lead_speed_mps))
    gears = np.asarray(gear)
    n = v_ref.size - 1
    if n < 2 or not (v_ref.shape == d_ref.shape == v_lead.shape == gears.shape):
        raise ValueError(
            "fuel_bound_dp: speed, gap, lead speed and gear need one equal length >= 3"
        )
    if not np.all(np.isfinite(np.concatenate([v_ref, d_ref, v_lead]))):
        raise ValueError("fuel_bound_dp: the reference run must follow a front vehicle throughout")
    if np.any(gears < 1) or np.any(gears > len(fuel_model.driveline.gear_ratios)):
        raise ValueError("fuel_bound_dp: gear must be an engaged gear (>= 1) at every sample")
    if not multipliers or min(multipliers) < 0.0:
        raise ValueError(f"fuel_bound_dp: multipliers must be >= 0, got {multipliers}")
    ts, da = float(sample_time_s), grid.accel_step_mps2
    j_lo = _cells(limits.jerk_min_mps3 * ts, da, "jerk_min_mps3 * Ts")
    j_hi = _cells(limits.jerk_max_mps3 * ts, da, "jerk_max_mps3 * Ts")
    a0 = _cells(limits.accel_min_mps2, da, "accel_min_mps2")
    na = _cells(limits.accel_max_mps2, da, "accel_max_mps2") - a0 + 1
    accel = (a0 + np.arange(na)) * da
    dv = ts * da

    def fuel_table(v, a):
        return min_gear_fuel(fuel_model, engine_map, gear_config, v, a)

    ref_own, ref_free, err_ref = _reference(v_ref, d_ref, v_lead, gears, ts, gap, fuel_model,
                                            engine_map, fuel_table)  # fmt: skip
    rms_ref = float(np.sqrt(np.mean(err_ref[1:] ** 2)))
    budget = ts * n * rms_ref**2
    # speeds v_ref,N + i dv in a band around the reference's and the front car's speed, within
    # what the accel limits reach from v0's lattice neighbours, v >= 0
    anchor, x0 = v_ref[-1], (v_ref[0] - v_ref[-1]) / dv
    k = np.arange(n + 1)
    margin = grid.speed_margin_mps
    band_lo = np.floor((np.minimum(v_ref, v_lead) - margin - anchor) / dv).astype(int)
    band_hi = np.ceil((np.maximum(v_ref, v_lead) + margin - anchor) / dv).astype(int)
    start_lo, start_hi = int(np.floor(x0)), int(np.floor(x0)) + 1
    lo = np.maximum.reduce([band_lo, start_lo + a0 * k,
                            np.full(n + 1, int(np.ceil(-anchor / dv)))])  # fmt: skip
    hi = np.minimum(band_hi, start_hi + (a0 + na - 1) * k)
    lo[0], hi[0] = start_lo, start_hi
    if np.any(hi < lo):
        raise ValueError("fuel_bound_dp: the speed band is empty (the reference leaves it)")
    i_all = np.arange(lo.min(), hi.max() + 1)
    f_all, g_all = fuel_table((anchor + i_all * dv)[:, None], accel[None, :])
    de, reach = grid.gap_step_m, max(grid.gap_range_m, 2.0 * float(np.max(np.abs(err_ref))))
    e_end = float(err_ref[-1])
    l_below, l_above = int(np.floor((e_end + reach) / de)), int(np.floor((reach - e_end) / de))
    e = e_end + de * np.arange(-l_below, l_above + 1)
    vbar = 0.5 * (v_lead[:-1] + v_lead[1:])
    v_all = anchor + i_all * dv
    max_shift = ts * float(np.max(np.abs(v_lead).max() + np.abs(v_all).max())) + (
        gap.time_gap_s * ts + 0.5 * ts * ts) * float(np.max(np.abs(accel)))  # fmt: skip
    lat = _Lattice(
        ts=ts, dv=dv, v_anchor=anchor, e=e, accel=accel, a0=a0, j_lo=j_lo, j_hi=j_hi, lo=lo,
        hi=hi, band_lo=band_lo, band_hi=band_hi, i_min=int(i_all[0]),
        fuel=np.where(np.isfinite(f_all), f_all, BIG), gear=g_all, vbar=vbar,
        shift_pad=int(np.ceil(max_shift / de)) + 2, time_gap=gap.time_gap_s, terminal_l=l_below,
        floor_e=-(1.0 - gap.min_gap_fraction) * gap.desired_gap_m(v_all),
    )  # fmt: skip
    lams = np.asarray(multipliers, dtype=float)
    x, y, neighbours, jp = _start(lat, v_ref[0], err_ref[0], (v_ref[1] - v_ref[0]) / ts)
    values, _ = _backward(lat, lams, keep_policy=False)
    starts = _start_value(values, x, y, neighbours)
    if not np.all(starts < HALF):
        raise RuntimeError("fuel_bound_dp: no path reaches the terminal set on this grid")
    best = int(np.argmax(starts - lams * budget))
    _, policies = _backward(lat, lams[best : best + 1], keep_policy=True)
    path = _rollout(lat, policies, lams[best], starts[best], err_ref[0], jp)
    solutions = tuple(
        path
        if i == best
        else LambdaSolution(
            float(lam), float(starts[i]), np.nan, np.nan, *(np.empty(0),) * 4, np.nan, np.nan
        )  # fmt: skip
        for i, lam in enumerate(lams)
    )
    return DpBound(
        reference_fuel_g=ref_own,
        reference_free_gear_fuel_g=ref_free,
        reference_gap_rms_m=rms_ref,
        budget_m2s=budget,
        sample_time_s=ts,
        solutions=solutions,
    )
