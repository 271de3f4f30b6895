"""The economic NMPC's SQP iterations (`sqp_iterations`, docs/acc.md "The spreading terms,
the horizon and the SQP iteration"): a second real-time iteration moves the damped plan
towards the plan the iteration converges to, from the same state and the same start."""

import numpy as np

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_nmpc import FollowState


def _plan(vehicle, iterations: int, state: FollowState, lead: np.ndarray):
    params, engine_map = vehicle
    # no lateness check: many iterations on a loaded machine are not a real-time solve
    cfg = AccConfig(economic=EconomicConfig(sqp_iterations=iterations, max_solve_time_s=60.0))
    econ = Acc(params, cfg, "economic", engine_map=engine_map).economic
    return econ.solve(state=state, lead_accel_mps2=lead, set_speed_mps=25.0, gear=5)


def test_a_second_iteration_moves_the_plan_towards_the_converged_one(vehicle):
    # closing on a front car that slows for 2 s: the damped first iteration stops short
    state = FollowState(20.0, 0.0, 34.0, -1.5)
    lead = np.r_[np.full(10, -0.5), np.zeros(20)]
    one, two, many = (_plan(vehicle, k, state, lead) for k in (1, 2, 20))
    assert one.success and two.success and many.success
    far = np.linalg.norm(one.inputs_mps2 - many.inputs_mps2)
    near = np.linalg.norm(two.inputs_mps2 - many.inputs_mps2)
    assert far > 1e-3 and near < 0.8 * far
    assert many.cost <= one.cost + 1e-9  # converged: no dearer than one damped step
