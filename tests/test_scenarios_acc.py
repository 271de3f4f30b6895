"""The ch. 5 ACC in the MuJoCo runner: Tables 5.1-5.3 (shortened), the three-controller
comparison behind the FHWA platoon leader and its contract keys, and the [compare] and
[acc] config validation."""

from __future__ import annotations

import json
import math

import pytest

from mjdrive.scenarios.comparison import run_comparison, variant
from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.stack_acc import acc_config


def _run(name, tmp_path, *overrides):
    scenario = resolve_scenario(name, list(overrides))
    return run_comparison(scenario, tmp_path / name, record=False)


@pytest.mark.slow
def test_table_5_1_cut_out_switches_target_without_gap_violation(tmp_path):
    out = _run(
        "acc-1", tmp_path, "duration_s=12.0", 'compare.key=""', "stack.longitudinal=acc-nmpc"
    )
    m = out.metrics
    assert out.completed
    assert m["radar_front_changes"] >= 1.0  # vehicle 1 left, vehicle 2 became the target
    assert m["min_gap_ratio"] > 0.5
    assert m["nmpc_solve_ms_p50"] > 0.0 and m["acc_fallback_steps"] <= 2.0
    # the +17 m error after the cut-out is closed by accelerating towards the set speed
    assert m["speed_mean_kph"] > 80.0
    for key, value in m.items():
        if key.startswith(("end_reason", "plant_path")):  # the documented text entries
            assert isinstance(value, str), key
            continue
        assert math.isfinite(value) or key.startswith("offset_ss"), key


@pytest.mark.slow
def test_table_5_3_cut_in_brakes_and_keeps_the_gap(tmp_path):
    out = _run(
        "acc-3", tmp_path, "duration_s=15.0", 'compare.key=""', "stack.longitudinal=acc-nmpc"
    )
    m = out.metrics
    assert m["radar_front_changes"] == 0.0  # one target: it appears on the cut-in
    assert m["min_gap_ratio"] > 0.5 and m["min_gap_m"] > 30.0
    assert m["braking_onsets"] >= 1.0
    assert m["speed_mean_kph"] < 78.0  # slowed down towards the 70 km/h intruder


@pytest.fixture(scope="module")
def traffic(tmp_path_factory):
    scenario = resolve_scenario("acc-traffic", ["duration_s=12.0"])
    return run_comparison(scenario, tmp_path_factory.mktemp("acc"), record=False)


@pytest.mark.slow
def test_acc_traffic_contract_keys(traffic):
    m = traffic.metrics
    assert traffic.completed
    for key in (
        "fuel_g_lq", "fuel_g_nmpc", "fuel_g_nmpc_gear", "fuel_saving_pct",
        "gap_err_rms_m_lq", "gap_err_rms_m_nmpc", "gear_extra_saving_pct",
    ):  # fmt: skip
        assert math.isfinite(m[key]), key
    assert "braking_lead_s" in m
    assert m["fuel_saving_pct"] == pytest.approx(
        100.0 * (m["fuel_g_lq"] - m["fuel_g_nmpc"]) / m["fuel_g_lq"]
    )
    for label in ("lq", "nmpc", "nmpc_gear"):
        assert m[f"min_gap_ratio_{label}"] > 0.5
        assert 0.0 < m[f"gap_err_rms_m_{label}"] < 5.0
        sub = json.loads((traffic.folder / label / "metrics.json").read_text())
        assert sub["fuel_g"] == m[f"fuel_g_{label}"]
    assert "nmpc_solve_ms_p99_nmpc" in m and "nmpc_solve_ms_p99_lq" not in m
    top = json.loads((traffic.folder / "metrics.json").read_text())
    assert top["fuel_saving_pct"] == m["fuel_saving_pct"]


def test_compare_validation(tmp_path):
    scenario = resolve_scenario("acc-traffic")
    with pytest.raises(ScenarioError, match="not a scenario key"):
        variant(scenario, "stack.nothing", "x", "a")
    with pytest.raises(ScenarioError, match="type"):
        variant(scenario, "duration_s", "long", "a")
    assert variant(scenario, "duration_s", 5, "a")["duration_s"] == 5.0
    bad = resolve_scenario("acc-traffic", ['compare.labels=["a"]'])
    with pytest.raises(ScenarioError, match="one label per value"):
        run_comparison(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # a bad comparison writes nothing


def test_acc_config_overrides_and_set_speed():
    config = acc_config(
        {"nmpc": {"weight_fuel": 2.0}, "gap": {"time_gap_s": 1.2}}, set_speed_mps=20
    )
    assert config.set_speed_mps == 20 and config.nmpc.weight_fuel == 2.0
    assert config.gap.time_gap_s == 1.2 and config.gap.standstill_gap_m == 5.0
    with pytest.raises(ScenarioError, match="acc.config.nmpc.weigth"):
        acc_config({"nmpc": {"weigth": 1.0}}, set_speed_mps=20)
