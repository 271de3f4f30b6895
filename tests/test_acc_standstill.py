"""Stop-and-go standstill of Fig. 5.1's ACC (`AccConfig.standstill_speed_mps`) and the
economic NMPC's command-rate term (`EconomicConfig.weight_command_jerk`)."""

import numpy as np
import pytest
from bus_samples import sensor_sample

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig, GapPolicy, Limits
from mjdrive.control.acc_economic import EconomicNmpc
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_nmpc import FollowState
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.vehicle.bus import RadarSample, RadarTrack, SensorSample


def _sample(t: float, v: float) -> SensorSample:
    return sensor_sample(
        time_s=t, wheel_speed_mps=np.full(4, v), engine_speed_radps=np.nan,
        turbine_speed_radps=np.nan, engine_torque_nm=np.nan, gear=1,
    )  # fmt: skip


def _stopped_behind(acc: Acc, *, ego_mps: float, lead_mps: float, beyond_m: float):
    """One step with the front car `beyond_m` farther than the desired gap."""
    gap = float(acc.config.gap.desired_gap_m(ego_mps)) + beyond_m
    radar = RadarSample(0.0, front=RadarTrack(0, gap, lead_mps - ego_mps, 0.0, 0.0))
    return acc.step(sample=_sample(0.0, ego_mps), radar=radar, prediction=None, preview=None)


@pytest.mark.parametrize("mode", ["lq", "economic"])
def test_no_positive_command_while_both_cars_stand(vehicle, mode):
    params, engine_map = vehicle
    out = _stopped_behind(
        Acc(params, AccConfig(), mode, engine_map=engine_map), ego_mps=0.1, lead_mps=0.1,
        beyond_m=2.0,
    )  # fmt: skip
    assert out.active == "standstill" and out.acceleration_mps2 == 0.0


@pytest.mark.parametrize(
    ("still", "lead_mps", "beyond_m"),
    [(0.3, 1.5, 2.0), (0.0, 0.1, 2.0)],
    ids=["front car drives off", "standstill off"],
)
def test_the_ego_drives_off(vehicle, still, lead_mps, beyond_m):
    params, engine_map = vehicle
    cfg = AccConfig(standstill_speed_mps=still)
    out = _stopped_behind(
        Acc(params, cfg, "lq", engine_map=engine_map), ego_mps=0.1, lead_mps=lead_mps,
        beyond_m=beyond_m,
    )  # fmt: skip
    assert out.active == "foc" and out.acceleration_mps2 > 0.0


def test_braking_at_standstill_is_kept(vehicle):
    params, engine_map = vehicle
    out = _stopped_behind(
        Acc(params, AccConfig(), "lq", engine_map=engine_map), ego_mps=0.1, lead_mps=0.0,
        beyond_m=-2.0,
    )  # fmt: skip
    assert out.active == "foc" and out.acceleration_mps2 < 0.0


def test_negative_standstill_speed_is_refused():
    with pytest.raises(ValueError, match="standstill_speed_mps"):
        AccConfig(standstill_speed_mps=-0.1)


def _first_input(vehicle, weight: float, command: float) -> float:
    params, engine_map = vehicle
    nmpc = EconomicNmpc(
        config=EconomicConfig(weight_command_jerk=weight), gap=GapPolicy(), limits=Limits(),
        fuel_model=PlantFuelModel.from_params(params, engine_map), engine_map=engine_map,
    )  # fmt: skip
    gap = float(GapPolicy().desired_gap_m(20.0)) - 6.0  # too close: the plan brakes
    state = FollowState(20.0, 0.0, gap, -1.0, command_mps2=command)
    plan = nmpc.solve(
        state=state, lead_accel_mps2=np.zeros(nmpc.config.horizon), set_speed_mps=30.0, gear=5
    )
    assert plan.success, plan.status
    return float(plan.inputs_mps2[0])


def test_command_rate_term_pulls_the_first_input_towards_the_last_command(vehicle):
    free = _first_input(vehicle, 0.0, 0.5)  # the term off
    assert free == pytest.approx(_first_input(vehicle, 0.0, -1.5))  # off: the command is unused
    pulled_up, pulled_down = _first_input(vehicle, 1.0, 0.5), _first_input(vehicle, 1.0, -1.5)
    assert pulled_down < free < pulled_up
    # without a last command the rate is priced from the measured acceleration (0 here)
    unknown = _first_input(vehicle, 1.0, float("nan"))
    assert unknown == pytest.approx(_first_input(vehicle, 1.0, 0.0))
