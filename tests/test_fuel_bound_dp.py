"""The DP fuel ceiling (scenarios/studies/fuel_bound_dp.py) on synthetic windows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig, Limits
from mjdrive.control.acc_evaluation import braking_onsets
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle
from mjdrive.scenarios.studies import acc_pareto_ceiling as ceiling
from mjdrive.scenarios.studies.fuel_bound_dp import DpGrid, fuel_bound_dp, min_gear_fuel

TS = 0.2
SMALL = DpGrid(gap_range_m=3.0, speed_margin_mps=1.5)
CFG = AccConfig()


@pytest.fixture(scope="module")
def plant():
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    return PlantFuelModel.from_params(params, engine_map), engine_map


def _reference(lead, ego, gap0):
    """A reference run: the ego's speeds and the gaps they give behind the lead."""
    gap = gap0 + np.concatenate([[0.0], np.cumsum(TS * (0.5 * (lead[1:] + lead[:-1]) - ego[:-1])
                                                  - 0.5 * TS * np.diff(ego))])  # fmt: skip
    return gap


def _bound(plant, lead, ego, gap, gear=6, **kw):
    model, engine_map = plant
    return fuel_bound_dp(speed_mps=ego, gap_m=gap, lead_speed_mps=lead,
                         gear=np.full(ego.size, gear), fuel_model=model, engine_map=engine_map,
                         gap=CFG.gap, limits=CFG.limits, gear_config=CFG.gear,
                         sample_time_s=TS, **{"grid": SMALL, **kw})  # fmt: skip


@pytest.mark.slow
def test_constant_speed_front_bound_is_the_steady_cruise(plant):
    lead = np.full(51, 20.0)
    gap = CFG.gap.desired_gap_m(lead) + 0.5  # cruising 0.5 m behind the desired gap
    bound = _bound(plant, lead, lead.copy(), gap, multipliers=(0.0, 0.05, 0.2, 1.0))
    cruise, gear = min_gear_fuel(*plant, CFG.gear, 20.0, 0.0)
    assert gear == 6
    steady = 10.0 * float(cruise)
    assert bound.reference_fuel_g == pytest.approx(steady, rel=1e-9)  # the reference is in 6th
    # the cruise is on the lattice, so the bound is no higher; below it only by the grid's
    # interpolation (the path rolled out of the DP cruises too)
    assert steady * (1 - 0.005) <= bound.optimum_fuel_g <= steady * (1 + 1e-6)
    assert bound.best.fuel_g == pytest.approx(steady, rel=0.005)
    assert np.all(np.abs(bound.best.accel_mps2) <= 0.25)


@pytest.mark.slow
def test_coasting_wins_when_the_front_car_slows(plant):
    """The front car slows from 20 to 16 m/s at -0.5 m/s^2 from 4 s; the reference reacts 1.5 s
    late and brakes at -1 m/s^2. The bound lifts off before the reference brakes and
    coasts on the overrun."""
    t = np.arange(76) * TS
    lead = np.clip(20.0 - 0.5 * (t - 4.0).clip(0.0), 16.0, 20.0)
    ego = np.clip(20.0 - 1.0 * (t - 5.5).clip(0.0), 16.0, 20.0)
    gap = _reference(lead, ego, float(CFG.gap.desired_gap_m(20.0)))
    bound = _bound(plant, lead, ego, gap, multipliers=(0.0, 0.02, 0.05, 0.2))
    best = bound.best
    assert bound.saving_pct > 5.0
    model, engine_map = plant
    rate, _ = min_gear_fuel(model, engine_map, CFG.gear, best.speed_mps[:-1], best.accel_mps2)
    cruise, _ = min_gear_fuel(model, engine_map, CFG.gear, 20.0, 0.0)
    assert np.min(rate) < 0.1 * cruise  # on the overrun: the fuel (nearly) cut off
    lq_onset = braking_onsets(t[:-1], np.diff(ego) / TS)[0]
    lift_off = t[np.flatnonzero(best.accel_mps2 < 0.0)[0]]
    assert lift_off < lq_onset
    assert best.speed_mps[-1] >= ego[-1] - 1e-9  # no energy borrowed


def test_bad_input_is_named(plant):
    lead = np.full(11, 20.0)
    gap = CFG.gap.desired_gap_m(lead)
    with pytest.raises(ValueError, match="equal length"):
        _bound(plant, lead, lead[:-1], gap)
    with pytest.raises(ValueError, match="follow a front vehicle"):
        _bound(plant, np.where(np.arange(11) == 3, np.nan, lead), lead, gap)
    with pytest.raises(ValueError, match="engaged gear"):
        _bound(plant, lead, lead, gap, gear=0)
    with pytest.raises(ValueError, match="multipliers must be >= 0"):
        _bound(plant, lead, lead, gap, multipliers=(-1.0,))
    with pytest.raises(ValueError, match="DpGrid.accel_step_mps2 = 0.3 must divide"):
        _bound(plant, lead, lead, gap, grid=DpGrid(accel_step_mps2=0.3))
    with pytest.raises(ValueError, match="DpGrid.gap_step_m must be > 0"):
        DpGrid(gap_step_m=0.0)
    model, engine_map = plant
    with pytest.raises(ValueError, match="jerk_max_mps3"):
        fuel_bound_dp(speed_mps=lead, gap_m=gap, lead_speed_mps=lead, gear=np.full(11, 6),
                      fuel_model=model, engine_map=engine_map, gap=CFG.gap,
                      limits=Limits(jerk_max_mps3=2.6), gear_config=CFG.gear,
                      sample_time_s=TS)  # fmt: skip


def _window(name, values, duration=30.0, ref=30.0):
    nan = float("nan")
    return ceiling.WindowCeiling(name, "solved", (0.0, 0.1), values, duration, ref, ref, ref,
                                 ref, 0.5, min(values), nan, nan, nan, nan, 0, (6.0,),
                                 (4.0,))  # fmt: skip


def test_pooled_ceiling_is_the_best_dual_over_the_windows(tmp_path):
    a, b = _window("1", (20.0, 29.0)), _window("2", (22.0, 27.0))
    # at g: max(42 - 0, 56 - 0.1 * 60 g^2)
    fuel, lam = ceiling.pooled_ceiling([a, b], 0.5)
    assert (fuel, lam) == (pytest.approx(56.0 - 0.1 * 60 * 0.25), 0.1)
    assert ceiling.pooled_ceiling([a, b], 10.0) == (pytest.approx(42.0), 0.0)
    assert ceiling.bound_braking_lead([a, b]) == (2.0, 2)
    path = tmp_path / "ceiling.json"
    ceiling.save([a, b], path)
    assert ceiling.load(path)[1].values_g == (22.0, 27.0)
    path.write_text(json.dumps([{"window": "1"}]))
    with pytest.raises(ValueError, match="ceiling.json: expected a list of window ceilings"):
        ceiling.load(path)
    other = ceiling.WindowCeiling(*(getattr(b, f) for f in b.__dataclass_fields__))
    object.__setattr__(other, "multipliers", (0.0, 0.2))
    with pytest.raises(ValueError, match="different multipliers"):
        ceiling.pooled_ceiling([a, other], 0.5)


def test_onset_threshold_is_a_parameter_and_checked():
    t = np.arange(10) * 0.2
    a = np.array([0.0, -0.15, -0.25, -0.4, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert braking_onsets(t, a) == (pytest.approx(0.6),)
    assert braking_onsets(t, a, -0.2) == (pytest.approx(0.4),)
    with pytest.raises(ValueError, match="onset_mps2 must be below -0.1"):
        braking_onsets(t, a, 0.0)


def test_ceiling_rows_check_half_the_ceiling_at_g_star():
    """Two windows: the LQ default at 0.5 m, an economic setting saving 10 % at 0.5 m; the
    ceiling at g* = 0.5 m is max(16 - 0, 19 - 0.1 x 60 x 0.25) = 17.5 g of 20: 12.5 %."""
    import pyarrow as pa

    from mjdrive.scenarios.studies.acc_pareto import FAMILIES, REFERENCE, analyse
    from mjdrive.scenarios.studies.acc_pareto_ceiling_rows import ceiling_rows

    rows = [{"status": "completed", "controller": label, "traffic.start_s": w,
             "gap_err_rms_m": 0.5, "fuel_g": fuel, "min_time_gap_s": 1.5,
             "peak_jerk_mps3": 2.0, "brake_onsets_s": "[]"}
            for label, fuel in ((FAMILIES[REFERENCE].default, 10.0), ("econ:a", 9.0))
            for w in (100.0, 200.0)]  # fmt: skip
    study = analyse(pa.Table.from_pylist(rows))
    ceilings = [
        ceiling.WindowCeiling(
            w,
            "solved",
            (0.0, 0.1),
            (8.0, 9.5),
            30.0,
            10.0,
            9.8,
            10.2,
            10.1,
            0.5,
            9.0,
            9.1,
            0.5,
            1.0,
            1.0,
            2,
            (10.0,),
            (10.5,),
        )  # fmt: skip
        for w in ("100", "200")
    ]
    rows = ceiling_rows("t", study, ceilings)

    def row(start: str):
        return next(r for r in rows if r.quantity.startswith(start))

    assert "12.50 % at g* = 0.500 m" in row("fuel ceiling at g*").ours
    front = row("front vs ceiling at g*")
    assert front.met is True and "+10.00 % of the ceiling's 12.50 %" in front.ours
    assert front.target == ">= half the ceiling (6.25 %)"
    assert row("ceiling's model vs the plant").ours.startswith("-1.96 % pooled")  # 10 vs 10.2 g
    # the LQ brakes at 10 s, the optimum at 10.5 s in both windows; no lift-offs were given
    braking = row("braking onset lead").ours
    assert "braking -0.50 s over 2 matched" in braking and "lift-off nan s over 0" in braking
